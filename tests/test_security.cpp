// DDS Security (dds.security.dir, `heli keys init`): real heli processes secured by Fast DDS's
// builtin plugins, against a plain participant, an unsecured `heli setpoint`, an identity without
// the permission it tries to use, and files that are missing, expired or not the CA's.
#include <gtest/gtest.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>

#include "e2e_support.hpp"
#include "heli/common/dds.hpp"
#include "heli/common/dds_security.hpp"
#include "heli/common/node.hpp"
#include "heli/monitor/csv_table.hpp"

namespace heli {
namespace {

namespace fs = std::filesystem;
using test::Process;
using test::at;

// Made once per test binary run (a few seconds of openssl).
const std::string& keys() {
  static const std::string dir = [] {
    const std::string d = test::make_test_dir("security") + "/keys";
    Process init({"keys", "init", d}, fs::path(d).parent_path().string(), "keys_init");
    EXPECT_TRUE(init.wait(120));
    EXPECT_EQ(init.exit_code(), 0) << init.err();
    return d;
  }();
  return dir;
}

DdsSettings secured(int domain, const std::string& dir = keys()) {
  DdsSettings s = on_domain(test::claim_domain(domain));
  s.security_dir = dir;
  return s;
}

// Counts the heli topics' writers discovered (endpoint discovery, SEDP).
struct DiscoveryCounter : fdds::DomainParticipantListener {
  void on_publisher_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    if (std::string(info.info.topicName().c_str()).find("heli/") != std::string::npos) ++writers;
  }
  std::atomic<int> writers{0};
};

// The plant_truth samples `reader` takes within `seconds`; with `until_first`, it returns at the first.
int truth_samples_within(Reader<msg::PlantTruth>& reader, double seconds, bool until_first = false) {
  msg::PlantTruth t;
  int n = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    while (reader.take(t)) ++n;
    if (until_first && n > 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return n;
}

TEST(Security, KeysInitMakesValidFilesForEveryNodeAndRefusesAFolderInUse) {
  for (const char* node : {"plant", "estimator", "controller", "standby", "setpoints", "setpoint", "arm", "recorder",
                           "monitor", "gateway", "board", "sim", "bridge", "replay", "echo", "hz", "topics"})
    EXPECT_NO_THROW(check_security_files(security_files(keys(), node))) << node;
  Process again({"keys", "init", keys()}, fs::path(keys()).parent_path().string(), "keys_again");
  ASSERT_TRUE(again.wait(30));
  EXPECT_EQ(again.exit_code(), 2);
  EXPECT_NE(again.err().find("not empty"), std::string::npos) << again.err();
}

TEST(Security, WithSecurityOnAnOutsiderCannotDiscoverReadOrSetTheSetpoint) {
  const std::string dir = test::make_test_dir("secured-run");
  const std::string plain = test::domain_config(dir, 135);
  const std::string config = test::write_file(dir + "/secured.yaml", "dds: {domain: 135, security: {dir: " + keys() + "}}\n");
  const std::string scenario = test::write_file(dir + "/hold.yaml", "duration: 30\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  // SCHED_FIFO loop nodes, as on a rig: the secured flight is not what this test measures, and
  // beside other tests a starved node would fail safe (rightly) and fail it.
  Process sim({"sim", "--realtime", "--rt-priority", "10", "--config", config, "--scenario", scenario, "--record", dir + "/run"},
              dir, "sim");

  {
    DiscoveryCounter outsider_discovery;
    Participant outsider(on_domain(135), "outsider", &outsider_discovery);
    Reader<msg::PlantTruth> outside = outsider.reader<msg::PlantTruth>(ReaderHistory::all);
    EXPECT_EQ(truth_samples_within(outside, 4.0), 0) << "a participant without keys read plant_truth";
    EXPECT_EQ(outsider_discovery.writers.load(), 0) << "a participant without keys discovered heli's writers";
    // A secured participant joins through a handshake with each node: seconds on a loaded machine,
    // and a join that stalled is started over by a fresh participant, as `heli setpoint` does.
    int inside_samples = 0;
    for (int attempt = 0; attempt < 2 && inside_samples == 0; ++attempt) {
      Participant insider(secured(135), "echo");
      Reader<msg::PlantTruth> inside = insider.reader<msg::PlantTruth>(ReaderHistory::all);
      inside_samples = truth_samples_within(inside, 15.0, true);
    }
    EXPECT_GT(inside_samples, 0) << "an authenticated reader got no plant_truth: the run is not flying";
  }
  // The set-point of a `heli setpoint` without the keys never arrives; the operator's does.
  Process outsider({"setpoint", "--config", plain, "--theta", "0.15", "--psi", "0", "--timeout", "3"}, dir, "outsider_setpoint");
  ASSERT_TRUE(outsider.wait(30));
  EXPECT_EQ(outsider.exit_code(), 1);
  EXPECT_NE(outsider.err().find("no controller is listening"), std::string::npos) << outsider.err();
  // Its join is a handshake with each node (seconds on a loaded machine); still answered before 25 s.
  Process operator_setpoint({"setpoint", "--config", config, "--theta", "0.1", "--psi", "0", "--at", "25", "--timeout", "12"},
                            dir, "operator");
  ASSERT_TRUE(operator_setpoint.wait(30));
  EXPECT_EQ(operator_setpoint.exit_code(), 0) << operator_setpoint.err();

  ASSERT_TRUE(sim.wait(90));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err() << sim.out();  // stdout: Fast DDS's own log (security errors)
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  const CsvTable setpoints = CsvTable::read(dir + "/run/setpoint.csv");
  for (double theta : setpoints.column("theta")) EXPECT_NE(theta, 0.15) << "the outsider's set-point was recorded";
  const CsvTable commands = CsvTable::read(dir + "/run/actuator_command.csv");
  // The operator's step at 25 s: late enough that it was sent before, after the outsider's
  // attempts and the secured joins (seconds each on a loaded machine).
  EXPECT_EQ(at(commands, "setpoint_0", 24.9), 0.0);  // the outsider's 0.15 never tracked
  EXPECT_EQ(at(commands, "setpoint_0", 25.0), 0.1);  // the operator's, from its stamp on
  EXPECT_LT(std::abs(at(truth, "theta", 24.9)), 0.02);  // held at 0 until the operator's step
  // 5 s after it: risen, within the step's overshoot (the paper's spec allows 20 %).
  EXPECT_NEAR(at(truth, "theta", 30.0), 0.1, 0.04);
}

// Fast DDS 2.9 never retries a secured handshake that failed, so a secured node that is not
// ready after kSecuredJoinPatience starts its join over with a fresh participant. Here its peers
// come late: the plant joins again, and the node built again flies with them.
TEST(Security, ASecuredNodeNotReadyAfterItsPatienceJoinsAgainAndStillFlies) {
  const std::string dir = test::make_test_dir("secured-rejoin");
  const std::string config = test::write_file(dir + "/secured.yaml", "dds: {domain: " + std::to_string(test::claim_domain(128)) + ", security: {dir: " + keys() + "}}\n");
  Process plant({"plant", "--lockstep", "--duration", "1", "--wait-for", "estimator,controller", "--config", config}, dir,
                "plant");
  std::this_thread::sleep_for(std::chrono::duration<double>(kSecuredJoinPatience + 1));
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config}, dir, "controller");
  ASSERT_TRUE(plant.wait(60));
  EXPECT_EQ(plant.exit_code(), 0) << plant.err();
  const std::string log = plant.err();
  const auto again = log.find("joining again, with a fresh participant");
  ASSERT_NE(again, std::string::npos) << log;
  // It may join once more: on a loaded machine (a suite run with ctest -j2) a handshake with its
  // fresh participant failed too, which Fast DDS 2.9 does not retry either. What it must do is
  // fly once its peers are there, within its 30 s start-up timeout.
  EXPECT_NE(log.find("finished: flew 21 samples", again), std::string::npos) << log;
  for (Process* p : {&estimator, &controller}) {
    ASSERT_TRUE(p->wait(30));
    EXPECT_EQ(p->exit_code(), 0) << p->err();
  }
}

TEST(Security, AnIdentityWithoutPublishPermissionOnCommandsIsRefused) {
  Participant estimator(secured(136), "estimator");
  EXPECT_NO_THROW(estimator.writer<msg::StateEstimate>());
  try {
    estimator.writer<msg::ActuatorCommand>();
    ADD_FAILURE() << "the estimator's identity created a heli/actuator_command writer";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("heli/actuator_command"), std::string::npos) << e.what();
  }
  Participant controller(secured(136), "controller");
  EXPECT_NO_THROW(controller.writer<msg::ActuatorCommand>());
  Participant operator_tool(secured(136), "setpoint");
  EXPECT_NO_THROW(operator_tool.writer<msg::SetPoint>());
  EXPECT_THROW(controller.writer<msg::SetPoint>(), std::runtime_error);  // set-points: the operator only
}

