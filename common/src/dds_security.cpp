#include "heli/common/dds_security.hpp"

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>

#include <filesystem>
#include <memory>

#include "heli/common/dds_settings.hpp"

namespace heli {
namespace {

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Certificate = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Pkcs7 = std::unique_ptr<PKCS7, Deleter<PKCS7, PKCS7_free>>;
using Store = std::unique_ptr<X509_STORE, Deleter<X509_STORE, X509_STORE_free>>;

[[noreturn]] void refuse(const std::string& path, const std::string& why) {
  ERR_clear_error();
  throw DdsSettingsError("dds.security.dir: " + path + ": " + why + " (`heli keys init DIR` makes the files)");
}

Bio open_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) refuse(path, "no such file");
  Bio bio(BIO_new_file(path.c_str(), "r"));
  if (!bio) refuse(path, "cannot read it");
  return bio;
}

std::string when(const ASN1_TIME* t) {
  Bio out(BIO_new(BIO_s_mem()));
  ASN1_TIME_print(out.get(), t);
  char* text = nullptr;
  const long n = BIO_get_mem_data(out.get(), &text);
  return std::string(text, std::size_t(n));
}

Certificate read_certificate(const std::string& path) {
  Certificate cert(PEM_read_bio_X509(open_file(path).get(), nullptr, nullptr, nullptr));
  if (!cert) refuse(path, "not a PEM certificate");
  if (X509_cmp_current_time(X509_get0_notAfter(cert.get())) < 0)
    refuse(path, "expired on " + when(X509_get0_notAfter(cert.get())));
  if (X509_cmp_current_time(X509_get0_notBefore(cert.get())) > 0)
    refuse(path, "not valid before " + when(X509_get0_notBefore(cert.get())));
  return cert;
}

// The S/MIME document at `path` must be signed by the CA itself (no other signer is looked for).
void check_signed(const std::string& path, X509* ca) {
  BIO* content = nullptr;
  Pkcs7 document(SMIME_read_PKCS7(open_file(path).get(), &content));
  Bio content_owner(content);
  if (!document) refuse(path, "not an S/MIME signed document");
  Store store(X509_STORE_new());
  X509_STORE_add_cert(store.get(), ca);
  STACK_OF(X509)* signers = sk_X509_new_null();
  sk_X509_push(signers, ca);
  const int ok = PKCS7_verify(document.get(), signers, store.get(), content, nullptr, PKCS7_TEXT | PKCS7_NOINTERN);
  sk_X509_free(signers);
  if (ok != 1) refuse(path, "not signed by the CA of this directory (ca.pem)");
}

}  // namespace

SecurityFiles security_files(const std::string& dir, const std::string& participant) {
  const std::filesystem::path root = std::filesystem::absolute(dir);
  const std::filesystem::path own = root / participant;
  return {(root / "ca.pem").string(), (root / "governance.p7s").string(), (own / "cert.pem").string(),
          (own / "key.pem").string(), (own / "permissions.p7s").string()};
}

void check_security_files(const SecurityFiles& files) {
  const Certificate ca = read_certificate(files.ca);
  check_signed(files.governance, ca.get());
  const Certificate cert = read_certificate(files.certificate);
  if (X509_verify(cert.get(), X509_get0_pubkey(ca.get())) != 1) refuse(files.certificate, "not issued by ca.pem");
  const Key key(PEM_read_bio_PrivateKey(open_file(files.private_key).get(), nullptr, nullptr, nullptr));
  if (!key) refuse(files.private_key, "not a PEM private key (without a passphrase)");
  if (X509_check_private_key(cert.get(), key.get()) != 1) refuse(files.private_key, "not the key of " + files.certificate);
  check_signed(files.permissions, ca.get());
}

void use_security(eprosima::fastdds::dds::DomainParticipantQos& qos, const SecurityFiles& files) {
  auto& p = qos.properties().properties();
  const std::string auth = "dds.sec.auth.builtin.PKI-DH.", access = "dds.sec.access.builtin.Access-Permissions.";
  p.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  p.emplace_back(auth + "identity_ca", "file://" + files.ca);
  p.emplace_back(auth + "identity_certificate", "file://" + files.certificate);
  p.emplace_back(auth + "private_key", "file://" + files.private_key);
  p.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  p.emplace_back(access + "permissions_ca", "file://" + files.ca);
  p.emplace_back(access + "governance", "file://" + files.governance);
  p.emplace_back(access + "permissions", "file://" + files.permissions);
  p.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

}  // namespace heli
