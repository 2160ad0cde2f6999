// DDS Security for one participant (dds.security.dir): the files `heli keys init DIR` made for
// its identity, checked before the participant is created (Fast DDS only logs a bad file and,
// with some, starts unsecured), and given to Fast DDS's builtin plugins as properties.
//
// DIR/ca.pem                      the identity and permissions CA (one for both)
// DIR/governance.p7s              the domain's rules, signed by the CA
// DIR/<participant>/cert.pem      the identity's certificate, issued by the CA
// DIR/<participant>/key.pem       its private key
// DIR/<participant>/permissions.p7s  what it may publish and subscribe, signed by the CA
#pragma once

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>

#include <string>

namespace heli {

struct SecurityFiles {
  std::string ca, governance, certificate, private_key, permissions;  // absolute paths
};

SecurityFiles security_files(const std::string& dir, const std::string& participant);

// Throws DdsSettingsError naming the first file that is missing or unreadable, not what it must
// be (PEM certificate or key, S/MIME document), expired or not yet valid, not issued or signed by
// DIR/ca.pem, or a key that does not belong to the certificate.
void check_security_files(const SecurityFiles& files);

// The dds.sec.* properties of DDS:Auth:PKI-DH, DDS:Access:Permissions and DDS:Crypto:AES-GCM-GMAC.
void use_security(eprosima::fastdds::dds::DomainParticipantQos& qos, const SecurityFiles& files);

}  // namespace heli
