// How the cost of the MPC step grows with the horizons (issue 12): the step (f and the bounds
// of eq 22-24, the solve, the control law) timed on its own at every sample of the two-step test
// flown on the linear plant, for p = 10..200 and m = 1..10, held set-point and preview.
// `build/bench/bench_horizons [OUT.csv]` prints median, p99 and worst per (p, m).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <vector>

#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/reference.hpp"

namespace heli {
namespace {

struct Times {
  double median, p99, worst;  // us
};

Times fly(int p, int m, bool preview) {
  const LinearModel d = zoh_discretize(continuous_model(RigParameters{}), 0.05);
  IncrementalMpc<double> mpc;
  MpcTuning tuning;
  tuning.prediction_horizon = p;
  tuning.control_horizon = m;
  mpc.configure(incremental_model(d), tuning);
  SetpointSchedule schedule;
  const double steps[][3] = {{0, 0, 0}, {2, 0.2, 0}, {17, 0, 0}, {32, 0, 0.3}, {47, 0, 0}};
  for (const auto& s : steps) schedule.add({s[0], s[1], s[2]}, 0, 0);
  ReferenceTrajectory reference;
  reference.configure(PrefilterSettings{}, 0.05, p, preview);
  reference.reset(Eigen::Vector2d::Zero());
  const MotorSignals trim = trim_inputs(RigParameters{});
  Eigen::Vector2d u(trim.pitch, trim.yaw);
  Eigen::Vector4d x = Eigen::Vector4d::Zero(), x_prev = x;
  std::vector<double> us;
  for (int k = 0; k <= 1200; ++k) {
    const auto& ysp = reference.advance(schedule, k * 0.05);
    Eigen::Matrix<double, 6, 1> xi;
    xi << x - x_prev, x.head<2>();
    const auto t0 = std::chrono::steady_clock::now();
    const auto& step = preview ? mpc.step(xi, reference.preview(), u) : mpc.step(xi, ysp, u);
    const auto t1 = std::chrono::steady_clock::now();
    us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    u = step.u;
    x_prev = x;
    x = d.A * x + d.B * (u - Eigen::Vector2d(trim.pitch, trim.yaw));
  }
  std::sort(us.begin(), us.end());
  return {us[us.size() / 2], us[std::size_t(0.99 * (us.size() - 1))], us.back()};
}

}  // namespace
}  // namespace heli

int main(int argc, char** argv) {
  const int ps[] = {10, 20, 50, 100, 150, 200};
  const int ms[] = {1, 2, 3, 5, 7, 10};
  std::ofstream csv(argc > 1 ? argv[1] : "bench_horizons.csv");
  csv << "p,m,preview,median_us,p99_us,worst_us\n";
  std::printf("MPC step on the host (double), two-step test on the linear plant, 1201 samples each\n");
  std::printf("%5s %3s   %-28s   %-28s\n", "p", "m", "held y_sp: median p99 worst", "preview: median p99 worst");
  for (int p : ps)
    for (int m : ms) {
      if (m > p) continue;
      const heli::Times held = heli::fly(p, m, false), ahead = heli::fly(p, m, true);
      std::printf("%5d %3d   %7.2f %7.2f %8.2f us     %7.2f %7.2f %8.2f us\n", p, m, held.median, held.p99, held.worst,
                  ahead.median, ahead.p99, ahead.worst);
      csv << p << ',' << m << ",0," << held.median << ',' << held.p99 << ',' << held.worst << '\n';
      csv << p << ',' << m << ",1," << ahead.median << ',' << ahead.p99 << ',' << ahead.worst << '\n';
    }
  return 0;
}
