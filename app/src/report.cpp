#include "report.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "heli/config/config.hpp"
#include "heli/monitor/csv_table.hpp"
#include "run_report.hpp"

namespace heli {
namespace {

bool has_rows(const std::string& path) {
  return std::filesystem::exists(path) && std::filesystem::file_size(path) > 0 && CsvTable::read(path).rows() > 0;
}

// The set-points in force as a step function gnuplot can draw.
void write_setpoints(const std::string& path, const Scenario& flown) {
  std::ofstream out(path);
  out << "stamp,theta,psi\n";
  if (flown.steps.empty()) return;
  double theta = flown.steps.front().theta, psi = flown.steps.front().psi;
  for (const ScenarioStep& s : flown.steps) {
    out << s.t << ',' << theta << ',' << psi << '\n';
    theta = s.theta;
    psi = s.psi;
    out << s.t << ',' << theta << ',' << psi << '\n';
  }
  out << flown.duration << ',' << theta << ',' << psi << '\n';
}

// Estimate minus truth at the same sample (epoch, k): the estimator's error.
void write_estimate_error(const std::string& dir) {
  const CsvTable truth = CsvTable::read(dir + "/plant_truth.csv"), estimate = CsvTable::read(dir + "/state_estimate.csv");
  std::map<std::pair<long, long>, std::size_t> row_of;
  for (std::size_t i = 0; i < truth.rows(); ++i) row_of[{long(truth.column("epoch")[i]), long(truth.column("k")[i])}] = i;
  std::ofstream out(dir + "/report_estimate.csv");
  out.precision(17);
  out << "stamp,theta_error,psi_error,theta_dot_error,psi_dot_error\n";
  for (std::size_t i = 0; i < estimate.rows(); ++i) {
    auto it = row_of.find({long(estimate.column("epoch")[i]), long(estimate.column("k")[i])});
    if (it == row_of.end()) continue;
    out << estimate.column("stamp")[i];
    for (const char* x : {"theta", "psi", "theta_dot", "psi_dot"}) out << ',' << estimate.column(x)[i] - truth.column(x)[it->second];
    out << '\n';
  }
}

// The axis of a control signal: zoomed to its range (so its moves and any chatter can be read),
// with its bounds drawn only where they fall inside.
struct Axis {
  double lo, hi;
  bool inside(double v) const { return v >= lo && v <= hi; }
};
Axis zoomed(const std::vector<double>& v) {
  if (v.empty()) return {0, 1};
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  const double margin = std::max(0.1 * (*hi - *lo), 0.5);
  return {*lo - margin, *hi + margin};
}

struct Sources {
  std::string outputs, what, commands, status, estimate;  // files; empty: not recorded
  bool estimate_error = false;                            // report_estimate.csv written
  bool filtered[2] = {false, false};                      // the commands hold the pre-filtered set-point
};

std::string plot_script(const std::string& dir, const Config& config, const Sources& src, const Axis u_axis[2],
                        double max_iterations, const std::string& terminal, const std::string& output) {
  // Titles are plain text (noenhanced): a run named heli_run_2 keeps its underscores.
  std::ostringstream g;
  g << "set terminal " << terminal << " noenhanced\nset output '" << output << "'\n"
    << "set datafile separator ','\nset key top right box opaque font ',9'\nset grid\n"
    << "set multiplot layout 4,2 title 'heli run " << std::filesystem::path(dir).filename().string()
    << ": tracking, control signals, moves, estimation and solver (cf. the paper, Figure 2)'\n"
    << "set xlabel 'time [s]'\n";
  const char* axes[2][2] = {{"theta", "pitch"}, {"psi", "yaw"}};
  for (int i = 0; i < 2; ++i) {
    g << "set ylabel '" << axes[i][1] << " " << axes[i][0] << " [rad]'\nset title '" << axes[i][1] << ": set-point in force and output'\n"
      << "plot '" << dir << "/report_setpoints.csv' using 'stamp':'" << axes[i][0]
      << "' with lines dt 2 lw 2 lc rgb '#444444' title 'set-point', ";
    // What the MPC tracked, where the pre-filter shapes it: the recorded (filtered) set-point.
    if (src.filtered[i])
      g << "'" << src.commands << "' using 'stamp':'setpoint_" << i
        << "' with lines lw 2 lc rgb '#2ca02c' title 'filtered set-point (tracked)', ";
    g << "'" << src.outputs << "' using 'stamp':'" << axes[i][0] << "' with lines lw 2 lc rgb '#1f77b4' title '" << src.what << "'";
    if (!src.estimate.empty())
      g << ", '" << src.estimate << "' using 'stamp':'" << axes[i][0] << "' with lines lw 1 dt 3 lc rgb '#ff7f0e' title 'estimate'";
    g << "\n";
  }
  const char* inputs[2][3] = {{"vm_pitch", "Vm_p", "du_pitch"}, {"vm_yaw", "Vm_y", "du_yaw"}};
  for (int i = 0; i < 2; ++i) {
    const double u_min = config.mpc.u_min[i], u_max = config.mpc.u_max[i];
    g << "set ylabel '" << inputs[i][1] << " [%]'\nset title '" << inputs[i][1] << " (bounds " << u_min << " .. " << u_max
      << " %" << (u_axis[i].inside(u_min) || u_axis[i].inside(u_max) ? "" : ", outside this zoomed axis") << ")'\n"
      << "set yrange [" << u_axis[i].lo << ":" << u_axis[i].hi << "]\n"
      << "plot '" << src.commands << "' using 'stamp':'" << inputs[i][0] << "' with steps lw 2 lc rgb '#d62728' title '"
      << inputs[i][1] << "'";
    if (u_axis[i].inside(u_min)) g << ", " << u_min << " with lines dt 3 lw 2 lc rgb '#000000' title 'u_min'";
    if (u_axis[i].inside(u_max)) g << ", " << u_max << " with lines dt 3 lw 2 lc rgb '#000000' title 'u_max'";
    g << "\nunset yrange\n";
  }
  for (int i = 0; i < 2; ++i) {
    const double du_max = config.mpc.du_max[i];
    g << "set ylabel 'du " << inputs[i][1] << " [%/sample]'\nset title 'move du of " << inputs[i][1] << " against +-du_max = "
      << du_max << " %/sample'\nset yrange [" << -1.15 * du_max << ":" << 1.15 * du_max << "]\n"
      << "plot '" << src.commands << "' using 'stamp':'" << inputs[i][2] << "' with steps lw 1.5 lc rgb '#9467bd' title 'du', "
      << du_max << " with lines dt 3 lw 2 lc rgb '#000000' title '+du_max', " << -du_max
      << " with lines dt 3 lw 2 lc rgb '#000000' title '-du_max'\nunset yrange\n";
  }
  if (src.estimate_error) {
    g << "set ylabel 'estimate - truth [rad]'\nset title 'estimation error (state_estimate against plant_truth)'\n"
      << "plot '" << dir << "/report_estimate.csv' using 'stamp':'theta_error' with lines lc rgb '#1f77b4' title 'theta', '' "
      << "using 'stamp':'psi_error' with lines lc rgb '#2ca02c' title 'psi'\n";
  } else if (!src.estimate.empty()) {
    g << "set ylabel 'innovation [rad]'\nset title 'estimator innovation (no truth recorded)'\n"
      << "plot '" << src.estimate << "' using 'stamp':'innovation_theta' with lines lc rgb '#1f77b4' title 'theta', '' "
      << "using 'stamp':'innovation_psi' with lines lc rgb '#2ca02c' title 'psi'\n";
  } else {
    g << "set multiplot next\n";
  }
  g << "set ylabel 'solve time [us]'\nset y2label 'iterations'\nset y2tics\nset ytics nomirror\nset y2range [0:"
    << max_iterations + 1 << "]\n"
    << "set title 'MPC step time and QP iterations per sample (x: not optimal)'\n"
    << "plot '" << src.status << "' using 'stamp':(column('solve_time')*1e6) with impulses lc rgb '#8c564b' title 'solve time', '' "
    << "using 'stamp':'iterations' axes x1y2 with steps lc rgb '#17becf' title 'iterations', '' "
    << "using 'stamp':(column('qp_status') != 0 ? column('solve_time')*1e6 : 1/0) with points pt 2 ps 1.5 lc rgb '#d62728' "
    << "title 'not optimal'\n"
    << "unset y2tics\nunset y2label\nunset y2range\nset ytics mirror\nunset multiplot\n";
  return g.str();
}

}  // namespace

int write_report(const std::string& dir, bool print_table) {
  const auto file = [&](const char* name) { return dir + "/" + name; };
  if (!has_rows(file("measurement.csv"))) {
    std::cerr << "heli report: " << dir << " is not a run folder of heli sim or heli monitor --record (no measurement.csv "
              << "with samples)\n";
    return 2;
  }
  // A monitor's folder has neither: the built-in bounds, and the set-points it recorded.
  const bool has_config = std::filesystem::exists(file("config.yaml"));
  const Config config = has_config ? load_config(file("config.yaml")) : default_config();
  Scenario scenario;
  scenario.duration = 0;
  if (std::filesystem::exists(file("scenario.yaml"))) scenario = load_scenario(file("scenario.yaml"), config);
  Sources src;
  const bool truth = has_rows(file("plant_truth.csv"));
  src.outputs = file(truth ? "plant_truth.csv" : "measurement.csv");
  src.what = truth ? "output (plant truth)" : "output (measured)";
  const bool host_commands = has_rows(file("actuator_command.csv"));
  if (!host_commands && !has_rows(file("board_telemetry.csv"))) {
    std::cerr << "heli report: " << dir << " has no control signals (actuator_command.csv or board_telemetry.csv)\n";
    return 2;
  }
  src.commands = file(host_commands ? "actuator_command.csv" : "board_telemetry.csv");
  for (int i = 0; i < 2; ++i) src.filtered[i] = host_commands && natural_frequency(config.prefilter, i) > 0;
  src.status = host_commands && has_rows(file("controller_status.csv")) ? file("controller_status.csv") : src.commands;
  if (has_rows(file("state_estimate.csv"))) src.estimate = file("state_estimate.csv");
  if (truth && !src.estimate.empty()) {
    write_estimate_error(dir);
    src.estimate_error = true;
  }
  const Scenario flown = flown_schedule(dir, scenario);
  write_setpoints(file("report_setpoints.csv"), flown);
  const CsvTable commands = CsvTable::read(src.commands);
  const Axis u_axis[2] = {zoomed(commands.column("vm_pitch")), zoomed(commands.column("vm_yaw"))};
  const CsvTable status = CsvTable::read(src.status);
  const std::vector<double>& iterations = status.column("iterations");
  const double max_iterations = iterations.empty() ? 0 : *std::max_element(iterations.begin(), iterations.end());
  {
    std::ofstream script(file("report.gp"));
    script << plot_script(dir, config, src, u_axis, max_iterations, "pngcairo size 1400,1500 font 'sans,10'", file("report.png"))
           << plot_script(dir, config, src, u_axis, max_iterations, "svg size 1400,1500 font 'sans,10'", file("report.svg"));
  }
  const std::string command = "gnuplot '" + file("report.gp") + "' 2> '" + file("report.log") + "'";
  if (std::system(command.c_str()) != 0) {
    std::cerr << "heli report: gnuplot failed (is it installed? see " << dir << "/report.log)\n";
    return 1;
  }
  std::ostringstream table;
  if (!has_config) table << "no config.yaml in " << dir << ": bounds drawn from the built-in configuration\n";
  print_run_summary(table, summarize_run(dir, scenario), dir);
  std::ofstream(file("report.txt")) << table.str();
  if (print_table) std::cout << table.str();
  std::cout << "report: " << dir << "/report.png, report.svg, report.txt\n";
  return 0;
}

}  // namespace heli
