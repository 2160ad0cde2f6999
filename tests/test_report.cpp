// `heli report` on the folder of `heli monitor --record` (no config.yaml, no scenario.yaml) of a
// run flown by hand-started nodes, with a set-point sent by hand: figures (PNG, SVG) and a step
// table that holds the hand-sent step and notes the initial condition.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "heli/monitor/csv_table.hpp"
#include "e2e_support.hpp"

namespace heli {
namespace {

using test::Process;

TEST(Report, DrawsAMonitorFolderWithASetpointSentByHand) {
  const std::string dir = test::make_test_dir("report_monitor");
  const std::string config = test::domain_config(dir, 133);
  const std::string run = dir + "/hand_run";  // '_' must stay '_' in the figure's title
  Process recorder({"monitor", "--config", config, "--record", run, "--quiet", "--until-finished", "--wait-for-topics",
                    "measurement,actuator_command"},
                   dir, "recorder");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config}, dir, "controller");
  Process plant({"plant", "--config", config, "--realtime", "--duration", "8", "--wait-for", "estimator,controller,recorder"},
                dir, "plant");
  Process setpoint({"setpoint", "--config", config, "--theta", "0.1", "--psi", "0", "--at", "1"}, dir, "setpoint");
  ASSERT_TRUE(setpoint.wait(30));
  ASSERT_EQ(setpoint.exit_code(), 0) << setpoint.err();
  ASSERT_TRUE(plant.wait(60));
  ASSERT_EQ(plant.exit_code(), 0) << plant.err();
  ASSERT_TRUE(recorder.wait(30));

  Process report({"report", run}, dir, "report");
  ASSERT_TRUE(report.wait(60));
  ASSERT_EQ(report.exit_code(), 0) << report.err();
  for (const char* f : {"report.png", "report.svg", "report.txt"})
    EXPECT_GT(std::filesystem::file_size(run + "/" + f), 500u) << f;
  const std::string table = Process::slurp(run + "/report.txt");
  EXPECT_NE(table.find("theta  0.00 ->  0.10"), std::string::npos) << table;
  EXPECT_NE(table.find("1 of these set-point changes are not in the scenario (sent by hand"), std::string::npos) << table;
  EXPECT_NE(table.find("initial condition: theta 0.000 rad, psi 0.000 rad"), std::string::npos) << table;
  EXPECT_NE(table.find("no config.yaml"), std::string::npos) << table;
  EXPECT_EQ(report.out().find(table), 0u) << "the table is printed too:\n" << report.out();
  // Vm_p moves over a few % of its 0..100 % range: its axis is zoomed to that range, bounds outside.
  const std::string script = Process::slurp(run + "/report.gp");
  const auto title = script.find("set title 'Vm_p (bounds 0 .. 100 %, outside this zoomed axis)'");
  ASSERT_NE(title, std::string::npos) << script;
  double lo = NAN, hi = NAN;
  ASSERT_EQ(std::sscanf(script.c_str() + script.find("set yrange [", title), "set yrange [%lf:%lf]", &lo, &hi), 2);
  const CsvTable commands = CsvTable::read(run + "/actuator_command.csv");
  const auto& vm = commands.column("vm_pitch");
  EXPECT_LE(lo, *std::min_element(vm.begin(), vm.end()));
  EXPECT_GE(hi, *std::max_element(vm.begin(), vm.end()));
  EXPECT_GT(lo, 0.0);
  EXPECT_LT(hi - lo, 20.0);
  const std::string svg = Process::slurp(run + "/report.svg");
  EXPECT_NE(svg.find("heli run hand_run:"), std::string::npos);
  for (const char* panel : {"against +-du_max = 5 %/sample", "estimation error", "not optimal", "set-point in force"})
    EXPECT_NE(svg.find(panel), std::string::npos) << panel;
}

// The same kind of folder exported for PlotJuggler (one CSV, one time column), with its units.
TEST(Report, ExportMergesTheCsvFilesOnOneTimeColumnAndUnitsAreBesideThem) {
  const std::string dir = test::make_test_dir("export");
  const std::string config = test::domain_config(dir, 134);
  const std::string run = dir + "/run";
  Process sim({"sim", "--config", config, "--record", run}, dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  Process wide({"export", run, "--wide", dir + "/wide.csv"}, dir, "export");
  ASSERT_TRUE(wide.wait(60));
  ASSERT_EQ(wide.exit_code(), 0) << wide.err();
  std::ifstream in(dir + "/wide.csv");
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("time,measurement/k,measurement/epoch,measurement/stamp,measurement/theta,", 0), 0u) << header;
  EXPECT_NE(header.find(",actuator_command/vm_pitch,"), std::string::npos) << header;
  EXPECT_NE(header.find(",plant_truth/theta,"), std::string::npos) << header;
  const std::size_t columns = std::count(header.begin(), header.end(), ',') + 1;
  std::size_t rows = 0;
  double last = -1;
  bool full_row = false;
  while (std::getline(in, line)) {
    ++rows;
    EXPECT_EQ(std::size_t(std::count(line.begin(), line.end(), ',') + 1), columns) << line;
    const double t = std::stod(line.substr(0, line.find(',')));
    EXPECT_GT(t, last) << "time must increase";
    last = t;
    full_row = full_row || line.find(",,") == std::string::npos;
  }
  EXPECT_EQ(rows, 1201u);  // 60 s at 50 ms, and the set-points' times fall on samples
  EXPECT_TRUE(full_row) << "no time at which every topic has a sample";
  const std::string units = Process::slurp(run + "/units.yaml");
  EXPECT_NE(units.find("measurement.csv:\n  k: \"sample\"\n"), std::string::npos) << units;
  EXPECT_NE(units.find("  vm_pitch: \"%\"\n"), std::string::npos) << units;
  EXPECT_NE(units.find("  du_pitch: \"%/sample\"\n"), std::string::npos) << units;
  EXPECT_NE(units.find("  theta_dot: \"rad/s\"\n"), std::string::npos) << units;

  Process unwritable({"export", run, "--wide", dir + "/no-such-folder/wide.csv"}, dir, "unwritable");
  ASSERT_TRUE(unwritable.wait(60));
  EXPECT_EQ(unwritable.exit_code(), 2);
  EXPECT_NE(unwritable.err().find("--wide " + dir + "/no-such-folder/wide.csv: cannot write"), std::string::npos)
      << unwritable.err();

  Process empty({"export", dir, "--wide", dir + "/none.csv"}, dir, "empty");
  ASSERT_TRUE(empty.wait(30));
  EXPECT_EQ(empty.exit_code(), 2);
  EXPECT_NE(empty.err().find("holds no recorded topic"), std::string::npos) << empty.err();
}

}  // namespace
}  // namespace heli