// A copy of the keys with one file replaced; `heli topics` must refuse it naming the file.
std::string refused(const std::string& name, const std::function<void(const std::string&)>& spoil) {
  const std::string dir = test::make_test_dir("spoiled-" + name);
  fs::copy(keys(), dir + "/keys", fs::copy_options::recursive | fs::copy_options::copy_symlinks);
  spoil(dir + "/keys");
  const std::string config = test::write_file(dir + "/c.yaml", "dds: {domain: " + std::to_string(test::claim_domain(137)) + ", security: {dir: " + dir + "/keys}}\n");
  Process topics({"topics", "--config", config, "--wait", "1"}, dir, "topics");
  EXPECT_TRUE(topics.wait(30));
  EXPECT_EQ(topics.exit_code(), 2) << name << ": " << topics.err();
  return topics.err();
}

// A certificate of the keys' CA whose validity ended yesterday.
void write_expired_certificate(const std::string& keys_dir, const std::string& path) {
  FILE* f = fopen((keys_dir + "/ca.key").c_str(), "r");
  EVP_PKEY* ca_key = PEM_read_PrivateKey(f, nullptr, nullptr, nullptr);
  fclose(f);
  f = fopen((keys_dir + "/ca.pem").c_str(), "r");
  X509* ca = PEM_read_X509(f, nullptr, nullptr, nullptr);
  fclose(f);
  f = fopen((keys_dir + "/tools/key.pem").c_str(), "r");
  EVP_PKEY* key = PEM_read_PrivateKey(f, nullptr, nullptr, nullptr);
  fclose(f);
  X509* cert = X509_new();
  X509_set_version(cert, 2);
  ASN1_INTEGER_set(X509_get_serialNumber(cert), 4242);
  X509_gmtime_adj(X509_getm_notBefore(cert), -10 * 86400);
  X509_gmtime_adj(X509_getm_notAfter(cert), -86400);
  X509_set_pubkey(cert, key);
  X509_NAME_add_entry_by_txt(X509_get_subject_name(cert), "CN", MBSTRING_ASC,
                             reinterpret_cast<const unsigned char*>("heli-tools"), -1, -1, 0);
  X509_set_issuer_name(cert, X509_get_subject_name(ca));
  X509_sign(cert, ca_key, EVP_sha256());
  f = fopen(path.c_str(), "w");
  PEM_write_X509(f, cert);
  fclose(f);
  X509_free(cert);
  X509_free(ca);
  EVP_PKEY_free(key);
  EVP_PKEY_free(ca_key);
}

