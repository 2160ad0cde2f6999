// The board side end to end: gateway <-> pseudo-terminal <-> virtual board (the firmware core on
// the nonlinear plant), in both modes; an unplugged UART and a killed controller end in the
// board's failsafe within the 200 ms link timeout, and the gateway reconnects; commands lost
// before the gateway are flown on the plan of the command before.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <regex>

#include "heli/monitor/csv_table.hpp"
#include "e2e_support.hpp"

namespace heli {
namespace {

using test::Process;
using test::at;
using test::child_with_role;
using test::domain_config;
using test::expect_commands_within_limits;
using test::expect_decisions_certified;

void expect_two_step_tracked(const CsvTable& measured) {
  EXPECT_LT(std::abs(at(measured, "theta", 16.95) - 0.2), 0.005);
  EXPECT_LT(std::abs(at(measured, "theta", 31.95)), 0.005);
  EXPECT_LT(std::abs(at(measured, "psi", 46.95) - 0.3), 0.005);
  EXPECT_LT(std::abs(at(measured, "psi", 60.0)), 0.005);
}

double logged_time(const std::string& log, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(log, m, std::regex(pattern + " at t = ([0-9.]+) s"))) return NAN;
  return std::stod(m[1]);
}

TEST(BoardEndToEnd, VirtualBoardFliesTheTwoStepTestInHostControlMode) {
  const std::string dir = test::make_test_dir("vb-host");
  Process sim({"sim", "--rig", "virtual", "--speed", "1", "--config", domain_config(dir, 51), "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(150));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  expect_two_step_tracked(CsvTable::read(dir + "/run/measurement.csv"));
  expect_commands_within_limits(CsvTable::read(dir + "/run/actuator_command.csv"));
  expect_decisions_certified(dir + "/run");
  EXPECT_NE(sim.out().find("theta  0.00 ->  0.20"), std::string::npos) << sim.out();
}

TEST(BoardEndToEnd, VirtualBoardFliesTheTwoStepTestWithTheMpcOnBoard) {
  const std::string dir = test::make_test_dir("vb-onboard");
  Process sim({"sim", "--rig", "virtual", "--mode", "onboard", "--speed", "1", "--config", domain_config(dir, 52), "--record",
               dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(150));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  expect_two_step_tracked(CsvTable::read(dir + "/run/measurement.csv"));
  const CsvTable telemetry = CsvTable::read(dir + "/run/board_telemetry.csv");
  expect_commands_within_limits(telemetry);
  for (double status : telemetry.column("qp_status")) EXPECT_EQ(status, 0.0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/run/actuator_command.csv")) << "the host controller ran";
}

// Board flights run at real time: the board's 200 ms link timeout is board time, and at twice real
// time it left a busy host only 100 ms of wall time (the tests failed safe under load).

// The constrained scenario through the virtual board, in both modes: no failsafe (the board's
// state never 3), every bound reached exactly, every set-point reached: to 0.01 rad with the MPC
// on board, to 0.02 rad from the host, whose commands take effect one board tick later (a
// transport delay the MPC's model does not have).
void fly_constrained_on_the_board(const std::string& mode, int domain) {
  const std::string dir = test::make_test_dir("vb-constrained-" + mode);
  const std::string config = domain_config(dir, domain, Process::slurp(test::kConstrainedDir + "/config.yaml"));
  Process sim({"sim", "--rig", "virtual", "--mode", mode, "--speed", "1", "--config", config, "--scenario",
               test::kConstrainedDir + "/scenario.yaml", "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(150));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable measured = CsvTable::read(dir + "/run/measurement.csv");
  EXPECT_EQ(measured.rows(), 1201u);
  const std::string commands = mode == "host" ? "actuator_command" : "board_telemetry";
  test::expect_constrained_run(CsvTable::read(dir + "/run/" + commands + ".csv"), measured, mode == "host" ? 0.02 : 0.01);
  for (double state : CsvTable::read(dir + "/run/link_status.csv").column("board_state")) EXPECT_NE(state, 3.0);
  if (mode == "host") expect_decisions_certified(dir + "/run");  // on board, the MPC's decisions are not recorded
}

TEST(BoardEndToEnd, ConstrainedScenarioInHostControlMode) { fly_constrained_on_the_board("host", 55); }
TEST(BoardEndToEnd, ConstrainedScenarioWithTheMpcOnBoard) { fly_constrained_on_the_board("onboard", 56); }

TEST(BoardEndToEnd, AnUnpluggedUartPutsTheBoardInFailsafeAndTheGatewayReconnects) {
  const std::string dir = test::make_test_dir("vb-unplug");
  const std::string scenario = test::write_file(dir + "/hold.yaml", "duration: 7\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process sim({"sim", "--rig", "virtual", "--config", domain_config(dir, 53), "--scenario", scenario, "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(test::when_logged(sim, "[gateway] info: running: host control", 60)) << sim.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // 30 samples flown
  const pid_t board = child_with_role(sim.pid(), "board-sim");
  ASSERT_GT(board, 0);
  kill(board, SIGUSR1);
  // Unplugged, the board's device path is gone, as a USB board's device node is: the freed
  // /dev/pts number goes to the next pseudo-terminal opened (here, ours), and the gateway
  // reconnecting through a link left behind would talk to that one (another test's board did).
  ASSERT_TRUE(test::when_logged(sim, "UART unplugged for 1 s", 30)) << sim.err();
  const int other = posix_openpt(O_RDWR | O_NOCTTY);
  ASSERT_GE(other, 0);
  ASSERT_EQ(grantpt(other), 0);
  ASSERT_EQ(unlockpt(other), 0);
  const std::string other_path = ptsname(other);
  std::error_code gone;
  const std::filesystem::path reached = std::filesystem::canonical(dir + "/run/board.pty", gone);
  EXPECT_TRUE(gone || reached != other_path) << "the unplugged board's link leads to another pseudo-terminal, " << other_path;
  close(other);
  ASSERT_TRUE(sim.wait(60));
  // Samples were flown with the motors off: the run says where and exits with its own code.
  ASSERT_EQ(sim.exit_code(), 16) << sim.err();
  EXPECT_NE(sim.out().find(" in failsafe from k="), std::string::npos) << sim.out();
  EXPECT_EQ(sim.out().find("failsafe samples 0"), std::string::npos) << sim.out();
  const std::string log = sim.err();
  const double unplugged = logged_time(log, "UART unplugged for 1 s"), failsafe = logged_time(log, R"(board state failsafe \(fault link lost\))");
  ASSERT_FALSE(std::isnan(unplugged)) << log;
  ASSERT_FALSE(std::isnan(failsafe)) << log;
  EXPECT_LE(failsafe - unplugged, 0.2 + 1e-6);  // the last frame came before the unplug
  EXPECT_GE(failsafe - unplugged, 0.1);
  const CsvTable link = CsvTable::read(dir + "/run/link_status.csv");
  EXPECT_GE(link.column("reconnects").back(), 2.0) << "the gateway did not reconnect";
  bool down = false, up_again = false;
  for (double c : link.column("connected")) {
    down = down || c == 0;
    up_again = up_again || (down && c == 1);
  }
  EXPECT_TRUE(down && up_again);
  EXPECT_EQ(link.column("board_state").back(), 3.0);  // failsafe is left only by disarm + arm
  EXPECT_NE(log.find("serial link up on"), std::string::npos);
  expect_decisions_certified(dir + "/run");
}

// A gateway started by hand in a terminal that is then closed (SIGHUP) stops as on Ctrl-C: it
// disarms the board and exits 0. By default the hangup killed it on the spot, and the board flew
// on its last command until its own link timeout.
TEST(BoardEndToEnd, AHangupStopsTheGatewayWhichDisarmsTheBoard) {
  const std::string dir = test::make_test_dir("vb-hangup");
  const std::string config = domain_config(dir, 189), link = dir + "/board.pty";
  Process board({"board-sim", "--config", config, "--link", link}, dir, "board");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config}, dir, "controller");
  Process gateway({"gateway", "--config", config, "--port", link, "--wait-for", "estimator,controller"}, dir, "gateway");
  ASSERT_TRUE(test::when_logged(gateway, "running: host control", 60)) << gateway.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // 20 samples flown
  gateway.signal(SIGHUP);
  ASSERT_TRUE(gateway.wait(15));
  EXPECT_EQ(gateway.exit_code(), 0) << gateway.err();
  EXPECT_NE(gateway.err().find("finished: board disarmed"), std::string::npos) << gateway.err();
  for (Process* p : {&estimator, &controller, &board}) p->signal(SIGTERM);
  for (Process* p : {&estimator, &controller, &board}) ASSERT_TRUE(p->wait(15));
}

TEST(BoardEndToEnd, AKilledControllerInHostControlModeStopsTheMotors) {
  const std::string dir = test::make_test_dir("vb-kill");
  const std::string config = domain_config(dir, 54), link = dir + "/board.pty";
  Process board({"board-sim", "--config", config, "--link", link}, dir, "board");
  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config}, dir, "controller");
  Process gateway({"gateway", "--config", config, "--port", link, "--wait-for", "estimator,controller,recorder"}, dir, "gateway");
  ASSERT_TRUE(test::when_logged(gateway, "running: host control", 60)) << gateway.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));  // 40 samples flown
  controller.signal(SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  for (Process* p : {&gateway, &estimator, &recorder, &board}) p->signal(SIGTERM);
  for (Process* p : {&gateway, &estimator, &recorder, &board}) ASSERT_TRUE(p->wait(15));

  const CsvTable commands = CsvTable::read(dir + "/run/actuator_command.csv");
  const CsvTable measured = CsvTable::read(dir + "/run/measurement.csv");
  ASSERT_GT(commands.rows(), 20u) << gateway.err();
  const double last_command = commands.column("stamp").back();
  EXPECT_GT(at(measured, "vm_pitch", last_command), 10.0);
  double off_at = NAN;
  const auto& stamp = measured.column("stamp");
  for (std::size_t i = 0; i < stamp.size(); ++i)
    if (stamp[i] > last_command && measured.column("vm_pitch")[i] == 0 && std::isnan(off_at)) off_at = stamp[i];
  ASSERT_FALSE(std::isnan(off_at)) << board.err();
  // The board applies a command at the tick after the sample it answers (+Ts), cuts the motors
  // 200 ms after the last one arrived, and a measurement reports the signal of the sample before
  // it (+Ts): the zero shows at most 200 ms + 2 Ts after the last command's stamp.
  EXPECT_LE(off_at - last_command, 0.2 + 2 * 0.05 + 1e-6) << board.err();
  for (std::size_t i = 0; i < stamp.size(); ++i)
    if (stamp[i] >= off_at) {
      EXPECT_EQ(measured.column("vm_pitch")[i], 0.0) << "t " << stamp[i];
    }
  // The gateway knows it too: it disarmed the board itself (a measurement without its command
  // for 200 ms), or saw the board fail safe first; either way it stopped forwarding commands.
  const std::string said = gateway.err();
  EXPECT_TRUE(said.find("failsafe: controller silent: board disarmed") != std::string::npos ||
              said.find("failsafe: board in failsafe (fault ") != std::string::npos)
      << said;
  expect_decisions_certified(dir + "/run", config);
}

// Commands lost on their way to the gateway (faults.drop_percent: 4 % of the datagrams it
// receives, at random) never reach the board, which flies each such sample on the plan the
// command before carried: the flight goes on without a failsafe, and the gateway says how many
// samples that took (link_status board_plan_samples). A board without the plan, or a gateway not
// forwarding it, fails safe at the first lost command; 4 lost in a row (0.2 s) would still be one.
TEST(BoardEndToEnd, CommandsLostBeforeTheGatewayAreFlownOnThePlanWithoutAFailsafe) {
  const std::string dir = test::make_test_dir("vb-lossy");
  const std::string config = domain_config(dir, 57), link = dir + "/board.pty";
  const std::string lossy = test::write_file(dir + "/gateway.yaml", "dds: {domain: 57}\nfaults: {drop_percent: 4}\n");
  const std::string scenario =
      test::write_file(dir + "/step.yaml", "duration: 15\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 1, theta: 0.15, psi: 0}\n");
  Process board({"board-sim", "--config", config, "--link", link}, dir, "board");
  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config, "--wait-setpoints"}, dir, "controller");
  Process setpoints({"scenario", "--config", config, "--scenario", scenario}, dir, "setpoints");
  Process gateway({"gateway", "--config", lossy, "--port", link, "--duration", "15", "--wait-for",
                   "estimator,controller,recorder,setpoints"},
                  dir, "gateway");
  ASSERT_TRUE(gateway.wait(120));
  EXPECT_EQ(gateway.exit_code(), 0) << gateway.err();
  for (Process* p : {&setpoints, &controller, &estimator, &recorder, &board}) p->signal(SIGTERM);
  for (Process* p : {&setpoints, &controller, &estimator, &recorder, &board}) ASSERT_TRUE(p->wait(15));

  const CsvTable link_status = CsvTable::read(dir + "/run/link_status.csv");
  ASSERT_GT(link_status.rows(), 5u);
  const std::vector<double>& states = link_status.column("board_state");
  EXPECT_EQ(std::count(states.begin(), states.end(), 3.0), 0) << "the board failed safe: " << gateway.err();
  const double planned = link_status.column("board_plan_samples").back();
  std::printf("samples flown on the plan: %.0f of 300\n", planned);
  EXPECT_GT(planned, 0.0) << "no command was lost, or the board did not fly the plan: " << gateway.err();
  EXPECT_LT(planned, 150.0);  // ~4 % of 300 samples (more if commands came late), not every one
  EXPECT_NE(gateway.err().find("samples flown on the plan (their command was missing)"), std::string::npos) << gateway.err();
  const CsvTable measured = CsvTable::read(dir + "/run/measurement.csv");
  EXPECT_LT(std::abs(at(measured, "theta", 14.9) - 0.15), 0.02);
  EXPECT_LT(std::abs(at(measured, "psi", 14.9)), 0.02);
  expect_commands_within_limits(CsvTable::read(dir + "/run/actuator_command.csv"));
}

}  // namespace
}  // namespace heli
