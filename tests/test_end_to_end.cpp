// End to end, in separate processes over real Fast DDS: `heli sim` flies the two-step test, a
// bad config stops everything before any node starts, a set-point sent by hand is tracked, and a
// killed controller brings the motors to 0 within the 200 ms command timeout.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <regex>

#include "heli/controller/qp_file.hpp"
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

TEST(EndToEnd, SimFliesTheTwoStepTestAndReachesEverySetpoint) {
  const std::string dir = test::make_test_dir("sim");
  Process sim({"sim", "--config", domain_config(dir, 41), "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_LT(std::abs(at(truth, "theta", 16.95) - 0.2), 0.005);
  EXPECT_LT(std::abs(at(truth, "theta", 31.95)), 0.005);
  EXPECT_LT(std::abs(at(truth, "psi", 46.95) - 0.3), 0.005);
  EXPECT_LT(std::abs(at(truth, "psi", 60.0)), 0.005);
  const CsvTable commands = CsvTable::read(dir + "/run/actuator_command.csv");
  expect_commands_within_limits(commands);
  for (const char* topic : {"measurement", "state_estimate", "actuator_command", "controller_status", "plant_truth"})
    EXPECT_EQ(CsvTable::read(dir + "/run/" + topic + ".csv").rows(), 1201u) << topic << " lost samples";
  for (double failsafe : truth.column("failsafe")) EXPECT_EQ(failsafe, 0.0);
  // The step table, with MODEL.md's reference beside the run's figures.
  EXPECT_NE(sim.out().find("theta  0.00 ->  0.20"), std::string::npos) << sim.out();
  EXPECT_NE(sim.out().find("(2.15)"), std::string::npos);
  EXPECT_NE(sim.out().find("recorded in " + dir + "/run"), std::string::npos);
  // Each node's peak memory (VmHWM, read by the launcher while the node ran): above the 10 MiB
  // that a Fast DDS participant alone takes, so it was read, and no more than a node can need.
  for (const char* node : {"plant", "estimator", "controller", "setpoints", "recorder"}) {
    std::smatch figure;
    const std::string out = sim.out();
    ASSERT_TRUE(std::regex_search(out, figure, std::regex(std::string("peak memory .*[:,] ") + node + " ([0-9.]+) MiB")))
        << node << "\n" << out;
    EXPECT_GT(std::stod(figure[1]), 10.0) << node;
    EXPECT_LT(std::stod(figure[1]), 200.0) << node;
  }
  // The run's report: Figure 2 as PNG and SVG, and the very step table the launcher printed.
  EXPECT_GT(std::filesystem::file_size(dir + "/run/report.png"), 10000u);
  expect_decisions_certified(dir + "/run");
  EXPECT_NE(Process::slurp(dir + "/run/report.svg").find("<svg"), std::string::npos);
  const std::string table = Process::slurp(dir + "/run/report.txt");
  ASSERT_FALSE(table.empty());
  EXPECT_NE(sim.out().find(table), std::string::npos) << table;
}

TEST(EndToEnd, ConstrainedScenarioBindsEveryBoundWithNoFailsafeAndReachesEverySetpoint) {
  const std::string dir = test::make_test_dir("constrained");
  const std::string config = domain_config(dir, 47, Process::slurp(test::kConstrainedDir + "/config.yaml"));
  Process sim({"sim", "--config", config, "--scenario", test::kConstrainedDir + "/scenario.yaml", "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  test::expect_constrained_run(CsvTable::read(dir + "/run/actuator_command.csv"), truth, 0.005);
  for (double failsafe : truth.column("failsafe")) ASSERT_EQ(failsafe, 0.0);
  // The plant, which saturates and slews like the real motors, had nothing to clip or refuse.
  EXPECT_EQ(truth.column("commands_clipped").back(), 0.0);
  EXPECT_EQ(truth.column("commands_rejected").back(), 0.0);
  expect_decisions_certified(dir + "/run");  // every decision at its constraints, too
  // The report's zoomed axes of the control signals hold the bounds they reach, and draw them.
  const std::string script = Process::slurp(dir + "/run/report.gp");
  EXPECT_NE(script.find("title 'u_min'"), std::string::npos);
  EXPECT_NE(script.find("title 'u_max'"), std::string::npos);
}

TEST(EndToEnd, TheReportRejectsAFolderThatIsNotARun) {
  const std::string dir = test::make_test_dir("report");
  Process report({"report", dir}, dir, "report");
  ASSERT_TRUE(report.wait(30));
  EXPECT_EQ(report.exit_code(), 2);
  EXPECT_NE(report.err().find("is not a run folder"), std::string::npos) << report.err();
}

TEST(EndToEnd, KalmanFilterFliesARealisticRigWithNoiseLagAndMismatch) {
  const std::string dir = test::make_test_dir("kalman");
  const std::string extra =
      "estimator: {kind: kalman}\n"
      "plant: {noise_std: 0.0005, motor_lag: 0.05, mismatch: {B_p: 0.12, J_eq_y: 0.05}}\n";
  Process sim({"sim", "--config", domain_config(dir, 42, extra), "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_LT(std::abs(at(truth, "theta", 16.95) - 0.2), 0.005);
  EXPECT_LT(std::abs(at(truth, "psi", 46.95) - 0.3), 0.005);
  expect_commands_within_limits(CsvTable::read(dir + "/run/actuator_command.csv"));
  expect_decisions_certified(dir + "/run");
}

TEST(EndToEnd, ABadConfigExitsNonZeroNamingTheKeyBeforeAnyNodeStarts) {
  const std::string dir = test::make_test_dir("badconfig");
  const std::string config = test::write_file(dir + "/bad.yaml", "mpc:\n  control_horizon: 60\n");
  Process sim({"sim", "--config", config, "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(30));
  EXPECT_EQ(sim.exit_code(), 2);
  EXPECT_NE(sim.err().find("mpc.control_horizon = 60"), std::string::npos) << sim.err();
  EXPECT_FALSE(std::filesystem::exists(dir + "/run")) << "a node started";

  const std::string scenario = test::write_file(dir + "/bad_scenario.yaml", "duration: 10\nsetpoints:\n  - {t: 0, theta: 0.9, psi: 0}\n");
  Process bad_scenario({"sim", "--scenario", scenario, "--record", dir + "/run"}, dir, "sim2");
  ASSERT_TRUE(bad_scenario.wait(30));
  EXPECT_EQ(bad_scenario.exit_code(), 2);
  EXPECT_NE(bad_scenario.err().find("setpoints[0].theta = 0.9"), std::string::npos) << bad_scenario.err();

  Process bad_flag({"sim", "--lockstep", "--realtime"}, dir, "sim3");
  ASSERT_TRUE(bad_flag.wait(30));
  EXPECT_NE(bad_flag.exit_code(), 0);
  EXPECT_NE(bad_flag.err().find("excludes"), std::string::npos) << bad_flag.err();
}

// Running the same command twice must not lose the first flight: a --record folder that holds a
// recording is refused (exit 2, naming it) and left as it was; --overwrite replaces it.
TEST(EndToEnd, ARecordFolderThatHoldsARecordingIsRefusedUnlessOverwritten) {
  const std::string dir = test::make_test_dir("record-twice");
  const std::string config = domain_config(dir, 177);
  const std::string scenario = test::write_file(dir + "/short.yaml", "duration: 1\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  const std::string recording = dir + "/run/run.mcap";
  const auto fly = [&](const std::string& name, const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"sim", "--config", config, "--scenario", scenario, "--no-plot", "--record", dir + "/run"};
    args.insert(args.end(), extra.begin(), extra.end());
    Process sim(args, dir, name);
    EXPECT_TRUE(sim.wait(90)) << name;
    return std::make_pair(sim.exit_code(), sim.err());
  };
  ASSERT_EQ(fly("first", {}).first, 0);
  const auto written = std::filesystem::last_write_time(recording);
  const auto [code, err] = fly("again", {});
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find("--record " + dir + "/run: already holds a recording"), std::string::npos) << err;
  EXPECT_EQ(std::filesystem::last_write_time(recording), written) << "the first recording was touched";
  EXPECT_EQ(fly("overwrite", {"--overwrite"}).first, 0);
  EXPECT_NE(std::filesystem::last_write_time(recording), written) << "--overwrite did not record";
}

TEST(EndToEnd, ASetpointSentByHandIsTrackedAndABadOneRejected) {
  const std::string dir = test::make_test_dir("setpoint");
  const std::string config = domain_config(dir, 43);
  const std::string scenario = test::write_file(dir + "/hold.yaml", "duration: 9\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process sim({"sim", "--realtime", "--config", config, "--scenario", scenario, "--record", dir + "/run"}, dir, "sim");
  std::this_thread::sleep_for(std::chrono::seconds(2));
  Process bad({"setpoint", "--config", config, "--theta", "2.5", "--psi", "0"}, dir, "bad");
  ASSERT_TRUE(bad.wait(10));
  EXPECT_EQ(bad.exit_code(), 2);
  EXPECT_NE(bad.err().find("theta"), std::string::npos) << bad.err();
  Process good({"setpoint", "--config", config, "--theta", "0.1", "--psi", "-0.1"}, dir, "good");
  ASSERT_TRUE(good.wait(10));
  EXPECT_EQ(good.exit_code(), 0) << good.err();
  ASSERT_TRUE(sim.wait(60));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_LT(std::abs(at(truth, "theta", 9.0) - 0.1), 0.01);  // 6 s after a 0.1 rad step
  EXPECT_LT(std::abs(at(truth, "psi", 9.0) + 0.1), 0.01);
  expect_decisions_certified(dir + "/run");
}

// The plant's watchdog alone: nodes started one by one (as on separate hosts), real time.
TEST(EndToEnd, AKilledControllerBringsTheMotorsToZeroWithin200ms) {
  const std::string dir = test::make_test_dir("kill");
  const std::string config = domain_config(dir, 44);
  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config}, dir, "controller");
  Process plant({"plant", "--config", config, "--realtime", "--duration", "5", "--wait-for", "estimator,controller,recorder"},
                dir, "plant");
  ASSERT_TRUE(test::when_logged(plant, "info: running:", 60)) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // 50 samples flown
  controller.signal(SIGKILL);
  ASSERT_TRUE(plant.wait(30));
  EXPECT_EQ(plant.exit_code(), 0) << plant.err();
  EXPECT_NE(plant.err().find("motors off"), std::string::npos) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  recorder.signal(SIGTERM);
  estimator.signal(SIGTERM);
  ASSERT_TRUE(recorder.wait(10));

  const CsvTable commands = CsvTable::read(dir + "/run/actuator_command.csv");
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  ASSERT_GT(commands.rows(), 20u) << "the loop never ran";
  const double last_command = commands.column("stamp").back();
  const auto& stamp = truth.column("stamp");
  const auto& failsafe = truth.column("failsafe");
  double off_at = NAN;
  for (std::size_t i = 0; i < stamp.size(); ++i) {
    if (failsafe[i] == 0) {
      EXPECT_TRUE(std::isnan(off_at)) << "failsafe released at t = " << stamp[i];
      continue;
    }
    if (std::isnan(off_at)) off_at = stamp[i];
    EXPECT_EQ(truth.column("vm_pitch")[i], 0.0);
    EXPECT_EQ(truth.column("vm_yaw")[i], 0.0);
  }
  ASSERT_FALSE(std::isnan(off_at)) << "the motors never went off";
  EXPECT_GT(last_command, 2.0);
  EXPECT_LE(off_at - last_command, 0.2 + 1e-9);
  EXPECT_GT(at(truth, "vm_pitch", last_command), 10.0);  // it was flying until then
  expect_decisions_certified(dir + "/run", config);
}

TEST(EndToEnd, TheLauncherNamesTheNodeThatDied) {
  const std::string dir = test::make_test_dir("child");
  const std::string scenario = test::write_file(dir + "/hold.yaml", "duration: 20\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process sim({"sim", "--realtime", "--config", domain_config(dir, 45), "--scenario", scenario, "--record", dir + "/run"},
              dir, "sim");
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  const pid_t controller = child_with_role(sim.pid(), "controller");
  ASSERT_GT(controller, 0);
  kill(controller, SIGKILL);
  ASSERT_TRUE(sim.wait(30));
  EXPECT_EQ(sim.exit_code(), 12);
  EXPECT_NE(sim.err().find("the controller (pid " + std::to_string(controller) + ") was killed by signal 9"),
            std::string::npos)
      << sim.err();
  EXPECT_EQ(child_with_role(sim.pid(), "plant"), -1);
  expect_decisions_certified(dir + "/run");  // every decision up to the kill
}

// The sockets (inode numbers) that process `pid` holds open beyond stdin, stdout and stderr, which
// a node shares with the launcher by design.
std::set<std::string> sockets_of(pid_t pid) {
  std::set<std::string> sockets;
  for (const auto& fd : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/fd")) {
    if (std::stoi(fd.path().filename().string()) <= 2) continue;
    std::error_code gone;
    const std::string target = std::filesystem::read_symlink(fd.path(), gone).string();
    if (target.rfind("socket:", 0) == 0) sockets.insert(target);
  }
  return sockets;
}

// A node holds none of the launcher's sockets: they held its participant's ports (its UDP
// sockets, inherited through fork and exec) for as long as they lived.
TEST(EndToEnd, NoNodeHoldsTheLaunchersSockets) {
  const std::string dir = test::make_test_dir("fds");
  const std::string scenario = test::write_file(dir + "/long.yaml", "duration: 600\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process sim({"sim", "--lockstep", "--no-plot", "--config", domain_config(dir, 185), "--scenario", scenario, "--record",
               dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(test::when_logged(sim, "[plant] info: running", 60)) << sim.err();
  const std::set<std::string> launchers = sockets_of(sim.pid());
  ASSERT_FALSE(launchers.empty()) << "the launcher's participant has sockets";
  for (const char* role : {"plant", "estimator", "controller", "scenario", "monitor"}) {
    const pid_t node = child_with_role(sim.pid(), role);
    ASSERT_GT(node, 0) << role << ":\n" << sim.err();
    std::vector<std::string> shared;
    const std::set<std::string> own = sockets_of(node);
    std::set_intersection(own.begin(), own.end(), launchers.begin(), launchers.end(), std::back_inserter(shared));
    EXPECT_TRUE(shared.empty()) << role << " holds " << shared.size() << " of the launcher's " << launchers.size() << " sockets";
  }
  ASSERT_TRUE(sim.wait(120));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
}

// The data-sharing segments in /dev/shm of the writers of process `pid` (Fast DDS 2.9 puts the
// low 16 bits of the pid into bytes 4 and 5 of a participant's GUID prefix, which names them).
std::vector<std::string> data_sharing_segments_of(pid_t pid) {
  char owner[16];
  std::snprintf(owner, sizeof owner, ".%02x.%02x.", unsigned(pid) & 0xff, (unsigned(pid) >> 8) & 0xff);
  std::vector<std::string> segments;
  for (const auto& entry : std::filesystem::directory_iterator("/dev/shm")) {
    const std::string name = entry.path().filename();
    // fast_datasharing_01.0f.HH.HH.PP.PP.RR.RR.<participant>_<entity>
    if (name.rfind("fast_datasharing_", 0) == 0 && name.compare(28, 7, owner) == 0) segments.push_back(name);
  }
  return segments;
}

// With the shared-memory transport, a node killed by a signal cannot unlink its writers'
// data-sharing segments (megabytes each); the launcher removes them once the run is over, and
// only those: the segments of live writers are mapped.
TEST(EndToEnd, ASharedMemoryRunLeavesNoSegmentOfTheNodeThatWasKilled) {
  const std::string dir = test::make_test_dir("shm-killed");
  const std::string scenario = test::write_file(dir + "/hold.yaml", "duration: 20\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  const std::string config = test::write_file(dir + "/config.yaml", "dds: {domain: " + std::to_string(test::claim_domain(184)) + ", transport: shm}\n");
  Process sim({"sim", "--realtime", "--config", config, "--scenario", scenario, "--record", dir + "/run"}, dir, "sim");
  std::this_thread::sleep_for(std::chrono::milliseconds(3500));
  const pid_t estimator = child_with_role(sim.pid(), "estimator");
  ASSERT_GT(estimator, 0);
  ASSERT_FALSE(data_sharing_segments_of(estimator).empty()) << "the estimator's writers share their samples";
  kill(estimator, SIGKILL);
  ASSERT_TRUE(sim.wait(30));
  EXPECT_EQ(sim.exit_code(), 11) << sim.err();
  EXPECT_TRUE(data_sharing_segments_of(estimator).empty());
  EXPECT_NE(sim.err().find("data-sharing segments ("), std::string::npos) << sim.err();
}

// On a link that drops a tenth of the datagrams (faults.drop_percent, real time) the run goes on
// without a failsafe, and the summary counts the samples no command reached, as the recording has
// them. The timeouts are the README's for lossy links: at the default 0.2 s, 4 commands lost in a
// row (a quarter of them are) end in a failsafe, and do within seconds beside two CPU hogs.
TEST(EndToEnd, ALossyRunCountsTheSamplesWithoutTheirCommand) {
  const std::string dir = test::make_test_dir("lossy-sim");
  const std::string scenario = test::write_file(dir + "/step.yaml", "duration: 8\nsetpoints:\n  - {t: 1, theta: 0.1, psi: 0}\n");
  Process sim({"sim", "--realtime", "--config", test::write_file(dir + "/config.yaml", "dds: {domain: " + std::to_string(test::claim_domain(48)) + ", transport: udp}\nfaults: {drop_percent: 10}\ntimeouts: {command: 0.5, estimate: 0.5}\n"),
               "--scenario", scenario, "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  std::size_t without = 0;
  for (std::size_t r = 0; r < truth.rows(); ++r) {
    EXPECT_EQ(truth.column("failsafe")[r], 0) << "k=" << r;
    without += truth.column("command_latency")[r] < 0;
  }
  ASSERT_GT(without, 0u) << "no command was lost at 10 % loss";
  EXPECT_NE(sim.out().find("samples without their command: " + std::to_string(without) + " (bridged by the last command's plan"),
            std::string::npos)
      << sim.out();
}

TEST(EndToEnd, CtrlCStopsEveryNode) {
  const std::string dir = test::make_test_dir("sigint");
  const std::string scenario = test::write_file(dir + "/hold.yaml", "duration: 30\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process sim({"sim", "--realtime", "--config", domain_config(dir, 46), "--scenario", scenario, "--record", dir + "/run"},
              dir, "sim");
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  std::vector<pid_t> nodes;
  for (const char* role : {"plant", "estimator", "controller", "scenario", "monitor"}) nodes.push_back(child_with_role(sim.pid(), role));
  for (pid_t p : nodes) ASSERT_GT(p, 0);
  sim.signal(SIGINT);
  ASSERT_TRUE(sim.wait(15));
  EXPECT_EQ(sim.exit_code(), 130) << sim.err();
  for (pid_t p : nodes) EXPECT_NE(kill(p, 0), 0) << "node " << p << " still running";
  expect_decisions_certified(dir + "/run");
}

TEST(EndToEnd, TheQpToolSolvesTheSharedFileAndWritesOneLinePerQp) {
  const std::string dir = test::make_test_dir("qp");
  Process qp({"qp", HELI_TEST_DATA_DIR "/mpc_qps.txt", "--out", dir + "/solutions.txt"}, dir, "qp");
  ASSERT_TRUE(qp.wait(60));
  ASSERT_EQ(qp.exit_code(), 0) << qp.err();
  EXPECT_NE(qp.out().find("801 QPs: solve time median"), std::string::npos) << qp.out();
  const auto qps = read_qp_file(HELI_TEST_DATA_DIR "/mpc_qps.txt");
  std::ifstream solutions(dir + "/solutions.txt");
  std::string line;
  std::size_t n = 0;
  for (; std::getline(solutions, line); ++n) {
    std::istringstream fields(line);
    int index = -1;
    fields >> index;
    ASSERT_EQ(index, qps[n].index);
    for (int i = 0; i < qps[n].x.size(); ++i) {
      double v = NAN;
      fields >> v;
      EXPECT_NEAR(v, qps[n].x(i), 1e-9) << "qp " << index;
    }
  }
  EXPECT_EQ(n, qps.size());

  Process missing({"qp", dir + "/none.txt"}, dir, "missing");
  ASSERT_TRUE(missing.wait(10));
  EXPECT_NE(missing.exit_code(), 0);
  EXPECT_NE(missing.err().find("none.txt"), std::string::npos) << missing.err();
  const std::string broken = test::write_file(dir + "/broken.txt", "heli_qp_v1 nv 10 nc 10 count 1\nqp 0 x\nxi 1 2\n");
  Process bad({"qp", broken}, dir, "bad");
  ASSERT_TRUE(bad.wait(10));
  EXPECT_NE(bad.exit_code(), 0);
  EXPECT_NE(bad.err().find("broken.txt:3"), std::string::npos) << bad.err();
}

}  // namespace
}  // namespace heli
