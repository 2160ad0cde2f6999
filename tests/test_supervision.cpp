// The launcher's supervision, end to end over real processes: faults injected with
// `heli sim --fault`, frozen nodes named by their lost heartbeat, honest exit codes for failsafe
// runs, and recordings that lose nothing beside two CPU-heavy processes.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>

#include "e2e_support.hpp"

namespace heli {
namespace {

using test::Process;
using test::domain_config;
using test::when_logged;
using test::gone;

// The pid in "... (pid N)" after `text` in `log`, or -1.
pid_t pid_after(const std::string& log, const std::string& text) {
  const auto at = log.find(text);
  if (at == std::string::npos) return -1;
  const auto pid = log.find("(pid ", at);
  return pid == std::string::npos ? -1 : std::stoi(log.substr(pid + 5));
}

// A process that only burns CPU, killed when it goes out of scope.
class CpuHog {
 public:
  CpuHog() : pid_(fork()) {
    if (pid_ == 0)
      for (volatile unsigned long i = 0;; ++i) {
      }
  }
  ~CpuHog() {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }

 private:
  pid_t pid_;
};

std::string scenario_file(const std::string& dir, double duration) {
  return test::write_file(dir + "/scenario.yaml", "duration: " + std::to_string(duration) +
                                                      "\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 1, theta: 0.1, psi: 0.1}\n");
}

struct FrozenCase {
  const char* node;
  bool board;  // flown on the virtual board (gateway, board) or the Bullet plant
  int domain, exit_code;
};

// Named in test listings (ctest shows a parameter's value) by its node, not as raw bytes.
void PrintTo(const FrozenCase& c, std::ostream* out) { *out << c.node << " on domain " << c.domain; }

class FrozenNode : public testing::TestWithParam<FrozenCase> {};

// SIGSTOP through --fault: waitpid cannot see it, the heartbeat does. The launcher names the node
// (within 2 s of the fault, measured here, generously: the heartbeat's lease is 0.75 s), kills it
// (a stopped process must not outlive the run) and exits with the node's code.
TEST_P(FrozenNode, IsNamedWithin2sAndTheRunStopsWithItsCode) {
  const FrozenCase c = GetParam();
  const std::string dir = test::make_test_dir(std::string("frozen-") + c.node);
  std::vector<std::string> args = {"sim", "--config", domain_config(dir, c.domain), "--scenario", scenario_file(dir, 8),
                                   "--record", dir + "/run", "--fault", std::string(c.node) + ":stop@2"};
  if (c.board) args.insert(args.end(), {"--rig", "virtual"});
  else args.push_back("--realtime");
  Process sim(args, dir, "sim");
  const auto stopped = when_logged(sim, "--fault " + std::string(c.node) + ":stop@2 at t = ", 60);
  ASSERT_TRUE(stopped.has_value()) << sim.err();
  const auto named = when_logged(sim, "the " + std::string(c.node) + " (pid ", 10);
  ASSERT_TRUE(named.has_value()) << sim.err();
  EXPECT_LT(*named - *stopped, 2.0) << sim.err();
  ASSERT_TRUE(sim.wait(30));
  EXPECT_EQ(sim.exit_code(), c.exit_code) << sim.err();
  const std::string log = sim.err();
  EXPECT_NE(log.find("is frozen: no heartbeat"), std::string::npos) << log;
  const pid_t frozen = pid_after(log, "stop the " + std::string(c.node));
  ASSERT_GT(frozen, 0) << log;
  EXPECT_NE(kill(frozen, 0), 0) << "the stopped " << c.node << " outlived the run";
}

INSTANTIATE_TEST_SUITE_P(EveryNode, FrozenNode,
                         testing::Values(FrozenCase{"plant", false, 100, 10}, FrozenCase{"estimator", false, 101, 11},
                                         FrozenCase{"controller", false, 102, 12}, FrozenCase{"gateway", true, 103, 10},
                                         FrozenCase{"board", true, 104, 15}),
                         [](const testing::TestParamInfo<FrozenCase>& info) { return std::string(info.param.node); });

// A killed controller is an expected fault: the run goes on, the plant fails safe, and the run
// exits 16 with the first failsafe sample in its summary.
TEST(Supervision, AKilledControllerEndsTheRunWithTheFailsafeCodeAndSaysWhere) {
  const std::string dir = test::make_test_dir("fault-kill");
  // 60 s of rig time: a lockstep plant flies ~3500 samples/s, and the kill must land well before
  // the end even when a busy machine delays it.
  Process sim({"sim", "--config", domain_config(dir, 105), "--scenario", scenario_file(dir, 60), "--record", dir + "/run",
               "--fault", "controller:kill@2"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 16) << sim.err();
  EXPECT_NE(sim.err().find("the controller is gone (killed by --fault)"), std::string::npos) << sim.err();
  EXPECT_NE(sim.out().find("FAILSAFE: plant in failsafe from k="), std::string::npos) << sim.out();
  EXPECT_EQ(sim.out().find("failsafe samples 0"), std::string::npos) << sim.out();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_EQ(truth.column("failsafe").back(), 1.0);
}

// The board's failsafe (its link silent for 300 ms while the gateway is stopped, then continued)
// counts like the plant's: exit 16, and the summary names the board and the sample.
TEST(Supervision, ABoardFailsafeEndsTheRunWithTheFailsafeCode) {
  const std::string dir = test::make_test_dir("fault-board");
  Process sim({"sim", "--rig", "virtual", "--config", domain_config(dir, 106), "--scenario", scenario_file(dir, 6),
               "--record", dir + "/run", "--fault", "gateway:stop@2", "--fault", "gateway:cont@2.3"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 16) << sim.err();
  // The board (link lost) or, first, the gateway (it disarms the board when commands stop).
  EXPECT_NE(sim.out().find(" in failsafe from k="), std::string::npos) << sim.out();
  EXPECT_EQ(sim.out().find("failsafe samples 0"), std::string::npos) << sim.out();
}

// A board-sim paused for 0.3 s (a stalled host) is not a silent controller: the gateway times the
// controller from the measurements it has to answer, and the board-sim restarts its clock instead
// of racing through ticks that read no frame. The flight goes on with no failsafe sample.
TEST(Supervision, APausedBoardSimIsNeitherAFailsafeNorASilentController) {
  const std::string dir = test::make_test_dir("pause-board");
  Process sim({"sim", "--rig", "virtual", "--config", domain_config(dir, 152), "--scenario", scenario_file(dir, 6),
               "--record", dir + "/run", "--fault", "board:stop@2", "--fault", "board:cont@2.3"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
  EXPECT_NE(sim.err().find("behind real time: clock restarted from now"), std::string::npos) << sim.err();
  EXPECT_EQ(sim.err().find("disarming the board"), std::string::npos) << sim.err();
  EXPECT_NE(sim.out().find("failsafe samples 0"), std::string::npos) << sim.out();
  for (double state : CsvTable::read(dir + "/run/link_status.csv").column("board_state")) EXPECT_NE(state, 3.0);
}

// A restart is not a failure of the node: the launcher waits for the new process's heartbeat. A
// node killed by an earlier fault is started again too.
TEST(Supervision, ARestartedControllerIsNotNamedAsFailed) {
  const std::string dir = test::make_test_dir("fault-restart");
  Process sim({"sim", "--realtime", "--config", domain_config(dir, 107), "--scenario", scenario_file(dir, 6), "--record",
               dir + "/run", "--fault", "controller:restart@2", "--fault", "estimator:kill@2.5", "--fault",
               "estimator:restart@3"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  const std::string log = sim.err();
  EXPECT_NE(log.find("the controller restarted (pid"), std::string::npos) << log;
  EXPECT_NE(log.find("the estimator restarted (pid"), std::string::npos) << "a killed node restarts too\n" << log;
  EXPECT_NE(sim.exit_code(), 11) << log;
  EXPECT_NE(sim.exit_code(), 12) << log;
  EXPECT_EQ(log.find("is frozen"), std::string::npos) << log;
  // The new controller flew: commands after the restart.
  const CsvTable commands = CsvTable::read(dir + "/run/actuator_command.csv");
  EXPECT_GT(commands.column("stamp").back(), 4.0);
}

// A restarted recorder continues the files of the one it replaces, and the durable writers fill
// in what was flown while none ran: one row per sample, none twice (exit 17 otherwise).
TEST(Supervision, ARestartedRecorderLeavesACompleteRecordingWithNoDuplicate) {
  const std::string dir = test::make_test_dir("fault-recorder-restart");
  Process sim({"sim", "--realtime", "--config", domain_config(dir, 114), "--scenario", scenario_file(dir, 6), "--record",
               dir + "/run", "--fault", "recorder:kill@2", "--fault", "recorder:restart@3"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
  EXPECT_NE(sim.err().find("the recorder restarted (pid"), std::string::npos) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  ASSERT_EQ(truth.rows(), 121u);  // 6 s at 50 ms, k = 0..120
  for (std::size_t i = 0; i < truth.rows(); ++i) ASSERT_EQ(truth.column("k")[i], double(i));
}

// A restarted plant flies a new epoch from k = 0; the killed one's last sample may have died with
// it, every other sample of both epochs is in the recording (exit 17 otherwise).
TEST(Supervision, ARestartedPlantFliesANewEpochAndTheRecordingHoldsBoth) {
  const std::string dir = test::make_test_dir("fault-plant-restart");
  Process sim({"sim", "--realtime", "--config", domain_config(dir, 113), "--scenario", scenario_file(dir, 5), "--record",
               dir + "/run", "--fault", "plant:restart@2"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  const std::string log = sim.err();
  EXPECT_NE(log.find("the plant restarted (pid"), std::string::npos) << log;
  for (int code : {10, 17, 18}) EXPECT_NE(sim.exit_code(), code) << log;
  const CsvTable m = CsvTable::read(dir + "/run/measurement.csv");
  std::map<double, std::size_t> per_epoch;
  for (double e : m.column("epoch")) ++per_epoch[e];
  ASSERT_EQ(per_epoch.size(), 2u) << "two epochs: the killed plant's and the new one's";
  const double last_epoch = m.column("epoch").back();
  EXPECT_EQ(per_epoch[last_epoch], 101u) << "the new plant flew the whole 5 s";
}

// `heli ARGS` with one fault of tests/launcher_faults.cpp (`variable` = `value`) preloaded into it
// and every process it starts.
Process with_launcher_fault(const char* variable, const char* value, const std::vector<std::string>& args,
                            const std::string& dir) {
  struct Preloaded {  // for the Process started below, not for this test's later ones
    Preloaded(const char* variable, const char* value) : variable(variable) {
      setenv("LD_PRELOAD", HELI_LAUNCHER_FAULTS, 1);
      setenv(variable, value, 1);
    }
    ~Preloaded() {
      unsetenv("LD_PRELOAD");
      unsetenv(variable);
    }
    const char* variable;
  } preloaded(variable, value);
  return Process(args, dir, "sim");
}

// A node that cannot be started (its fork fails, as at the user's process limit) ends the run
// with its own code, and the nodes started before it exit on the SIGTERM that stops them: one
// stopped between its fork and its exec lost the signal and ran on until it was killed 5 s later.
TEST(Supervision, ANodeThatCannotBeStartedEndsTheRunWithItsCodeAndTheOthersStopOnTheirSigterm) {
  const std::string dir = test::make_test_dir("fork-fails");
  const std::string config = domain_config(dir, 186);
  Process sim = with_launcher_fault("HELI_FAIL_FORK_AT", "5",  // plant, estimator, controller, setpoints, recorder
                                    {"sim", "--config", config, "--no-plot", "--record", dir + "/run"}, dir);
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 14) << sim.err();
  EXPECT_NE(sim.err().find("cannot start the recorder: fork: Resource temporarily unavailable"), std::string::npos)
      << sim.err();
  EXPECT_EQ(sim.err().find("did not exit within"), std::string::npos) << sim.err();
}

// A node that ignores SIGTERM (here the estimator, which runs until it is stopped) does not hang
// the launcher: it is killed once the 5 s grace ends, the run ends with its code, and the log says
// where its threads were waiting, so that the hang can be found afterwards.
TEST(Supervision, ANodeThatIgnoresSigtermIsKilledAndTheLogSaysWhereItsThreadsWaited) {
  const std::string dir = test::make_test_dir("ignores-sigterm");
  const std::string config = domain_config(dir, 188);
  Process sim = with_launcher_fault("HELI_IGNORE_SIGTERM_IN", "estimator",
                                    {"sim", "--config", config, "--scenario", scenario_file(dir, 3), "--no-plot", "--record",
                                     dir + "/run"},
                                    dir);
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 11) << sim.err();
  const std::regex named(R"(the estimator \(pid \d+\) did not exit within 5 s of SIGTERM: killing it \(main thread [A-Z] in \S+; \d+ others: \d+ in )");
  EXPECT_TRUE(std::regex_search(sim.err(), named)) << sim.err();
  EXPECT_NE(sim.err().find("the estimator was killed by signal 9"), std::string::npos) << sim.err();
}

// A launcher that dies (kill -9, the OOM killer) takes its nodes with it: the kernel sends each
// SIGTERM, and it stops as if the launcher had stopped it (the recorder closes its MCAP file).
// Before, they flew the rest of the run unsupervised.
TEST(Supervision, AKilledLauncherTakesItsNodesWithIt) {
  const std::string dir = test::make_test_dir("launcher-killed");
  Process sim({"sim", "--realtime", "--no-plot", "--config", domain_config(dir, 187), "--scenario", scenario_file(dir, 60),
               "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(when_logged(sim, "[plant] info: running", 60)) << sim.err();
  std::map<std::string, pid_t> nodes;
  for (const char* role : {"plant", "estimator", "controller", "scenario", "monitor"}) {
    nodes[role] = test::child_with_role(sim.pid(), role);
    ASSERT_GT(nodes[role], 0) << role;
  }
  kill(sim.pid(), SIGKILL);
  ASSERT_TRUE(sim.wait(10));
  for (const auto& [role, pid] : nodes) {
    for (int i = 0; i < 1000 && !gone(pid); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    EXPECT_TRUE(gone(pid)) << role << " (pid " << pid << ") outlived the launcher by 10 s";
    if (!gone(pid)) kill(pid, SIGKILL);
  }
  EXPECT_TRUE(when_logged(sim, "[recorder] info: wrote " + dir + "/run/run.mcap", 1)) << sim.err();
}

// The hot standby is a node of the run like the others: frozen, it is named with its own code.
TEST(Supervision, AFrozenStandbyIsNamedWithItsCode) {
  const std::string dir = test::make_test_dir("frozen-standby");
  Process sim({"sim", "--realtime", "--standby", "--config", domain_config(dir, 115), "--scenario", scenario_file(dir, 6),
               "--record", dir + "/run", "--fault", "standby:stop@2"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 19) << sim.err();
  EXPECT_NE(sim.err().find("the standby (pid "), std::string::npos) << sim.err();
  EXPECT_NE(sim.err().find("is frozen: no heartbeat"), std::string::npos) << sim.err();
}

TEST(Supervision, TheHelpListsEveryExitCode) {
  const std::string dir = test::make_test_dir("sim-help");
  Process help({"sim", "--help"}, dir, "help");
  ASSERT_TRUE(help.wait(10));
  EXPECT_EQ(help.exit_code(), 0);
  for (const char* code : {"0 success", "2 bad input", "10 the plant or gateway", "11 the estimator", "12 the controller",
                           "13 the set-point source", "14 the recorder", "15 the virtual board", "16 samples were flown in failsafe",
                           "17 the recording misses", "18 the run did not end", "19 the hot-standby controller", "130 interrupted",
                           "--fault"})
    EXPECT_NE(help.out().find(code), std::string::npos) << code << "\n" << help.out();
}

TEST(Supervision, BadFaultsAreRefusedBeforeAnythingStarts) {
  const std::string dir = test::make_test_dir("fault-bad");
  const struct {
    std::string fault, message;
  } cases[] = {{"board:kill@1", "there is no board in this run"},
               {"standby:stop@1", "there is no standby in this run"},
               {"plant-kill", "expected NODE:ACTION@T"},
               {"pilot:kill@1", "unknown node 'pilot'"},
               {"plant:pause@1", "unknown action 'pause'"},
               {"plant:kill@-1", "must be a time >= 0 s"},
               {"plant:kill@soon", "must be a time >= 0 s"}};
  for (const auto& c : cases) {
    Process sim({"sim", "--config", domain_config(dir, 108), "--record", dir + "/run", "--fault", c.fault}, dir, "sim");
    ASSERT_TRUE(sim.wait(30));
    EXPECT_EQ(sim.exit_code(), 2) << c.fault;
    EXPECT_NE(sim.err().find(c.message), std::string::npos) << c.fault << ": " << sim.err();
    EXPECT_FALSE(std::filesystem::exists(dir + "/run")) << c.fault << ": a node started";
  }
}

// Nothing the loop published is missing from the recording, though two CPU-heavy processes compete
// with the loop and the recorder for the 2 cores: one row per flown sample of the plant's topics,
// each k once, and every command that reached the plant with its estimate and status. In lockstep
// that is every topic's every sample; in real time a loop node that falls behind answers only the
// newest sample (by design), so the controller's topics may skip one that the plant never got.
void expect_complete_recording(const std::string& run, std::size_t samples, bool lockstep) {
  const CsvTable truth = CsvTable::read(run + "/plant_truth.csv");
  std::set<double> commanded;
  for (std::size_t i = 0; i < truth.rows(); ++i)
    if (truth.column("command_latency")[i] >= 0) commanded.insert(truth.column("k")[i]);
  for (const char* topic : {"measurement", "state_estimate", "actuator_command", "controller_status", "plant_truth"}) {
    const CsvTable t = CsvTable::read(run + "/" + topic + ".csv");
    const auto& k = t.column("k");
    const std::set<double> recorded(k.begin(), k.end());
    EXPECT_EQ(recorded.size(), t.rows()) << topic << ": a k recorded twice";
    const bool plants = std::string(topic) == "measurement" || std::string(topic) == "plant_truth";
    if (plants || lockstep) {
      EXPECT_EQ(t.rows(), samples) << topic;
      continue;
    }
    for (double c : commanded) EXPECT_EQ(recorded.count(c), 1u) << topic << ": k " << c << " reached the plant, not the recording";
  }
}

TEST(Supervision, ALockstepRecordingIsCompleteBesideTwoCpuHogs) {
  const std::string dir = test::make_test_dir("hogs-lockstep");
  CpuHog a, b;
  Process sim({"sim", "--config", domain_config(dir, 109), "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(180));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  expect_complete_recording(dir + "/run", 1201, true);  // the 60 s two-step test at 20 Hz
}

// The loop's nodes run SCHED_FIFO, as a real-time loop on a busy machine should (at the normal
// scheduler a starved controller once missed the 200 ms timeout, with the suite beside the hogs);
// the recorder, whose completeness this checks, stays on the normal scheduler beside the hogs.
TEST(Supervision, ARealTimeRecordingIsCompleteBesideTwoCpuHogs) {
  const std::string dir = test::make_test_dir("hogs-realtime");
  CpuHog a, b;
  Process sim({"sim", "--realtime", "--rt-priority", "10", "--config", domain_config(dir, 111), "--scenario",
               scenario_file(dir, 20), "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  expect_complete_recording(dir + "/run", 401, false);
}

}  // namespace
}  // namespace heli
