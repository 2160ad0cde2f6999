// `heli report` on the folder of `heli monitor --record` (no config.yaml, no scenario.yaml) of a
// run flown by hand-started nodes, with a set-point sent by hand: figures (PNG, SVG) and a step
// table that holds the hand-sent step and notes the initial condition.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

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

}  // namespace
}  // namespace heli
