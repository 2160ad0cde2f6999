// `heli check RUN` on recordings made here from the shared file's 801 certified QPs (half of them
// with active constraints): an honest recording passes, and every kind of tampering is caught and
// named by its k: a move off the optimum, a state that does not give that move, a command beyond
// its bounds, a hold the QP did not call for, a recording checked against another config.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

#include "heli/config/config.hpp"
#include "heli/controller/qp_file.hpp"
#include "heli/monitor/csv_format.hpp"
#include "process_support.hpp"

namespace heli {
namespace {

using test::Process;

// One command per QP of the file, as the controller records it: u projected onto the bounds.
std::vector<msg::ActuatorCommand> honest_commands() {
  const MpcTuning t = default_config().mpc;
  std::vector<msg::ActuatorCommand> out;
  for (const QpRecord& qp : read_qp_file(HELI_TEST_DATA_DIR "/mpc_qps.txt")) {
    msg::ActuatorCommand c;
    c.k(std::uint32_t(qp.index));
    c.stamp(qp.index * t.Ts);
    for (int i = 0; i < 6; ++i) c.xi()[i] = qp.xi(i);
    double du[2], u[2];
    for (int i = 0; i < 2; ++i) {
      c.u_prev()[i] = qp.uprev(i);
      c.setpoint()[i] = qp.ysp(i);
      du[i] = std::clamp(qp.x(i), -t.du_max[i], t.du_max[i]);
      u[i] = std::clamp(qp.uprev(i) + du[i], t.u_min[i], t.u_max[i]);
    }
    c.vm_pitch(u[0]);
    c.vm_yaw(u[1]);
    c.du_pitch(du[0]);
    c.du_yaw(du[1]);
    c.qp_status(0);
    out.push_back(c);
  }
  return out;
}

struct Checked {
  int code;
  std::string out, err;
};

// Writes RUN/config.yaml and RUN/actuator_command.csv, then runs `heli check RUN`.
Checked check(const std::string& name, const std::vector<msg::ActuatorCommand>& commands,
              const Config& config = default_config()) {
  const std::string dir = test::make_test_dir("check-" + name);
  const std::string run = dir + "/run";
  std::filesystem::create_directories(run);
  std::ofstream(run + "/config.yaml") << describe_config(config);
  std::ofstream csv(run + "/actuator_command.csv");
  write_csv_header(csv, msg::ActuatorCommand{});
  for (const auto& c : commands) write_csv_row(csv, c);
  csv.close();
  Process p({"check", run}, dir, "check");
  EXPECT_TRUE(p.wait(60));
  return {p.exit_code(), p.out(), p.err()};
}

// The first QP of the file whose optimum has an active constraint (a "random" one).
std::size_t constrained_row(const std::vector<msg::ActuatorCommand>& commands) {
  const auto qps = read_qp_file(HELI_TEST_DATA_DIR "/mpc_qps.txt");
  for (std::size_t i = 0; i < qps.size(); ++i)
    if (qps[i].active.cwiseAbs().sum() > 0 && commands[i].k() == std::uint32_t(qps[i].index)) return i;
  ADD_FAILURE() << "no QP with an active constraint";
  return 0;
}

TEST(Check, AnHonestRecordingPassesWithItsSummary) {
  const Checked c = check("honest", honest_commands());
  EXPECT_EQ(c.code, 0) << c.err;
  EXPECT_NE(c.out.find("heli check: 801 decisions checked (801 optimal, 0 held), all within 1e-9"), std::string::npos)
      << c.out;
}

TEST(Check, AMoveOffTheOptimumIsNamedByItsK) {
  auto commands = honest_commands();
  const std::size_t row = constrained_row(commands);
  commands[row].du_pitch(commands[row].du_pitch() - 1e-6);
  commands[row].vm_pitch(commands[row].vm_pitch() - 1e-6);
  const Checked c = check("move", commands);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("k=" + std::to_string(commands[row].k()) + ": the recorded move du = ["), std::string::npos) << c.err;
  EXPECT_NE(c.err.find("is not the optimum's first block"), std::string::npos) << c.err;
}

TEST(Check, AStateThatDoesNotGiveTheMoveIsCaught) {
  auto commands = honest_commands();
  commands[300].xi()[4] += 0.01;  // y(k) of theta
  const Checked c = check("state", commands);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("k=" + std::to_string(commands[300].k()) + ": "), std::string::npos) << c.err;
}

