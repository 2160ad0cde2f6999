#include "run_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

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
  p.p90 = at(0.9);
  p.p99 = at(0.99);
  p.p999 = at(0.999);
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

SampleRef sample_at(const CsvTable& t, std::size_t row) {
  return {long(t.column("epoch")[row]), long(t.column("k")[row]), t.column("stamp")[row]};
}

FailsafeReport plant_failsafe(const CsvTable& truth) {
  FailsafeReport r;
  const auto& failsafe = truth.column("failsafe");
  for (std::size_t i = 0; i < failsafe.size(); ++i) {
    if (failsafe[i] == 0) continue;
    if (r.samples++ == 0) r.first = sample_at(truth, i);
  }
  if (r.samples > 0) r.source = "plant";
  return r;
}

// The measurements of the epoch from the first failsafe sample on (the board's failsafe latches
// until it is re-armed, which starts a new epoch). Seen only in the recording (the launcher
// missed it): the link_status rows in failsafe, each at least one sample.
FailsafeReport board_failsafe_of(const std::string& dir, FailsafeReport seen) {
  if (seen.first.valid() && std::filesystem::exists(dir + "/measurement.csv")) {
    const CsvTable m = CsvTable::read(dir + "/measurement.csv");
    seen.samples = 0;
    for (std::size_t i = 0; i < m.rows(); ++i) {
      const SampleRef s = sample_at(m, i);
      seen.samples += s.epoch == seen.first.epoch && s.k >= seen.first.k;
    }
    seen.samples = std::max<std::size_t>(seen.samples, 1);
    return seen;
  }
  if (!std::filesystem::exists(dir + "/link_status.csv")) return seen;
  const CsvTable link = CsvTable::read(dir + "/link_status.csv");
  seen.samples = 0;
  for (double state : link.column("board_state")) seen.samples += state == 3;
  if (seen.samples > 0) seen.source = "board";
  return seen;
}

using SampleKey = std::pair<long, long>;  // (epoch, k)

// Rows per (epoch, k). Commands are counted per controller (`per_controller`): a primary and
// a hot standby both answer every sample, once each, and that is no duplicate.
std::map<SampleKey, int> sample_counts(const CsvTable& t, bool per_controller) {
  std::map<SampleKey, int> counts;
  std::set<std::pair<SampleKey, int>> seen;
  const bool epochs = t.has("epoch");
  for (std::size_t i = 0; i < t.rows(); ++i) {
    const SampleKey key{epochs ? long(t.column("epoch")[i]) : 0, long(t.column("k")[i])};
    auto [it, first] = counts.try_emplace(key, 1);
    const bool repeat = !seen.insert({key, per_controller ? int(t.column("controller")[i]) : 0}).second;
    if (!first && repeat) ++it->second;
  }
  return counts;
}

// "k 839..845, 900 (epoch 1); ..." for the first few ranges of `keys` (sorted).
std::string ranges_of(const std::vector<SampleKey>& keys) {
  std::string out;
  int shown = 0;
  for (std::size_t i = 0; i < keys.size() && shown < 8; ++shown) {
    std::size_t j = i;
    while (j + 1 < keys.size() && keys[j + 1].first == keys[i].first && keys[j + 1].second == keys[j].second + 1) ++j;
    if (!out.empty()) out += ", ";
    out += "k " + std::to_string(keys[i].second) + (j > i ? ".." + std::to_string(keys[j].second) : "") + " (epoch " +
           std::to_string(keys[i].first) + ")";
    i = j + 1;
  }
  if (shown == 8 && !keys.empty()) out += ", ...";
  return out;
}

// Compares a topic's rows with the samples it must have: each `required` once.
RecordingGap compare(const std::string& topic, const std::map<SampleKey, int>& rows, const std::set<SampleKey>& required) {
  RecordingGap gap;
  gap.topic = topic;
  std::vector<SampleKey> missing;
  for (const SampleKey& key : required)
    if (rows.count(key) == 0) missing.push_back(key);
  for (const auto& [key, n] : rows) gap.duplicates += std::size_t(std::max(0, n - 1));
  gap.missing = missing.size();
  gap.missing_k = ranges_of(missing);
  return gap;
}

}  // namespace

