// Tuning like a control engineer (issue 12), over the real processes of `heli sim` (Bullet
// plant, estimator, controller over Fast DDS, lockstep): set-point preview, the pre-filter and
// the tuning sweep `heli tune`.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>

#include <filesystem>
#include <map>
#include <sstream>
#include <thread>

#include "heli/common/step_metrics.hpp"
#include "heli/monitor/csv_table.hpp"
#include "e2e_support.hpp"

namespace heli {
namespace {

using test::Process;
using test::at;
using test::domain_config;

// The two-step test of MODEL.md §7: when each set-point step comes, and on which output.
struct Step { double t; const char* output; double from, to; };
const Step kSteps[] = {{2, "theta", 0, 0.2}, {17, "theta", 0.2, 0}, {32, "psi", 0, 0.3}, {47, "psi", 0.3, 0}};

// Flies the two-step test with `extra` config; the run's folder.
std::string fly(const std::string& dir, int domain, const std::string& extra, std::string* out = nullptr) {
  Process sim({"sim", "--config", domain_config(dir, domain, extra), "--record", dir + "/run"}, dir, "sim");
  EXPECT_TRUE(sim.wait(180));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
  if (out) *out = sim.out();
  return dir + "/run";
}

// Integrated squared error of both outputs (plant truth) against the scenario's set-points.
double integrated_squared_error(const CsvTable& truth) {
  const auto& t = truth.column("stamp");
  double ise = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    double sp[2] = {0, 0};
    for (const Step& s : kSteps)
      if (s.t <= t[i] + 1e-9) sp[std::string(s.output) == "psi"] = s.to;
    ise += (std::pow(truth.column("theta")[i] - sp[0], 2) + std::pow(truth.column("psi")[i] - sp[1], 2)) * 0.05;
  }
  return ise;
}

TEST(Tuning, PreviewMovesTheRigBeforeEachStepAndLowersTheTrackingErrorOnTheBulletPlant) {
  const std::string held = fly(test::make_test_dir("preview-held"), 142, "");
  const std::string ahead = fly(test::make_test_dir("preview-ahead"), 143, "mpc: {preview: true}\n");
  const CsvTable truth_held = CsvTable::read(held + "/plant_truth.csv"), truth_ahead = CsvTable::read(ahead + "/plant_truth.csv");
  const double ise_held = integrated_squared_error(truth_held), ise_ahead = integrated_squared_error(truth_ahead);
  EXPECT_LT(ise_ahead, 0.8 * ise_held) << "ISE with preview " << ise_ahead << ", without " << ise_held;
  for (const Step& s : kSteps) {
    SCOPED_TRACE(std::string(s.output) + " step at " + std::to_string(s.t));
    const auto moved = [&](const CsvTable& truth) { return (at(truth, s.output, s.t) - s.from) / (s.to - s.from); };
    EXPECT_GT(moved(truth_ahead), 0.05);  // on its way before the step
    EXPECT_LT(std::abs(moved(truth_held)), 0.01);
  }
  test::expect_decisions_certified(ahead);  // each decision re-solved with its preview, from the recording
}

TEST(Tuning, ThePrefilterMeetsThePapersSpecificationWithUnder2PercentOvershoot) {
  const std::string dir = test::make_test_dir("prefilter");
  std::string out;
  const std::string run = fly(dir, 144, "prefilter: {rise_time: [3.2, 0], damping: [1.3, 1]}\n", &out);
  // The step table: rise and overshoot of every step, against the raw set-point steps.
  for (const Step& s : kSteps) {
    char head[64];
    std::snprintf(head, sizeof head, "%-5s %5.2f -> %5.2f", s.output, s.from, s.to);
    const auto at_row = out.find(head);
    ASSERT_NE(at_row, std::string::npos) << out;
    double rise = NAN, overshoot = NAN;
    ASSERT_EQ(std::sscanf(out.c_str() + at_row + std::strlen(head), " %lf s (%*[^)]) %lf %%", &rise, &overshoot), 2) << out;
    EXPECT_LT(rise, 4.0) << head;
    EXPECT_LT(overshoot, 2.0) << head;
  }
  // The filtered set-point is what the controller recorded and tracked; the report draws both.
  const CsvTable commands = CsvTable::read(run + "/actuator_command.csv");
  const double mid = at(commands, "setpoint_0", 3.5);
  EXPECT_GT(mid, 0.01);
  EXPECT_LT(mid, 0.19);
  EXPECT_EQ(at(commands, "setpoint_1", 32.5), 0.3);  // psi is not filtered
  EXPECT_NE(Process::slurp(run + "/report.gp").find("filtered set-point"), std::string::npos);
  test::expect_decisions_certified(run);
}

// The worst figures over the steps of a run, as heli tune states them, computed here from the
// plant's truth with the step windows of the two-step test.
std::vector<double> worst_figures(const CsvTable& truth) {
  const double ends[] = {17, 32, 47, 60};
  std::vector<double> worst = {0, 0, 0, 0};
  for (std::size_t i = 0; i < 4; ++i) {
    const Step& s = kSteps[i];
    const StepMetrics m = step_metrics({s.output, s.t, ends[i], s.from, s.to}, truth.column("stamp"), truth.column(s.output));
    const double v[] = {m.rise_time, m.overshoot, m.settling_time, m.steady_state_error};
    for (int j = 0; j < 4; ++j) worst[j] = std::isnan(v[j]) || std::isnan(worst[j]) ? NAN : std::max(worst[j], v[j]);
  }
  return worst;
}

// tune.csv, by column name; the rows in grid order.
std::vector<std::map<std::string, std::string>> read_tune_csv(const std::string& path) {
  std::istringstream in(Process::slurp(path));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  for (std::stringstream h(line); std::getline(h, line, ',');) header.push_back(line);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::map<std::string, std::string> row;
    std::stringstream cells(line);
    for (const std::string& name : header) std::getline(cells, row[name], ',');
    rows.push_back(row);
  }
  return rows;
}

