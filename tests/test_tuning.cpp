// Tuning like a control engineer (issue 12), over the real processes of `heli sim` (Bullet
// plant, estimator, controller over Fast DDS, lockstep): set-point preview, the pre-filter and
// the tuning sweep `heli tune`.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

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
  const std::string held = fly(test::make_test_dir("preview-held"), 121, "");
  const std::string ahead = fly(test::make_test_dir("preview-ahead"), 122, "mpc: {preview: true}\n");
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
  const std::string run = fly(dir, 123, "prefilter: {rise_time: [3.2, 0], damping: [1.3, 1]}\n", &out);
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

}  // namespace
}  // namespace heli