std::vector<RecordingGap> check_recording(const std::string& dir, const std::vector<std::string>& topics,
                                          const FlightSpans& flown_live, long final_epoch) {
  std::map<std::string, std::map<SampleKey, int>> rows;
  std::map<std::string, CsvTable> tables;
  for (const std::string& topic : topics) {
    const std::string path = dir + "/" + topic + ".csv";
    rows[topic];  // a topic with no file has no rows
    if (!std::filesystem::exists(path) || std::filesystem::file_size(path) == 0) continue;
    tables.emplace(topic, CsvTable::read(path));
    rows[topic] = sample_counts(tables.at(topic), topic == "actuator_command" && tables.at(topic).has("controller"));
  }
  const auto listed = [&](const char* topic) { return rows.count(topic) > 0; };
  // The flight: per epoch, every k from the first to the last the plant (or gateway) published.
  FlightSpans span = flown_live;
  for (const char* topic : {"measurement", "plant_truth"}) {
    if (!listed(topic)) continue;
    for (const auto& [key, n] : rows[topic]) {
      auto [it, fresh] = span.try_emplace(key.first, key.second, key.second);
      it->second.first = std::min(it->second.first, key.second);
      it->second.second = std::max(it->second.second, key.second);
    }
  }
  std::map<std::string, std::set<SampleKey>> required;
  if (listed("plant_truth")) {
    std::set<SampleKey> flown;
    // An epoch that ended in a kill (a restarted plant) may have lost its last sample with the
    // process: only the final epoch must hold its last.
    for (const auto& [epoch, range] : span)
      for (long k = range.first; k <= range.second - (epoch == final_epoch ? 0 : 1); ++k) flown.insert({epoch, k});
    required["measurement"] = required["plant_truth"] = flown;
  } else {
    // A board's k runs on while its link is down: the measurements the estimates answer, and the
    // last one of each epoch the launcher saw.
    for (const auto& [key, n] : rows["state_estimate"]) required["measurement"].insert(key);
    for (const auto& [epoch, range] : flown_live) required["measurement"].insert({epoch, range.second});
  }
  std::set<SampleKey> commands;
  for (const auto& [key, n] : rows["actuator_command"]) commands.insert(key);
  if (listed("plant_truth") && tables.count("plant_truth")) {
    const CsvTable& truth = tables.at("plant_truth");
    for (std::size_t i = 0; i < truth.rows(); ++i)
      if (truth.column("command_latency")[i] >= 0) commands.insert({long(truth.column("epoch")[i]), long(truth.column("k")[i])});
  }
  if (listed("actuator_command")) required["actuator_command"] = commands;
  if (listed("state_estimate")) required["state_estimate"] = commands;
  if (listed("controller_status"))  // a status has no epoch: one per command, by k
    for (const SampleKey& key : commands) required["controller_status"].insert({0, key.second});
  std::vector<RecordingGap> gaps;
  for (const std::string& topic : topics) {
    RecordingGap gap = compare(topic, rows[topic], required[topic]);
    if (topic == "controller_status") gap.duplicates = 0;  // k repeats across epochs
    if (gap.missing > 0 || gap.duplicates > 0) gaps.push_back(gap);
  }
  return gaps;
}

std::string describe(const FailsafeReport& f) {
  if (f.samples == 0) return "no sample flown in failsafe";
  char text[256];
  if (f.first.valid())
    std::snprintf(text, sizeof text, "%s in failsafe from k=%ld (epoch %ld, t=%.2f s): %zu samples flown in failsafe",
                  f.source.c_str(), f.first.k, f.first.epoch, f.first.stamp, f.samples);
  else
    std::snprintf(text, sizeof text, "%s in failsafe (%zu status reports; the sample is not known)", f.source.c_str(), f.samples);
  return text + (f.reason.empty() ? std::string() : ": " + f.reason);
}