TEST(Check, ACommandBeyondItsBoundsFailsExactly) {
  auto commands = honest_commands();
  commands[10].vm_yaw(std::nextafter(100.0, 200.0));
  Checked c = check("bound", commands);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("k=" + std::to_string(commands[10].k()) + ": u_yaw = 100.00000000000001 % outside [0, 100]"),
            std::string::npos)
      << c.err;
  commands = honest_commands();
  commands[20].du_pitch(std::nextafter(-5.0, -6.0));
  c = check("rate", commands);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("du_pitch = -5.0000000000000009 % beyond the rate limit 5"), std::string::npos) << c.err;
}

TEST(Check, AHoldTheQpDidNotCallForIsCaught) {
  auto commands = honest_commands();
  commands[5].qp_status(1);  // iteration limit
  commands[5].held(true);
  const Checked c = check("held", commands);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("recorded as held (QP status 1), but the rebuilt QP is optimal"), std::string::npos) << c.err;
}

TEST(Check, AnotherConfigGivesOtherOptima) {
  Config other = default_config();
  other.mpc.R[0] = 2.0;
  const Checked c = check("config", honest_commands(), other);
  EXPECT_EQ(c.code, 1);
  EXPECT_NE(c.err.find("k="), std::string::npos) << c.err;
}

TEST(Check, AGarbledRowIsBadInputNamingItsFileRowAndColumn) {
  const std::string dir = test::make_test_dir("check-garbled");
  std::ofstream(dir + "/config.yaml") << describe_config(default_config());
  std::ofstream csv(dir + "/actuator_command.csv");
  write_csv_header(csv, msg::ActuatorCommand{});
  write_csv_row(csv, honest_commands()[0]);
  csv << "1,0,0.05,2x7.1,3.5,0,0,0,0,0,0,0,0,27,3.5,0,0,0,0\n";
  csv.close();
  Process p({"check", dir}, dir, "check");
  ASSERT_TRUE(p.wait(30));
  EXPECT_EQ(p.exit_code(), 2);
  EXPECT_NE(p.err().find(dir + "/actuator_command.csv:3: column 4 is '2x7.1', not a number"), std::string::npos) << p.err();
}

// A binary or garbled cell is quoted with its bytes escaped: it cannot write control sequences
// (here: clear the screen) to the user's terminal.
TEST(Check, AGarbledCellIsQuotedWithItsControlBytesEscaped) {
  const std::string dir = test::make_test_dir("check-binary");
  std::ofstream(dir + "/config.yaml") << describe_config(default_config());
  std::ofstream csv(dir + "/actuator_command.csv");
  write_csv_header(csv, msg::ActuatorCommand{});
  csv << "1,0,0.05,\x1b[2J\xff,3.5,0,0,0,0,0,0,0,0,27,3.5,0,0,0,0\n";
  csv.close();
  Process p({"check", dir}, dir, "check");
  ASSERT_TRUE(p.wait(30));
  EXPECT_EQ(p.exit_code(), 2);
  EXPECT_NE(p.err().find("actuator_command.csv:2: column 4 is '\\x1b[2J\\xff', not a number"), std::string::npos) << p.err();
  EXPECT_EQ(p.err().find('\x1b'), std::string::npos) << "a raw escape byte reached the terminal";
}

TEST(Check, AFolderThatIsNoRunIsBadInput) {
  const std::string dir = test::make_test_dir("check-empty");
  Process none({"check", dir}, dir, "none");
  ASSERT_TRUE(none.wait(30));
  EXPECT_EQ(none.exit_code(), 2);
  EXPECT_NE(none.err().find(dir + "/config.yaml: cannot read file"), std::string::npos) << none.err();
  std::ofstream(dir + "/config.yaml") << "";
  Process onboard({"check", dir}, dir, "onboard");
  ASSERT_TRUE(onboard.wait(30));
  EXPECT_EQ(onboard.exit_code(), 2);
  EXPECT_NE(onboard.err().find(dir + "/actuator_command.csv: no such file"), std::string::npos) << onboard.err();
}

}  // namespace
}  // namespace heli
