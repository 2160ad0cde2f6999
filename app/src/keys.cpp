#include "keys.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <vector>

#include "heli/common/topics.hpp"

namespace heli {
namespace {

namespace fs = std::filesystem;

template <class T>
std::string topic() {
  return topics::Traits<T>::name;
}

// Who may publish what (DDS Access Control). Everyone may subscribe to every topic and publish
// its heartbeat (heli/node_state); set-points and arm requests come from the operator only,
// commands from the controller only. `aliases` are participant names that share the identity.
struct Identity {
  std::string name;
  std::vector<std::string> publishes;
  std::vector<std::string> aliases;
};

std::vector<Identity> identities() {
  using namespace msg;
  std::vector<std::string> data;
  topics::for_each_data_topic([&](auto t) { data.push_back(topic<typename decltype(t)::type>()); });
  return {
      {"plant", {topic<Measurement>(), topic<PlantTruth>(), topic<ArmReply>()}, {}},
      {"estimator", {topic<StateEstimate>()}, {}},
      {"controller", {topic<ActuatorCommand>(), topic<ControllerStatus>(), topic<SetpointAck>()}, {"standby"}},
      {"operator", {topic<SetPoint>(), topic<ArmRequest>()}, {"setpoints", "setpoint", "arm", "disarm"}},
      {"gateway",
       {topic<Measurement>(), topic<BoardTelemetry>(), topic<LinkStatus>(), topic<SetpointAck>(), topic<ArmReply>()},
       {}},
      {"recorder", {}, {"monitor"}},
      {"launcher", {}, {"sim"}},
      {"board", {}, {}},
      {"bridge", {}, {}},
      {"replay", data, {}},  // republishes a recording: keep its key off a live rig
      {"tools", {}, {"echo", "hz", "topics"}},
  };
}

// Runs openssl with `args` in `dir`, its output appended to dir/openssl.log.
bool openssl(const fs::path& dir, std::vector<std::string> args) {
  args.insert(args.begin(), "openssl");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string log = (dir / "openssl.log").string();
  const pid_t pid = fork();
  if (pid == 0) {
    if (chdir(dir.c_str()) != 0 || !freopen(log.c_str(), "a", stdout) || !freopen(log.c_str(), "a", stderr)) _exit(126);
    execvp("openssl", argv.data());
    _exit(127);
  }
  int status = 0;
  return pid > 0 && waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

std::string xml_time(std::time_t t) {
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S", std::gmtime(&t));
  return text;
}

const char* kHeader =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
    "     xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_%s.xsd\">\n";

std::string header(const std::string& kind) {
  char text[512];
  std::snprintf(text, sizeof text, kHeader, kind.c_str());
  return text;
}

// Only authenticated participants join; discovery, liveliness and every RTPS message (so every
// topic's data) are encrypted and signed (AES-GCM), and read and write access is checked per
// topic. No per-topic data or metadata protection on top: Fast DDS 2.9 then exchanges keys per
// pair of endpoints, once and without retry, and on a loaded machine a reader sometimes never
// got its writer's (unmatched for good while the writer counted it matched: 1 secured run in 5
// beside two other tests); RTPS protection already covers those bytes.
std::string governance() {
  return header("governance") +
         "  <domain_access_rules>\n"
         "    <domain_rule>\n"
         "      <domains><id_range><min>0</min><max>232</max></id_range></domains>\n"
         "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
         "      <enable_join_access_control>true</enable_join_access_control>\n"
         "      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>\n"
         "      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>\n"
         "      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>\n"
         "      <topic_access_rules>\n"
         "        <topic_rule>\n"
         "          <topic_expression>*</topic_expression>\n"
         "          <enable_discovery_protection>true</enable_discovery_protection>\n"
         "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
         "          <enable_read_access_control>true</enable_read_access_control>\n"
         "          <enable_write_access_control>true</enable_write_access_control>\n"
         "          <metadata_protection_kind>NONE</metadata_protection_kind>\n"
         "          <data_protection_kind>NONE</data_protection_kind>\n"
         "        </topic_rule>\n"
         "      </topic_access_rules>\n"
         "    </domain_rule>\n"
         "  </domain_access_rules>\n"
         "</dds>\n";
}

// The topics as published with either naming (dds.ros2_names adds "rt/").
std::string topic_list(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += "          <topic>" + n + "</topic><topic>rt/" + n + "</topic>\n";
  return s;
}

std::string permissions(const Identity& id, int days) {
  const std::time_t now = std::time(nullptr);
  std::vector<std::string> publishes = id.publishes;
  publishes.push_back(topic<msg::NodeState>());
  return header("permissions") +
         "  <permissions>\n"
         "    <grant name=\"heli_" + id.name + "\">\n"
         "      <subject_name>CN=heli-" + id.name + "</subject_name>\n"
         "      <validity><not_before>" + xml_time(now - 86400) + "</not_before><not_after>" +
         xml_time(now + std::time_t(days) * 86400) + "</not_after></validity>\n"
         "      <allow_rule>\n"
         "        <domains><id_range><min>0</min><max>232</max></id_range></domains>\n"
         "        <publish><topics>\n" + topic_list(publishes) + "        </topics></publish>\n"
         "        <subscribe><topics><topic>*</topic></topics></subscribe>\n"
         "      </allow_rule>\n"
         "      <default>DENY</default>\n"
         "    </grant>\n"
         "  </permissions>\n"
         "</dds>\n";
}

bool sign(const fs::path& dir, const std::string& xml, const std::string& p7s) {
  return openssl(dir, {"smime", "-sign", "-text", "-in", xml, "-out", p7s, "-signer", "ca.pem", "-inkey", "ca.key"});
}

bool make_identity(const fs::path& dir, const Identity& id, int days) {
  const std::string d = std::to_string(days), own = id.name + "/";
  fs::create_directory(dir / id.name);
  std::ofstream(dir / id.name / "permissions.xml") << permissions(id, days);
  for (const std::string& alias : id.aliases) fs::create_directory_symlink(id.name, dir / alias);
  return openssl(dir, {"req", "-new", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout",
                       own + "key.pem", "-out", own + "cert.csr", "-subj", "/CN=heli-" + id.name}) &&
         openssl(dir, {"x509", "-req", "-in", own + "cert.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                       "-sha256", "-days", d, "-out", own + "cert.pem"}) &&
         sign(dir, own + "permissions.xml", own + "permissions.p7s");
}

}  // namespace

int init_keys(const std::string& dir_text, int days) {
  const fs::path dir = fs::absolute(dir_text);
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_empty(dir, ec)) {
    std::cerr << "heli: keys init " << dir_text << ": the folder is not empty (choose a new one; keys are never overwritten)\n";
    return 2;
  }
  fs::create_directories(dir, ec);
  if (ec) {
    std::cerr << "heli: keys init " << dir_text << ": cannot make the folder: " << ec.message() << "\n";
    return 2;
  }
  std::ofstream(dir / "governance.xml") << governance();
  bool ok = openssl(dir, {"req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-sha256",
                          "-keyout", "ca.key", "-out", "ca.pem", "-days", std::to_string(days), "-subj", "/CN=heli-ca"}) &&
            sign(dir, "governance.xml", "governance.p7s");
  for (const Identity& id : identities()) ok = ok && make_identity(dir, id, days);
  if (!ok) {
    std::cerr << "heli: keys init " << dir_text << ": openssl failed, see " << (dir / "openssl.log").string() << "\n";
    return 2;
  }
  std::cout << "DDS Security files for every heli node in " << dir.string() << " (valid " << days
            << " days); turn it on with dds.security.dir: " << dir.string() << "\n"
            << "ca.key signs them all: keep it off the machines that run nodes.\n";
  return 0;
}

}  // namespace heli
