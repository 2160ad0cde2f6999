// Bad input, tried as a new user would: every case of the table runs the real `heli` and must exit
// with its code (2 for bad input) and a message naming the culprit, before any node starts. "No
// node started" is asserted on DDS itself: a watcher participant on the cases' domain (120) sees
// every participant that appears on it, and none may. Then `heli setpoint` against a running
// controller: accepted, refused (outside the controller's limits, schedule full), nobody there;
// and against the gateway of an on-board MPC, which takes the set-points there.
#include <gtest/gtest.h>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/participant/ParticipantDiscoveryInfo.h>

#include <atomic>
#include <cctype>
#include <cstdint>
#include <mutex>

#include "heli/common/dds.hpp"
#include "heli/common/node.hpp"
#include "process_support.hpp"

namespace heli {
namespace {

using test::Process;

constexpr int kCaseDomain = 120;      // every case of the table
constexpr int kControlDomain = 121;   // the watcher's own check: a node that does start
constexpr int kSetpointDomain = 122;  // heli setpoint against a controller
constexpr int kOnboardDomain = 123;   // heli setpoint against the gateway of an on-board MPC

// Every participant that appears on a domain, from the watcher's creation on.
class ParticipantWatch : public fdds::DomainParticipantListener {
 public:
  void on_participant_discovery(fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    if (info.status != eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT) return;
    std::lock_guard<std::mutex> lock(mutex_);
    names_.push_back(info.info.m_participantName.to_string());
  }
  std::vector<std::string> seen() {
    std::lock_guard<std::mutex> lock(mutex_);
    return names_;
  }