// heli tune killed (kill -9, the OOM killer) takes its runs with it: each heli sim gets SIGTERM
// and stops its nodes, as on Ctrl-C. Before, the runs flew on to their end with no one to read
// them.
TEST(Tuning, AKilledTuneTakesItsRunsWithIt) {
  const std::string dir = test::make_test_dir("tune-killed");
  // 60 000 lockstep samples: several seconds of flight on any machine.
  const std::string scenario = test::write_file(dir + "/long.yaml", "duration: 3000\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process tune({"tune", "--config", domain_config(dir, 191), "--scenario", scenario, "--grid", "R=1,2", "--jobs", "2",
                "--out", dir + "/tune"},
               dir, "tune");
  const auto flying = [&] {
    for (const char* id : {"001", "002"})
      if (Process::slurp(dir + "/tune/" + id + "/sim.log").find("[plant] info: running") == std::string::npos) return false;
    return true;
  };
  for (int i = 0; i < 600 && !flying(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(flying()) << "the two runs did not start flying within 60 s";
  const std::vector<pid_t> runs = test::children_with_role(tune.pid(), "sim");
  ASSERT_EQ(runs.size(), 2u);
  kill(tune.pid(), SIGKILL);
  ASSERT_TRUE(tune.wait(10));
  for (pid_t pid : runs) {
    for (int i = 0; i < 1000 && !test::gone(pid); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    EXPECT_TRUE(test::gone(pid)) << "heli sim (pid " << pid << ") outlived heli tune by 10 s";
    if (!test::gone(pid)) kill(pid, SIGKILL);
  }
  for (const char* id : {"001", "002"}) {
    const std::string log = Process::slurp(dir + "/tune/" + id + "/sim.log");
    EXPECT_NE(log.find("interrupted"), std::string::npos) << id << ":\n" << log;
    EXPECT_EQ(log.find("[plant] info: finished: flew 60001 samples"), std::string::npos) << id << " flew on to its end:\n" << log;
  }
}

TEST(Tuning, TuneOnA3x3GridReproducesSingleSimRunsExactly) {
  const std::string dir = test::make_test_dir("tune");
  Process tune({"tune", "--config", domain_config(dir, 160), "--grid", "R=0.5,1,2", "--grid", "rise_time=0,2.5:0,3.2:0",
                "--spec", "rise<=4,overshoot<=5", "--sort", "overshoot", "--jobs", "64", "--out", dir + "/tune"},
               dir, "tune");
  ASSERT_TRUE(tune.wait(300));
  ASSERT_EQ(tune.exit_code(), 0) << tune.err();
  const int cpus = int(std::max(1u, std::thread::hardware_concurrency()));
  if (cpus < 64) {
    EXPECT_NE(tune.err().find("--jobs 64 capped at " + std::to_string(cpus)), std::string::npos) << tune.err();
  }
  const auto rows = read_tune_csv(dir + "/tune/tune.csv");
  ASSERT_EQ(rows.size(), 9u);
  const char* R[] = {"0.5", "1", "2"};
  const char* rise[] = {"0", "2.5", "3.2"};
  for (int i = 0; i < 9; ++i) {
    const std::string extra = std::string("mpc: {R: [") + R[i / 3] + ", " + R[i / 3] + "]}\nprefilter: {rise_time: [" + rise[i % 3] + ", 0]}\n";
    SCOPED_TRACE(extra);
    const std::string run = fly(test::make_test_dir("tune-single-" + std::to_string(i)), 170, extra);
    const CsvTable single = CsvTable::read(run + "/plant_truth.csv");
    char id[8];
    std::snprintf(id, sizeof id, "%03d", i + 1);
    const CsvTable swept = CsvTable::read(dir + "/tune/" + id + "/run/plant_truth.csv");
    // Every sample's command came (lockstep): no sample held for a command timeout, which made
    // a flight unrepeatable when the controller was ready before it listened for estimates.
    for (const CsvTable* run_truth : {&single, &swept})
      for (std::size_t r = 0; r < run_truth->rows(); ++r)
        ASSERT_GE(run_truth->column("command_latency")[r], 0) << "no command for k=" << r;
    EXPECT_EQ(swept.column("theta"), single.column("theta"));  // the same flight, sample for sample
    EXPECT_EQ(swept.column("psi"), single.column("psi"));
    const std::vector<double> worst = worst_figures(single);
    const char* columns[] = {"rise", "overshoot", "settling", "sse"};
    for (int j = 0; j < 4; ++j) EXPECT_EQ(std::strtod(rows[i].at(columns[j]).c_str(), nullptr), worst[j]) << columns[j];
    EXPECT_EQ(rows[i].at("r_pitch"), R[i / 3]);
  }
  // The table: every tuning, marked against the spec, those meeting it first by overshoot.
  const std::string out = tune.out();
  EXPECT_NE(out.find("9 tunings flown in"), std::string::npos) << out;
  EXPECT_NE(out.find("meets"), std::string::npos) << out;
  const auto first = out.find("meets"), last_meets = out.rfind("meets");
  EXPECT_LT(first, last_meets);
  double previous = -1;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    if (line.find(" meets") == std::string::npos || line.find("tunings flown") != std::string::npos) continue;
    std::istringstream cells(line);
    std::string id, label_r, label_rise;
    double r = 0, overshoot = 0;
    cells >> id >> label_r >> label_rise >> r >> overshoot;
    EXPECT_LE(r, 4.0) << line;
    EXPECT_LE(overshoot, 5.0) << line;
    EXPECT_GE(overshoot, previous) << line;
    previous = overshoot;
  }
  EXPECT_GT(std::filesystem::file_size(dir + "/tune/tune.png"), 10000u);
}

// A lockstep flight is a function of its config, however late its samples: a sweep on a busy
// machine (two flights at once beside CPU hogs) compares flights whose nodes were stalled for
// hundreds of ms. The estimator stopped for 0.4 s, twice the estimate timeout, must not restart
// its filter, nor the controller its estimate stream (a sweep's flight once differed from its
// single run from the sample after such a stall).
TEST(Tuning, ALockstepFlightIsTheSameThroughANodeStalledPastTheTimeouts) {
  const CsvTable undisturbed = CsvTable::read(fly(test::make_test_dir("stall-ref"), 182, "") + "/plant_truth.csv");
  const std::string dir = test::make_test_dir("stall");
  Process sim({"sim", "--config", domain_config(dir, 183), "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(test::when_logged(sim, "[plant] info: running:", 60)) << sim.err();
  const pid_t estimator = test::child_with_role(sim.pid(), "estimator");
  ASSERT_GT(estimator, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(estimator, SIGSTOP);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  kill(estimator, SIGCONT);
  ASSERT_TRUE(sim.wait(180));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable stalled = CsvTable::read(dir + "/run/plant_truth.csv");
  const auto& latency = stalled.column("command_latency");
  ASSERT_GE(*std::max_element(latency.begin(), latency.end()), 0.35) << "the stall did not fall inside the flight";
  EXPECT_EQ(stalled.column("theta"), undisturbed.column("theta"));
  EXPECT_EQ(stalled.column("psi"), undisturbed.column("psi"));
  EXPECT_EQ(sim.err().find("estimating from measurement k=0"), sim.err().rfind("estimating from measurement k="))
      << "the estimator re-synchronised after the stall:\n" << sim.err();
}

TEST(Tuning, BadSpecsGridsAndFilterParametersAreRefusedBeforeAnythingRuns) {
  const std::string dir = test::make_test_dir("tune-bad");
  const std::string config = domain_config(dir, 171);
  const std::string cyclic = test::write_file(dir + "/cyclic.yaml", "- &t {mpc: {R: [2, 2]}, again: *t}\n");
  struct Case { std::vector<std::string> args; const char* names; };
  const Case cases[] = {
      {{"--grid", "R=1,2", "--spec", "rize<=4"}, "'rize' is not a metric"},
      {{"--grid", "R=1,2", "--spec", "overshoot<=x"}, "the bound of overshoot 'x' is not a finite number"},
      {{"--grid", "R=1,2", "--spec", "rise=4"}, "'rise=4' must be METRIC<=V"},
      {{"--grid", "R=1,2", "--sort", "speed"}, "--sort speed: not a metric"},
      {{"--grid", "R=1,abc"}, "mpc.R = ['abc', 'abc']"},
      {{"--grid", "R=-1"}, "mpc.R = [-1, -1]: r_pitch must be > 0"},
      {{"--grid", "foo=1,2"}, "--grid foo=1,2: 'foo' is not a config key"},
      {{"--grid", "R"}, "--grid R: must be KEY=V1,V2"},
      {{"--grid", "R="}, "--grid R=: an empty value"},
      {{"--list", cyclic}, "an alias refers to a node that contains it"},
      {{"--grid", "p=50:60"}, "mpc.prediction_horizon takes one value"},
      {{"--grid", "rise_time=0.01"}, "prefilter.rise_time = [0.01, 0.01]: theta must be 0 or >= 2 mpc.Ts"},
      {{"--grid", "wn=1", "--grid", "rise_time=3"}, "prefilter.rise_time = [3, 3]: theta must be 0 when prefilter.natural_frequency is set"},
      {{"--grid", "zeta=0"}, "prefilter.damping = [0, 0]: theta must be in (0, 10]"},
      {{"--grid", "m=20"}, "mpc.control_horizon = 20"},
      {{}, "give the tunings with --grid"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = {"tune", "--config", config, "--out", dir + "/out"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    Process tune(args, dir, "tune");
    ASSERT_TRUE(tune.wait(30));
    EXPECT_EQ(tune.exit_code(), 2) << c.names;
    EXPECT_NE(tune.err().find(c.names), std::string::npos) << tune.err();
    EXPECT_FALSE(std::filesystem::exists(dir + "/out")) << "a run started for " << c.names;
  }
}

}  // namespace
}  // namespace heli