Scenario flown_schedule(const std::string& dir, const Scenario& scenario) {
  const auto exists = [&](const std::string& name) {
    return std::filesystem::exists(dir + "/" + name) && std::filesystem::file_size(dir + "/" + name) > 0;
  };
  Scenario flown = scenario;
  const CsvTable outputs = CsvTable::read(dir + (exists("plant_truth.csv") ? "/plant_truth.csv" : "/measurement.csv"));
  if (outputs.rows() > 0) flown.duration = std::max(flown.duration, outputs.column("stamp").back());
  // The commands record the set-point tracked: with a pre-filter, not the one sent.
  bool filtered = false;
  if (exists("config.yaml")) {
    const Config config = load_config(dir + "/config.yaml");
    for (int i = 0; i < kOutputs; ++i) filtered = filtered || natural_frequency(config.prefilter, i) > 0;
  }
  std::vector<ScenarioStep> steps;
  if (exists("actuator_command.csv") && !filtered) {
    const CsvTable c = CsvTable::read(dir + "/actuator_command.csv");
    const auto &t = c.column("stamp"), &theta = c.column("setpoint_0"), &psi = c.column("setpoint_1");
    for (std::size_t i = 0; i < c.rows(); ++i)
      if (steps.empty() || steps.back().theta != theta[i] || steps.back().psi != psi[i]) steps.push_back({t[i], theta[i], psi[i]});
  } else if (exists("setpoint.csv")) {
    const CsvTable sp = CsvTable::read(dir + "/setpoint.csv");
    for (std::size_t i = 0; i < sp.rows(); ++i)
      steps.push_back({sp.column("stamp")[i], sp.column("theta")[i], sp.column("psi")[i]});
    std::stable_sort(steps.begin(), steps.end(), [](const ScenarioStep& a, const ScenarioStep& b) { return a.t < b.t; });
    // Before its first entry a schedule holds 0, 0.
    if (!steps.empty() && steps.front().t > 0) steps.insert(steps.begin(), {0.0, 0.0, 0.0});
  }
  if (!steps.empty()) {
    if (steps.front().t > 0) steps.insert(steps.begin(), {0.0, steps.front().theta, steps.front().psi});
    flown.steps = steps;
  }
  return flown;
}