 private:
  std::mutex mutex_;
  std::vector<std::string> names_;
};

// One bad input: the command line ("@name" is the file `name` of the test's folder), the exit
// code, and a text the message must contain (the key, line, record or option and the rule).
struct Case {
  const char* category;
  std::vector<std::string> args;
  int code;
  std::string names;
};

const std::string kDomain = std::to_string(kCaseDomain);

// The files the cases refer to.
std::vector<std::pair<std::string, std::string>> files() {
  std::string many = "duration: 100\nsetpoints:\n";
  for (int i = 0; i < 65; ++i) many += "  - {t: " + std::to_string(i) + ", theta: 0, psi: 0}\n";
  const std::string qp_head = "heli_qp_v1 nv 2 nc 2 count 1\n";
  const std::string qp_body =
      "qp 0 random\nxi 0 0 0 0 0 0\nysp 0 0\nuprev 27 3.5\nH 2 0 0 2\nf 1 1\nA 1 0 0 1\nlbA -27 -3.5\n"
      "ubA 73 96.5\nlb -5 -5\nub 5 5\nx -0.5 -0.5\nactive 0 0 0 0\nobj -0.5\nend\n";
  auto qp_with = [&](const std::string& from, const std::string& to) {
    std::string s = qp_head + qp_body;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  const std::string magic("\x89MCAP0\r\n", 8);
  auto u32 = [](std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  auto u64 = [](std::uint64_t v) { return std::string(reinterpret_cast<const char*>(&v), 8); };
  auto str = [&](const std::string& s) { return u32(std::uint32_t(s.size())) + s; };
  auto record = [&](std::uint8_t op, const std::string& content) { return std::string(1, char(op)) + u64(content.size()) + content; };
  const std::string header = record(1, str("") + str("heli test"));
  auto chunk = [&](std::uint32_t crc, const std::string& compression) {
    return record(6, u64(0) + u64(0) + u64(0) + u32(crc) + str(compression) + u64(0));
  };
  return {
      {"syntax.yaml", "mpc: {Ts: 0.05\n"},
      {"unknown.yaml", "mpc: {foo: 1}\n"},
      {"horizon.yaml", "mpc: {control_horizon: 60}\n"},
      {"ts.yaml", "mpc: {Ts: 0}\n"},
      {"q.yaml", "mpc: {Q: [1.2]}\n"},
      {"umax.yaml", "mpc: {u_max: [100, 120]}\n"},
      {"physics.yaml", "plant: {physics_step: 1e-7}\n"},
      {"multiple.yaml", "plant: {physics_step: 0.003}\n"},
      {"command_timeout.yaml", "timeouts: {command: 1e9}\n"},
      {"estimate_timeout.yaml", "timeouts: {estimate: 0.01}\n"},
      {"long_run.yaml", "run: {duration: 1e5}\n"},
      {"short_run.yaml", "run: {duration: 1e-9}\n"},
      {"domain.yaml", "dds: {domain: 999}\n"},
      {"kind.yaml", "estimator: {kind: magic}\n"},
      {"mass.yaml", "model: {m_heli: -1}\n"},
      {"encoder.yaml", "plant: {encoder_counts: 8}\n"},
      {"theta_max.yaml", "setpoints: {theta_max: 0.7}\n"},
      {"iterations.yaml", "mpc: {qp: {max_iterations: 0}}\n"},
      {"noise.yaml", "plant: {noise_std: .nan}\n"},
      {"list.yaml", "- mpc\n- plant\n"},
      {"duplicate.yaml", "mpc: {Ts: 0.05}\nmpc: {Ts: 0.1}\n"},
      {"narrow.yaml", "setpoints: {theta_max: 0.4}\n"},
      {"long.yaml", "duration: 1e5\nsetpoints: [{t: 0, theta: 0, psi: 0}]\n"},
      {"tiny.yaml", "duration: 1e-9\nsetpoints: [{t: 0, theta: 0, psi: 0}]\n"},
      {"short.yaml", "duration: 0.2\nsetpoints: [{t: 0, theta: 0, psi: 0}]\n"},
      {"many.yaml", many},
      {"steep.yaml", "duration: 10\nsetpoints: [{t: 0, theta: 0.9, psi: 0}]\n"},
      {"nan_psi.yaml", "duration: 10\nsetpoints: [{t: 0, theta: 0, psi: .nan}]\n"},
      {"order.yaml", "duration: 10\nsetpoints: [{t: 5, theta: 0, psi: 0}, {t: 2, theta: 0, psi: 0}]\n"},
      {"late.yaml", "duration: 10\nsetpoints: [{t: 11, theta: 0, psi: 0}]\n"},
      {"no_duration.yaml", "setpoints: [{t: 0, theta: 0, psi: 0}]\n"},
      {"typo.yaml", "duration: 10\nsetpionts: []\n"},
      {"empty_list.yaml", "duration: 10\nsetpoints: []\n"},
      {"half.yaml", "duration: 10\nsetpoints: [{t: 0, theta: 0.5, psi: 0}]\n"},
      {"good.qp", qp_head + qp_body},
      {"huge_count.qp", "heli_qp_v1 nv 2 nc 2 count 1000000000000\n" + qp_body},
      {"huge_nv.qp", "heli_qp_v1 nv 100000 nc 2 count 1\n" + qp_body},
      {"oversized.qp", "heli_qp_v1 nv 25 nc 2 count 1\n" + qp_body},
      {"nan.qp", qp_with("H 2 0 0 2", "H 2 nan 0 2")},
      {"short_count.qp", "heli_qp_v1 nv 2 nc 2 count 2\n" + qp_body},
      {"extra.qp", qp_with("f 1 1", "f 1 1 1")},
      {"few.qp", qp_with("H 2 0 0 2", "H 2 0 0")},
      {"not_qp.qp", "hello\n"},
      {"empty.qp", ""},
      {"header.qp", "heli_qp_v1 nv two nc 2 count 1\n" + qp_body},
      {"zero.qp", "heli_qp_v1 nv 2 nc 2 count 0\n"},
      {"indefinite.qp", qp_with("H 2 0 0 2", "H -1 0 0 -1")},
      {"empty.mcap", ""},
      {"text.mcap", "not an mcap file at all\n"},
      {"headerless.mcap", magic + record(3, u32(1) + str("x"))},
      {"garbled.mcap", magic + header + record(3, std::string("\x01\x00", 2) + u32(0xfffffff0u))},
      {"crc.mcap", magic + header + chunk(1, "")},
      {"zstd.mcap", magic + header + chunk(0, "zstd")},
      {"nothing.mcap", magic + header},
      {"file.tty", "not a device\n"},
  };
}

std::vector<Case> cases() {
  const std::string d = kDomain;
  return {
      // Command line: CLI11's message, exit 2 (not its 104-109).
      {"cli", {"sim", "--bogus"}, 2, "--bogus"},
      {"cli", {"sim", "--lockstep", "--realtime", "--domain", d}, 2, "excludes"},
      {"cli", {"sim", "--config", "@missing.yaml"}, 2, "File does not exist: @missing.yaml"},
      {"cli", {"sim", "--config", "@"}, 2, "File is actually a directory: @"},
      {"cli", {}, 2, "A subcommand is required"},
      {"cli", {"frobnicate"}, 2, "unknown command 'frobnicate'"},
      {"cli", {"sim", "--rig", "moon", "--domain", d}, 2, "moon"},
      {"cli", {"sim", "--mode", "onboard", "--domain", d}, 2, "--mode onboard needs a board"},
      {"cli", {"sim", "--rig", "virtual", "--speed", "50", "--domain", d}, 2, "--speed"},
      {"cli", {"setpoint", "--theta", "up", "--psi", "0", "--domain", d}, 2, "--theta"},
      {"cli", {"setpoint", "--psi", "0", "--domain", d}, 2, "--theta is required"},
      {"cli", {"setpoint", "--theta", "0", "--psi", "0", "--timeout", "0", "--domain", d}, 2, "--timeout"},
      {"cli", {"plant", "--duration", "-1", "--domain", d}, 2, "--duration"},
      {"cli", {"sim", "--domain", "300"}, 2, "--domain"},
      {"cli", {"bridge", "--port", "70000", "--domain", d}, 2, "--port"},
      {"cli", {"report"}, 2, "RUN is required"},
      {"cli", {"report", "@no-run"}, 2, "@no-run"},
      {"cli", {"sim", "--log-time", "gps", "--domain", d}, 2, "--log-time"},
      {"cli", {"monitor", "--log-time", "utc", "--domain", d}, 2, "--log-time"},
      {"cli", {"export", "@", "--wide", "@wide.csv"}, 2, "holds no recorded topic with a stamp"},
      {"cli", {"export", "@"}, 2, "--wide is required"},
      {"cli", {"qp"}, 2, "FILE is required"},
      {"cli", {"sim", "--scenario", "@missing.yaml", "--domain", d}, 2, "@missing.yaml"},
      {"cli", {"sim", "--rig", "board", "--domain", d}, 2, "--rig board needs --port"},
      {"cli", {"gateway", "--domain", d}, 2, "--port is required"},
      {"cli", {"gateway", "--port", "/dev/ttyACM0", "--mode", "sideways", "--domain", d}, 2, "sideways"},
      {"cli", {"plant", "--duration", "nan", "--domain", d}, 2, "--duration: Value nan is not a finite number"},
      {"cli", {"sim", "--rig", "virtual", "--speed", "nan", "--domain", d}, 2, "--speed: Value nan is not a finite number"},
      {"cli", {"board-sim", "--speed", "inf", "--domain", d}, 2, "--speed: Value inf is not a finite number"},
      {"cli", {"gateway", "--port", "/dev/null", "--duration", "-nan", "--domain", d}, 2, "--duration: Value -nan"},
      {"cli", {"bridge", "--bind", "999.1.1.1", "--domain", d}, 2, "--bind 999.1.1.1: not a numeric IPv4 or IPv6 address"},
      {"cli", {"sim", "--record", "/proc/heli-run", "--domain", d}, 2, "--record /proc/heli-run: cannot create the folder"},
      {"cli", {"monitor", "--record", "/proc/heli-run/run.mcap", "--quiet", "--domain", d}, 2, "cannot create the folder /proc/heli-run"},
      {"cli", {"monitor", "--record", "@nothing.mcap", "--quiet", "--domain", d}, 2, "nothing.mcap: already holds a recording"},
      {"cli", {"monitor", "--wait-for-topics", "measurement,bogus", "--quiet", "--domain", d}, 2, "'bogus' is not a heli topic"},
      {"cli", {"plant", "--wait-for", "estimatr,controller", "--domain", d}, 2,
       "--wait-for estimatr,controller: 'estimatr' is not a heli node (one of plant, estimator"},
      {"cli", {"estimator", "--wait-for", "recorder,bogus", "--domain", d}, 2, "'bogus' is not a heli node"},
      {"cli", {"controller", "--wait-for", "Recorder", "--domain", d}, 2, "'Recorder' is not a heli node"},
      {"cli", {"controller", "--standby", "--wait-for", "recorder,standby", "--domain", d}, 2, "the standby cannot wait for itself"},
      {"cli", {"plant", "--wait-for", "bridge,plant", "--domain", d}, 2, "the plant cannot wait for itself"},
      {"cli", {"gateway", "--port", "/dev/null", "--wait-for", "board-sim", "--domain", d}, 2, "'board-sim' is not a heli node"},
      // Configuration: the file, the key, the value and the rule.
      {"config", {"sim", "--config", "@syntax.yaml", "--domain", d}, 2, "@syntax.yaml: line 2"},
      {"config", {"sim", "--config", "@unknown.yaml", "--domain", d}, 2, "unknown key 'mpc.foo'"},
      {"config", {"sim", "--config", "@horizon.yaml", "--domain", d}, 2, "mpc.control_horizon = 60: must be in [1, 10]"},
      {"config", {"sim", "--config", "@ts.yaml", "--domain", d}, 2, "mpc.Ts = 0: must be > 0"},
      {"config", {"sim", "--config", "@q.yaml", "--domain", d}, 2, "mpc.Q = [1.2]: needs exactly 2 numbers"},
      {"config", {"sim", "--config", "@umax.yaml", "--domain", d}, 2, "mpc.u_max = [100, 120]: yaw must be in [0, 100]"},
      {"config", {"sim", "--config", "@physics.yaml", "--domain", d}, 2, "plant.physics_step = 1e-07: must be >= 1e-05 s"},
      {"config", {"sim", "--config", "@multiple.yaml", "--domain", d}, 2, "integer multiple of plant.physics_step (0.003)"},
      {"config", {"sim", "--config", "@command_timeout.yaml", "--domain", d}, 2, "timeouts.command = 1000000000: must be in (0, 5] s"},
      {"config", {"sim", "--config", "@estimate_timeout.yaml", "--domain", d}, 2, "timeouts.estimate = 0.01: must be > mpc.Ts"},
      {"config", {"sim", "--config", "@long_run.yaml", "--domain", d}, 2, "run.duration = 100000: must be in (0, 86400] s"},
      {"config", {"sim", "--config", "@short_run.yaml", "--domain", d}, 2, "run.duration = 1e-09: must be in [0.5, 86400] s"},
      {"config", {"sim", "--config", "@domain.yaml"}, 2, "dds.domain = 999: must be in [0, 232]"},
      {"config", {"sim", "--config", "@kind.yaml", "--domain", d}, 2, "estimator.kind = 'magic': must be one of"},
      {"config", {"sim", "--config", "@mass.yaml", "--domain", d}, 2, "model.m_heli = -1: must be > 0 kg"},
      {"config", {"sim", "--config", "@encoder.yaml", "--domain", d}, 2, "plant.encoder_counts = 8: must be 0 or >= 16"},
      {"config", {"sim", "--config", "@theta_max.yaml", "--domain", d}, 2, "setpoints.theta_max = 0.7: must be < plant.pitch_stop"},
      {"config", {"sim", "--config", "@iterations.yaml", "--domain", d}, 2, "mpc.qp.max_iterations = 0: must be >= 1"},
      {"config", {"sim", "--config", "@noise.yaml", "--domain", d}, 2, "plant.noise_std = .nan: not a finite number"},
      {"config", {"sim", "--config", "@list.yaml", "--domain", d}, 2, "the document must be a map of sections"},
      {"config", {"sim", "--config", "@duplicate.yaml", "--domain", d}, 2, "duplicate key 'mpc'"},
      // ... and every node refuses it before it joins the domain.
      {"config", {"plant", "--config", "@horizon.yaml", "--domain", d}, 2, "mpc.control_horizon = 60"},
      {"config", {"estimator", "--config", "@command_timeout.yaml", "--domain", d}, 2, "timeouts.command = 1000000000"},
      {"config", {"controller", "--config", "@physics.yaml", "--domain", d}, 2, "plant.physics_step = 1e-07"},
      {"config", {"monitor", "--config", "@unknown.yaml", "--domain", d}, 2, "unknown key 'mpc.foo'"},
      {"config", {"gateway", "--port", "/dev/ttyACM0", "--config", "@mass.yaml", "--domain", d}, 2, "model.m_heli = -1"},
      {"config", {"board-sim", "--config", "@ts.yaml", "--domain", d}, 2, "mpc.Ts = 0"},
      {"config", {"bridge", "--config", "@kind.yaml", "--domain", d}, 2, "estimator.kind"},
      // Scenarios, checked against the run's config before anything starts.
      {"scenario", {"sim", "--scenario", "@long.yaml", "--record", "@no-run", "--domain", d}, 2,
       "@long.yaml: duration = 100000: must be in [0.5, 86400] s"},
      {"scenario", {"sim", "--scenario", "@tiny.yaml", "--domain", d}, 2, "duration = 1e-09: must be in [0.5, 86400] s"},
      {"scenario", {"sim", "--scenario", "@short.yaml", "--domain", d}, 2, "duration = 0.2: must be in [0.5, 86400] s"},
      {"scenario", {"sim", "--scenario", "@many.yaml", "--domain", d}, 2, "setpoints: 65 entries: at most 64"},
      {"scenario", {"sim", "--scenario", "@steep.yaml", "--domain", d}, 2, "setpoints[0].theta = 0.9: outside [-0.6, 0.6] rad"},
      {"scenario", {"sim", "--scenario", "@nan_psi.yaml", "--domain", d}, 2, "setpoints[0].psi = .nan: not a finite number"},
      {"scenario", {"sim", "--scenario", "@order.yaml", "--domain", d}, 2, "setpoints[1].t = 2: must be >= setpoints[0].t (5)"},
      {"scenario", {"sim", "--scenario", "@late.yaml", "--domain", d}, 2, "setpoints[0].t = 11: outside [0, 10] s"},
      {"scenario", {"sim", "--scenario", "@no_duration.yaml", "--domain", d}, 2, "missing key 'duration'"},
      {"scenario", {"sim", "--scenario", "@typo.yaml", "--domain", d}, 2, "unknown key 'setpionts'"},
      {"scenario", {"sim", "--scenario", "@empty_list.yaml", "--domain", d}, 2, "setpoints = []: must be a non-empty list"},
      {"scenario", {"sim", "--config", "@narrow.yaml", "--scenario", "@half.yaml", "--domain", d}, 2,
       "setpoints[0].theta = 0.5: outside [-0.6, 0.4] rad"},
      {"scenario", {"scenario", "--scenario", "@many.yaml", "--domain", d}, 2, "65 entries"},
      // Set-points by hand: checked before joining the domain.
      {"setpoint", {"setpoint", "--theta", "2.5", "--psi", "0", "--domain", d}, 2, "theta = 2.5: outside [-0.6, 0.6] rad"},
      {"setpoint", {"setpoint", "--theta", "0", "--psi", "4", "--domain", d}, 2, "psi = 4: outside [-3.14159, 3.14159] rad"},
      {"setpoint", {"setpoint", "--theta", "nan", "--psi", "0", "--domain", d}, 2, "theta = .nan: not finite"},
      {"setpoint", {"setpoint", "--theta", "0", "--psi", "inf", "--domain", d}, 2, "psi = .inf: not finite"},
      {"setpoint", {"setpoint", "--theta", "0", "--psi", "0", "--at", "-1", "--domain", d}, 2, "--at -1 rejected"},
      {"setpoint", {"setpoint", "--theta", "0.5", "--psi", "0", "--config", "@narrow.yaml", "--domain", d}, 2,
       "theta = 0.5: outside [-0.6, 0.4] rad"},
      // QP files: the file, the line and the problem.
      {"qp", {"qp", "@huge_count.qp"}, 2, "@huge_count.qp:16: the file ends after 1 QPs; the header announces 1000000000000"},
      {"qp", {"qp", "@huge_nv.qp"}, 2, "@huge_nv.qp:1: nv 100000: must be in [1, 20]"},
      {"qp", {"qp", "@oversized.qp"}, 2, "@oversized.qp:1: nv 25: must be in [1, 20]"},
      {"qp", {"qp", "@nan.qp"}, 2, "@nan.qp:6: 'H' number 2 of 4 is 'nan': not a finite number"},
      {"qp", {"qp", "@short_count.qp"}, 2, "@short_count.qp:16: the file ends after 1 QPs; the header announces 2"},
      {"qp", {"qp", "@extra.qp"}, 2, "@extra.qp:7: 'f' has more than 2 numbers"},
      {"qp", {"qp", "@few.qp"}, 2, "@few.qp:6: 'H' has 3 numbers, needs 4"},
      {"qp", {"qp", "@not_qp.qp"}, 2, "@not_qp.qp:1: not a heli_qp_v1 file"},
      {"qp", {"qp", "@empty.qp"}, 2, "@empty.qp: the file ends where the header"},
      {"qp", {"qp", "@header.qp"}, 2, "@header.qp:1: header must be 'heli_qp_v1 nv <n> nc <n> count <n>'"},
      {"qp", {"qp", "@zero.qp"}, 2, "@zero.qp: no QP in the file"},
      {"qp", {"qp", "@indefinite.qp"}, 2, "@indefinite.qp: qp 0: H is not positive definite"},
      {"qp", {"qp", "@missing.qp"}, 2, "File does not exist: @missing.qp"},
      {"qp", {"qp", "@"}, 2, "File is actually a directory: @"},
      // MCAP files for replay: the file, the record and the problem, before joining the domain.
      {"mcap", {"replay", "@missing.mcap", "--domain", d}, 2, "@missing.mcap: cannot open: No such file or directory"},
      {"mcap", {"replay", "@", "--domain", d}, 2, "@: is a directory, not an MCAP file"},
      {"mcap", {"replay", "@empty.mcap", "--domain", d}, 2, "@empty.mcap: not an MCAP file (no MCAP magic)"},
      {"mcap", {"replay", "@text.mcap", "--domain", d}, 2, "@text.mcap: not an MCAP file (no MCAP magic)"},
      {"mcap", {"replay", "@headerless.mcap", "--domain", d}, 2, "@headerless.mcap: not an MCAP file (no header record)"},
      {"mcap", {"replay", "@garbled.mcap", "--domain", d}, 2, "@garbled.mcap: record (opcode 3) at byte 34: a field at byte 49 needs 4294967280 bytes"},
      {"mcap", {"replay", "@crc.mcap", "--domain", d}, 2, "@crc.mcap: chunk at byte 34 fails its CRC"},
      {"mcap", {"replay", "@zstd.mcap", "--domain", d}, 2, "@zstd.mcap: chunk at byte 34: compressed (zstd)"},
      {"mcap", {"replay", "@nothing.mcap", "--domain", d}, 2, "@nothing.mcap: no messages to replay"},
      {"mcap", {"replay", "@nothing.mcap", "--rate", "-1", "--domain", d}, 2, "--rate -1: must be >= 0"},
      // Serial ports: refused at once when they can never be the board (no 30 s of retries).
      {"serial", {"gateway", "--port", "/dev/null", "--domain", d}, 2, "--port /dev/null: is not a serial device"},
      {"serial", {"gateway", "--port", "/dev/zero", "--domain", d}, 2, "--port /dev/zero: is not a serial device"},
      {"serial", {"gateway", "--port", "@", "--domain", d}, 2, "is a directory, not a serial device"},
      {"serial", {"gateway", "--port", "@file.tty", "--domain", d}, 2, "@file.tty: is not a serial device (not a character device)"},
      {"serial", {"gateway", "--port", "/dev/null", "--baud", "12345", "--domain", d}, 2, "--baud 12345"},
      {"serial", {"sim", "--rig", "board", "--port", "/dev/null", "--domain", d}, 2, "--port /dev/null: is not a serial device"},
      {"serial", {"sim", "--rig", "board", "--port", "@no-such-tty", "--domain", d}, 2, "--port @no-such-tty: no such device"},
      {"serial", {"sim", "--rig", "board", "--port", "@file.tty", "--domain", d}, 2, "not a character device"},
  };
}

std::string expand(const std::string& s, const std::string& dir) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '@') {
      out += s[i];
      continue;
    }
    const bool file = i + 1 < s.size() && (std::isalnum(static_cast<unsigned char>(s[i + 1])) || s[i + 1] == '_');
    out += file ? dir + "/" : dir;  // "@name": a file of the folder; "@" alone: the folder
  }
  return out;
}

TEST(BadInput, EveryCaseExitsWithItsCodeAndNamesTheCulpritBeforeAnyNodeStarts) {
  const std::string dir = test::make_test_dir("bad-input");
  for (const auto& [name, text] : files()) test::write_file(dir + "/" + name, text);
  ParticipantWatch watch;
  Participant watcher(on_domain(test::claim_domain(kCaseDomain)), "bad_input_watch", &watch);
  const std::vector<Case> table = cases();
  ASSERT_GE(table.size(), 60u);
  int index = 0;
  for (const Case& c : table) {
    std::vector<std::string> args;
    std::string line = "heli";
    for (const std::string& a : c.args) {
      args.push_back(expand(a, dir));
      line += " " + args.back();
    }
    SCOPED_TRACE("case " + std::to_string(index) + " (" + c.category + "): " + line);
    const std::size_t seen_before = watch.seen().size();
    Process p(args, dir, "case" + std::to_string(index++));
    // Bad input is refused at once: nothing here may wait for peers, devices or retries.
    ASSERT_TRUE(p.wait(10)) << "still running after 10 s";
    EXPECT_EQ(p.exit_code(), c.code) << p.err() << p.out();
    const std::string culprit = expand(c.names, dir);
    EXPECT_NE((p.err() + p.out()).find(culprit), std::string::npos) << "no '" << culprit << "' in:\n" << p.err() << p.out();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(watch.seen().size(), seen_before) << "a participant appeared on domain " << kCaseDomain;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/no-run")) << "a run folder was made for a refused run";
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // late announcements
  EXPECT_TRUE(watch.seen().empty()) << watch.seen().size() << " participants appeared, the first " << watch.seen()[0];
}

// The watcher's own check: it does see a node that joins the domain (here `heli setpoint`,
// which finds no controller and gives up after 5 s with exit 1); a valid QP file passes, and
// --help is no error.
TEST(BadInput, TheWatcherSeesANodeThatStartsAndValidInputPasses) {
  const std::string dir = test::make_test_dir("bad-input-control");
  for (const auto& [name, text] : files()) test::write_file(dir + "/" + name, text);
  ParticipantWatch watch;
  Participant watcher(on_domain(test::claim_domain(kControlDomain)), "bad_input_watch", &watch);
  Process qp({"qp", dir + "/good.qp"}, dir, "qp");
  ASSERT_TRUE(qp.wait(10));
  EXPECT_EQ(qp.exit_code(), 0) << qp.err();
  for (const std::vector<std::string>& help : {std::vector<std::string>{"--help"}, {"sim", "--help"}, {"check", "--help"}}) {
    Process p(help, dir, "help");
    ASSERT_TRUE(p.wait(10));
    EXPECT_EQ(p.exit_code(), 0) << help[0];
    EXPECT_NE(p.out().find("Usage:"), std::string::npos) << p.out();
  }
  Process lonely({"setpoint", "--theta", "0", "--psi", "0", "--domain", std::to_string(kControlDomain)}, dir, "lonely");
  ASSERT_TRUE(lonely.wait(30));  // --timeout 10 s
  EXPECT_EQ(lonely.exit_code(), 1);
  EXPECT_NE(lonely.err().find("no controller is listening on domain " + std::to_string(kControlDomain)), std::string::npos)
      << lonely.err();
  ASSERT_EQ(watch.seen().size(), 1u);
  EXPECT_EQ(watch.seen()[0], "heli_setpoint");
}

// Counts the controller's answers, from before the set-points are sent (they are volatile).
struct Answers {
  explicit Answers(int domain) : dds(on_domain(test::claim_domain(domain)), "ack_watch"), reader(dds.reader<msg::SetpointAck>(ReaderHistory::all)) {}
  int accepted(double timeout_s, int want) {
    wait_until(
        [&] {
          msg::SetpointAck a;
          while (reader.take(a)) count += a.accepted() ? 1 : 0;
          return count >= want;
        },
        timeout_s);
    return count;
  }
  Participant dds;
  Reader<msg::SetpointAck> reader;
  int count = 0;
};

TEST(BadInput, HeliSetpointReportsTheControllersAnswer) {
  const std::string dir = test::make_test_dir("setpoint-ack");
  const std::string domain = std::to_string(kSetpointDomain);
  const std::string narrow = test::write_file(dir + "/narrow.yaml", "setpoints: {theta_max: 0.4}\n");
  std::string full = "duration: 200\nsetpoints:\n";
  for (int i = 0; i < 63; ++i) full += "  - {t: " + std::to_string(50 + i) + ", theta: 0, psi: 0}\n";
  const std::string schedule = test::write_file(dir + "/full.yaml", full);
  Answers answers(kSetpointDomain);
  // A lone controller takes set-points while it waits for its peers (30 s).
  Process controller({"controller", "--config", narrow, "--domain", domain}, dir, "controller");
  ASSERT_TRUE(wait_until([&] { return answers.reader.matched() > 0; }, 10)) << controller.err();

  Process good({"setpoint", "--theta", "0.3", "--psi", "0", "--domain", domain}, dir, "good");
  ASSERT_TRUE(good.wait(15));
  EXPECT_EQ(good.exit_code(), 0) << good.err();
  EXPECT_NE(good.err().find("accepted: theta 0.3 rad"), std::string::npos) << good.err();
  EXPECT_EQ(answers.accepted(5, 1), 1);

  // Valid for `heli setpoint`'s config (0.6 rad), outside the controller's (0.4 rad).
  Process wide({"setpoint", "--theta", "0.5", "--psi", "0", "--domain", domain}, dir, "wide");
  ASSERT_TRUE(wide.wait(15));
  EXPECT_EQ(wide.exit_code(), 3) << wide.err();
  EXPECT_NE(wide.err().find("the controller refused the set-point (theta 0.5, psi 0, from t = 0 s): theta = 0.5: outside "
                            "[-0.6, 0.4] rad"),
            std::string::npos)
      << wide.err();

  // Fill the schedule (no estimate arrives, so nothing is consumed): the one above and the
  // scenario's 63 future set-points are all taken (their answers are counted), so the next one
  // cannot be.
  Process source({"scenario", "--scenario", schedule, "--domain", domain}, dir, "scenario");
  ASSERT_EQ(answers.accepted(15, 1 + 63), 1 + 63) << controller.err();
  Process late({"setpoint", "--theta", "0.1", "--psi", "0", "--at", "99", "--domain", domain}, dir, "late");
  ASSERT_TRUE(late.wait(15));
  EXPECT_EQ(late.exit_code(), 3) << late.err();
  EXPECT_NE(late.err().find("schedule full: 64 set-points pending"), std::string::npos) << late.err();
  source.signal(SIGTERM);
  controller.signal(SIGTERM);
  EXPECT_TRUE(source.wait(10));
  EXPECT_TRUE(controller.wait(10));
}

// With the MPC on the board, the gateway takes the set-points and answers them.
TEST(BadInput, HeliSetpointReportsTheOnboardGatewaysAnswer) {
  const std::string dir = test::make_test_dir("setpoint-onboard");
  const std::string domain = std::to_string(kOnboardDomain), link = dir + "/board.pty";
  const std::string narrow = test::write_file(dir + "/narrow.yaml", "setpoints: {theta_max: 0.4}\n");
  Participant dds(on_domain(test::claim_domain(kOnboardDomain)), "measurement_watch");  // the gateway arms once it has a reader
  Reader<msg::Measurement> measurements = dds.reader<msg::Measurement>(ReaderHistory::latest);
  Process board({"board-sim", "--config", narrow, "--domain", domain, "--link", link}, dir, "board");
  Process gateway({"gateway", "--config", narrow, "--domain", domain, "--port", link, "--mode", "onboard", "--wait-for", ""},
                  dir, "gateway");
  msg::Measurement m;
  ASSERT_TRUE(wait_until([&] { return measurements.take(m); }, 20)) << gateway.err();

  Process good({"setpoint", "--theta", "0.3", "--psi", "0", "--domain", domain}, dir, "good");
  ASSERT_TRUE(good.wait(15));
  EXPECT_EQ(good.exit_code(), 0) << good.err();
  Process wide({"setpoint", "--theta", "0.5", "--psi", "0", "--domain", domain}, dir, "wide");
  ASSERT_TRUE(wide.wait(15));
  EXPECT_EQ(wide.exit_code(), 3) << wide.err();
  EXPECT_NE(wide.err().find("theta = 0.5: outside [-0.6, 0.4] rad"), std::string::npos) << wide.err();
  for (Process* p : {&gateway, &board}) p->signal(SIGTERM);
  for (Process* p : {&gateway, &board}) EXPECT_TRUE(p->wait(15));
}

}  // namespace
}  // namespace heli
