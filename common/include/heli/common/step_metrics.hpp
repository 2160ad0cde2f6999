// Step-response figures of a run, as in MODEL.md §7's table: 10-90 % rise time, overshoot,
// 2 % settling time and steady-state error, per set-point step of one output.
#pragma once

#include <cmath>
#include <string>
#include <vector>

namespace heli {

struct StepWindow {
  std::string output;  // "theta" or "psi"
  double t_start;      // s, when the set-point changed
  double t_end;        // s, next change of either set-point (or the end of the run)
  double from, to;     // rad, set-point before and after
};

struct StepMetrics {
  StepWindow step;
  double rise_time = NAN;      // s, from 10 % to 90 % of the step
  double overshoot = NAN;      // %, of the step size, beyond the new set-point
  double settling_time = NAN;  // s, after t_start, until |y - to| stays within 2 % of the step
  double steady_state_error = NAN;  // rad, |y - to| averaged over the window's last second
};

// Steps of one output's set-point schedule [(t, value)...] over a run of `duration`.
inline std::vector<StepWindow> step_windows(const std::string& output,
                                            const std::vector<std::pair<double, double>>& schedule,
                                            const std::vector<double>& change_times, double duration) {
  std::vector<StepWindow> steps;
  for (std::size_t i = 1; i < schedule.size(); ++i) {
    if (schedule[i].second == schedule[i - 1].second) continue;
    double end = duration;
    for (double t : change_times)
      if (t > schedule[i].first && t < end) end = t;
    steps.push_back({output, schedule[i].first, end, schedule[i - 1].second, schedule[i].second});
  }
  return steps;
}

// t and y are the samples of the output; only those inside the window are used.
inline StepMetrics step_metrics(const StepWindow& w, const std::vector<double>& t,
                                const std::vector<double>& y) {
  StepMetrics m;
  m.step = w;
  const double size = w.to - w.from;
  if (size == 0) return m;
  double t10 = NAN, t90 = NAN, peak = 0, settled_at = w.t_start, sse = 0;
  bool inside = false;
  int sse_n = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < w.t_start || t[i] > w.t_end) continue;
    const double progress = (y[i] - w.from) / size;  // 0 at the old, 1 at the new set-point
    if (std::isnan(t10) && progress >= 0.1) t10 = t[i];
    if (std::isnan(t90) && progress >= 0.9) t90 = t[i];
    peak = std::fmax(peak, progress - 1);
    const bool now_inside = std::fabs(y[i] - w.to) <= 0.02 * std::fabs(size);
    if (now_inside && !inside) settled_at = t[i];  // first sample of the last entry into the band
    inside = now_inside;
    if (t[i] >= w.t_end - 1.0) {
      sse += std::fabs(y[i] - w.to);
      ++sse_n;
    }
  }
  m.rise_time = t90 - t10;
  m.overshoot = 100 * peak;
  m.settling_time = inside ? settled_at - w.t_start : NAN;
  m.steady_state_error = sse_n > 0 ? sse / sse_n : NAN;
  return m;
}

}  // namespace heli