// A board run has no ground truth and, with the MPC on the board, no host commands: the
// figures then come from the measurements and the board's telemetry.
RunSummary summarize_run(const std::string& dir, const Scenario& scenario, const FailsafeReport& board_failsafe) {
  const auto exists = [&](const char* name) { return std::filesystem::exists(dir + "/" + name); };
  const CsvTable outputs = CsvTable::read(dir + (exists("plant_truth.csv") ? "/plant_truth.csv" : "/measurement.csv"));
  const bool host_commands = exists("actuator_command.csv");
  const CsvTable commands = CsvTable::read(dir + (host_commands ? "/actuator_command.csv" : "/board_telemetry.csv"));
  const CsvTable status = CsvTable::read(dir + (host_commands ? "/controller_status.csv" : "/board_telemetry.csv"));
  RunSummary s;
  s.samples = outputs.rows();
  if (s.samples > 0) {
    s.initial_t = outputs.column("stamp")[0];
    s.initial_theta = outputs.column("theta")[0];
    s.initial_psi = outputs.column("psi")[0];
  }

  // With preview the controller sees a change p samples ahead and moves for it: a step's
  // window ends there, not at the change, so that it measures this step alone.
  double lookahead = 0;
  if (exists("config.yaml")) {
    const Config config = load_config(dir + "/config.yaml");
    if (config.mpc.preview) lookahead = config.mpc.prediction_horizon * config.mpc.Ts;
  }
  const Scenario flown = flown_schedule(dir, scenario);
  std::vector<std::pair<double, double>> theta_sp, psi_sp;
  std::vector<double> changes;
  for (const ScenarioStep& step : flown.steps) {
    // A change to what the scenario does not have in force at that time was sent by hand.
    const ScenarioStep* planned = nullptr;
    for (const ScenarioStep& p : scenario.steps)
      if (p.t <= step.t + 1e-9) planned = &p;
    const bool scheduled = planned && planned->theta == step.theta && planned->psi == step.psi;
    s.setpoints_by_hand += !scheduled && &step != &flown.steps.front();
    theta_sp.emplace_back(step.t, step.theta);
    psi_sp.emplace_back(step.t, step.psi);
    changes.push_back(step.t - lookahead);
  }
  const auto& t = outputs.column("stamp");
  for (const auto& w : step_windows("theta", theta_sp, changes, flown.duration))
    s.steps.push_back(step_metrics(w, t, outputs.column("theta")));
  for (const auto& w : step_windows("psi", psi_sp, changes, flown.duration))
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
  s.failsafe = exists("plant_truth.csv") ? plant_failsafe(outputs) : board_failsafe_of(dir, board_failsafe);
  s.solve_time = percentiles(status.column("solve_time"));
  if (exists("plant_truth.csv")) {
    std::vector<double> latency;
    const std::vector<double>& latencies = outputs.column("command_latency");
    const std::vector<double>& failsafe = outputs.column("failsafe");
    for (std::size_t r = 0; r < latencies.size(); ++r) {
      if (latencies[r] >= 0) latency.push_back(latencies[r]);
      s.without_command += latencies[r] < 0 && failsafe[r] == 0;
    }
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
  if (s.setpoints_by_hand > 0)
    out << s.setpoints_by_hand << " of these set-point changes are not in the scenario (sent by hand with heli setpoint)\n";
  std::snprintf(line, sizeof line,
                "initial condition: theta %.3f rad, psi %.3f rad at t = %.2f s; the reference starts at rest at 0, 0%s\n",
                s.initial_theta, s.initial_psi, s.initial_t,
                std::abs(s.initial_theta) > 0.02 || std::abs(s.initial_psi) > 0.02
                    ? " (this run did not, e.g. a rig resting on its pitch stop: its first step is not comparable)"
                    : "");
  out << line;
  std::snprintf(line, sizeof line,
                "\nsamples %zu; max |du| %.3f %%/sample; Vm_p %.2f..%.2f %%; Vm_y %.2f..%.2f %%; held %zu; "
                "failsafe samples %zu\n",
                s.samples, s.max_du, s.min_u[0], s.max_u[0], s.min_u[1], s.max_u[1], s.held, s.failsafe.samples);
  out << line;
  if (s.failsafe.samples > 0) out << "FAILSAFE: " << describe(s.failsafe) << "\n";
  std::snprintf(line, sizeof line, "MPC step (gradient + bounds + solve): median %.2f us, p99 %.2f us, max %.2f us\n",
                s.solve_time.median * 1e6, s.solve_time.p99 * 1e6, s.solve_time.max * 1e6);
  out << line;
  if (s.command_latency.count > 0) {
    const Percentiles& l = s.command_latency;
    std::snprintf(line, sizeof line,
                  "measurement -> command at the plant: median %.0f us, p90 %.0f us, p99 %.0f us, p99.9 %.0f us, "
                  "max %.0f us (%zu samples)\n",
                  l.median * 1e6, l.p90 * 1e6, l.p99 * 1e6, l.p999 * 1e6, l.max * 1e6, l.count);
    out << line;
  }
  if (s.without_command > 0) {
    std::snprintf(line, sizeof line, "samples without their command: %zu (bridged by the last command's plan, or held)\n", s.without_command);
    out << line;
  }
  out << "recorded in " << dir << "\n";
}

}  // namespace heli