TEST(Security, AMissingExpiredOrForeignFileStopsTheNodeNamingTheFile) {
  const std::string other = test::make_test_dir("other-ca") + "/keys";
  Process init({"keys", "init", other}, fs::path(other).parent_path().string(), "keys_init");
  ASSERT_TRUE(init.wait(120));
  ASSERT_EQ(init.exit_code(), 0) << init.err();

  // The tools node's `file`, replaced by the one of another key folder.
  const auto from_other = [&](const std::string& file) {
    return [&other, file](const std::string& d) {
      fs::copy_file(other + "/tools/" + file, d + "/tools/" + file, fs::copy_options::overwrite_existing);
    };
  };
  EXPECT_NE(refused("missing", [](const std::string& d) { fs::remove(d + "/tools/key.pem"); })
                .find("topics/key.pem: no such file"),
            std::string::npos);
  EXPECT_NE(refused("expired", [](const std::string& d) { write_expired_certificate(d, d + "/tools/cert.pem"); })
                .find("topics/cert.pem: expired on"),
            std::string::npos);
  EXPECT_NE(refused("foreign-cert", from_other("cert.pem")).find("topics/cert.pem: not issued by ca.pem"),
            std::string::npos);
  EXPECT_NE(refused("foreign-key", from_other("key.pem")).find("topics/key.pem: not the key of"),
            std::string::npos);
  EXPECT_NE(refused("foreign-permissions", from_other("permissions.p7s")).find("topics/permissions.p7s: not signed by the CA"),
            std::string::npos);
  EXPECT_NE(refused("edited-governance", [&](const std::string& d) {
              std::string text = Process::slurp(d + "/governance.p7s");
              text.replace(text.find("ENCRYPT"), 7, "NONE   ");
              test::write_file(d + "/governance.p7s", text);
            }).find("governance.p7s: not signed by the CA"),
            std::string::npos);
}

}  // namespace
}  // namespace heli
