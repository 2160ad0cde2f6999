#include "run_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "heli/monitor/csv_table.hpp"

namespace heli {
namespace {

Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  p.count = v.size();
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) { return v[std::size_t(std::ceil(q * (v.size() - 1)))]; };
  p.median = at(0.5);
  p.p99 = at(0.99);
  p.max = v.back();
  return p;
}

// MODEL.md §7: an independent reference (ideal state, no quantization, RK4 plant).
struct Reference {
  const char* output;
  double from, to, rise, overshoot, settling;
};
const Reference kReferences[] = {{"theta", 0, 0.2, 2.15, 10.8, 6.65},
                                 {"theta", 0.2, 0, 2.10, 9.2, 6.40},
                                 {"psi", 0, 0.3, 2.50, 0.0, 4.45},
                                 {"psi", 0.3, 0, 2.50, 0.0, 4.45}};

const Reference* reference_for(const StepWindow& w) {
  for (const Reference& r : kReferences)
    if (w.output == r.output && w.from == r.from && w.to == r.to) return &r;
  return nullptr;
}

}  // namespace

// A board run has no ground truth and, with the MPC on the board, no host commands: the
// figures then come from the measurements and the board's telemetry.
RunSummary summarize_run(const std::string& dir, const Scenario& scenario) {
  const auto exists = [&](const char* name) { return std::filesystem::exists(dir + "/" + name); };
  const CsvTable outputs = CsvTable::read(dir + (exists("plant_truth.csv") ? "/plant_truth.csv" : "/measurement.csv"));
  const bool host_commands = exists("actuator_command.csv");
  const CsvTable commands = CsvTable::read(dir + (host_commands ? "/actuator_command.csv" : "/board_telemetry.csv"));
  const CsvTable status = CsvTable::read(dir + (host_commands ? "/controller_status.csv" : "/board_telemetry.csv"));
  RunSummary s;
  s.samples = outputs.rows();

  std::vector<std::pair<double, double>> theta_sp, psi_sp;
  std::vector<double> changes;
  for (const ScenarioStep& step : scenario.steps) {
    theta_sp.emplace_back(step.t, step.theta);
    psi_sp.emplace_back(step.t, step.psi);
    changes.push_back(step.t);
  }
  const auto& t = outputs.column("stamp");
  for (const auto& w : step_windows("theta", theta_sp, changes, scenario.duration))
    s.steps.push_back(step_metrics(w, t, outputs.column("theta")));
  for (const auto& w : step_windows("psi", psi_sp, changes, scenario.duration))
    s.steps.push_back(step_metrics(w, t, outputs.column("psi")));
  std::sort(s.steps.begin(), s.steps.end(), [](const StepMetrics& a, const StepMetrics& b) { return a.step.t_start < b.step.t_start; });

  const char* u_names[2] = {"vm_pitch", "vm_yaw"};
  const char* du_names[2] = {"du_pitch", "du_yaw"};
  for (int i = 0; i < 2; ++i) {
    const auto& u = commands.column(u_names[i]);
    const auto& du = commands.column(du_names[i]);
    if (u.empty()) continue;
    s.min_u[i] = *std::min_element(u.begin(), u.end());
    s.max_u[i] = *std::max_element(u.begin(), u.end());
    for (double d : du) s.max_du = std::max(s.max_du, std::abs(d));
  }
  if (host_commands)
    for (double h : commands.column("held")) s.held += h != 0;
  if (exists("plant_truth.csv"))
    for (double f : outputs.column("failsafe")) s.failsafe_samples += f != 0;
  s.solve_time = percentiles(status.column("solve_time"));
  if (exists("plant_truth.csv")) {
    std::vector<double> latency;
    for (double l : outputs.column("command_latency"))
      if (l >= 0) latency.push_back(l);
    s.command_latency = percentiles(latency);
  }
  return s;
}

void print_run_summary(std::ostream& out, const RunSummary& s, const std::string& dir) {
  char line[256];
  out << "\nstep                 rise 10-90%      overshoot        settling 2%      steady-state error\n"
         "                     run    (ref)     run    (ref)     run    (ref)     run\n";
  for (const StepMetrics& m : s.steps) {
    const Reference* r = reference_for(m.step);
    const auto ref = [&](double v) {
      char b[16];
      std::snprintf(b, sizeof b, r ? "(%.2f)" : "(-)", v);
      return std::string(b);
    };
    std::snprintf(line, sizeof line, "%-5s %5.2f -> %5.2f  %5.2f s %-8s %5.1f %% %-8s %5.2f s %-8s %.2e rad\n",
                  m.step.output.c_str(), m.step.from, m.step.to, m.rise_time, ref(r ? r->rise : 0).c_str(), m.overshoot,
                  ref(r ? r->overshoot : 0).c_str(), m.settling_time, ref(r ? r->settling : 0).c_str(),
                  m.steady_state_error);
    out << line;
  }
  std::snprintf(line, sizeof line,
                "\nsamples %zu; max |du| %.3f %%/sample; Vm_p %.2f..%.2f %%; Vm_y %.2f..%.2f %%; held %zu; "
                "failsafe samples %zu\n",
                s.samples, s.max_du, s.min_u[0], s.max_u[0], s.min_u[1], s.max_u[1], s.held, s.failsafe_samples);
  out << line;
  std::snprintf(line, sizeof line, "MPC step (gradient + bounds + solve): median %.2f us, p99 %.2f us, max %.2f us\n",
                s.solve_time.median * 1e6, s.solve_time.p99 * 1e6, s.solve_time.max * 1e6);
  out << line;
  if (s.command_latency.count > 0) {
    std::snprintf(line, sizeof line, "measurement -> command at the plant: median %.0f us, p99 %.0f us, max %.0f us\n",
                  s.command_latency.median * 1e6, s.command_latency.p99 * 1e6, s.command_latency.max * 1e6);
    out << line;
  }
  out << "recorded in " << dir << "\n";
}

}  // namespace heli
