#include "report.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "heli/config/config.hpp"
#include "run_report.hpp"

namespace heli {
namespace {

// The set-point schedule as a step function gnuplot can draw.
void write_setpoints(const std::string& path, const Scenario& scenario) {
  std::ofstream out(path);
  out << "stamp,theta,psi\n";
  double theta = 0, psi = 0;
  for (const ScenarioStep& s : scenario.steps) {
    out << s.t << ',' << theta << ',' << psi << '\n';
    theta = s.theta;
    psi = s.psi;
    out << s.t << ',' << theta << ',' << psi << '\n';
  }
  out << scenario.duration << ',' << theta << ',' << psi << '\n';
}

std::string gnuplot_script(const std::string& dir, const Config& config, bool truth, bool host_commands,
                           const std::string& terminal, const std::string& output) {
  const std::string outputs = dir + (truth ? "/plant_truth.csv" : "/measurement.csv");
  const std::string commands = dir + (host_commands ? "/actuator_command.csv" : "/board_telemetry.csv");
  const std::string what = truth ? "output (plant truth)" : "output (measured)";
  std::ostringstream g;
  g << "set terminal " << terminal << "\nset output '" << output << "'\n"
    << "set datafile separator ','\nset key top right box opaque\nset grid\n"
    << "set multiplot layout 2,2 title 'heli run " << std::filesystem::path(dir).filename().string()
    << ": tracking and control signals (cf. the paper, Figure 2)'\n"
    << "set xlabel 'time [s]'\n";
  const char* axes[2][2] = {{"theta", "pitch"}, {"psi", "yaw"}};
  for (int i = 0; i < 2; ++i) {
    g << "set ylabel '" << axes[i][1] << " " << axes[i][0] << " [rad]'\nset title '" << axes[i][1] << "'\n"
      << "plot '" << dir << "/report_setpoints.csv' using 'stamp':'" << axes[i][0]
      << "' with lines dt 2 lw 2 lc rgb '#444444' title 'set-point', ";
    // What the MPC tracked, where the pre-filter shapes it: the recorded (filtered) set-point.
    if (host_commands && natural_frequency(config.prefilter, i) > 0)
      g << "'" << commands << "' using 'stamp':'setpoint_" << i
        << "' with lines lw 2 lc rgb '#2ca02c' title 'filtered set-point (tracked)', ";
    g << "'" << outputs << "' using 'stamp':'" << axes[i][0] << "' with lines lw 2 lc rgb '#1f77b4' title '" << what
      << "'\n";
  }
  const char* inputs[2][2] = {{"vm_pitch", "Vm_p"}, {"vm_yaw", "Vm_y"}};
  for (int i = 0; i < 2; ++i) {
    g << "set ylabel '" << inputs[i][1] << " [%]'\nset title '" << inputs[i][1] << " (bounds " << config.mpc.u_min[i]
      << "..." << config.mpc.u_max[i] << " %, |du| <= " << config.mpc.du_max[i] << " %/sample)'\n"
      << "set yrange [" << config.mpc.u_min[i] - 5 << ":" << config.mpc.u_max[i] + 5 << "]\n"
      << "plot '" << commands << "' using 'stamp':'" << inputs[i][0] << "' with steps lw 2 lc rgb '#d62728' title '"
      << inputs[i][1] << "', " << config.mpc.u_min[i] << " with lines dt 3 lc rgb '#000000' title 'u_{min}', "
      << config.mpc.u_max[i] << " with lines dt 3 lc rgb '#000000' title 'u_{max}'\nunset yrange\n";
  }
  g << "unset multiplot\n";
  return g.str();
}

}  // namespace

int write_report(const std::string& dir) {
  const auto exists = [&](const char* name) { return std::filesystem::exists(dir + "/" + name); };
  if (!exists("config.yaml") || !exists("scenario.yaml") || !exists("measurement.csv")) {
    std::cerr << "heli report: " << dir << " is not a run folder (needs config.yaml, scenario.yaml, measurement.csv)\n";
    return 2;
  }
  const Config config = load_config(dir + "/config.yaml");
  const Scenario scenario = load_scenario(dir + "/scenario.yaml", config);
  const bool truth = exists("plant_truth.csv"), host_commands = exists("actuator_command.csv");
  if (!host_commands && !exists("board_telemetry.csv")) {
    std::cerr << "heli report: " << dir << " has no control signals (actuator_command.csv or board_telemetry.csv)\n";
    return 2;
  }
  write_setpoints(dir + "/report_setpoints.csv", scenario);
  {
    std::ofstream script(dir + "/report.gp");
    script << gnuplot_script(dir, config, truth, host_commands, "pngcairo size 1400,900 font 'sans,11'", dir + "/report.png")
           << gnuplot_script(dir, config, truth, host_commands, "svg size 1400,900 font 'sans,11'", dir + "/report.svg");
  }
  const std::string command = "gnuplot '" + dir + "/report.gp' 2> '" + dir + "/report.log'";
  if (std::system(command.c_str()) != 0) {
    std::cerr << "heli report: gnuplot failed (is it installed? see " << dir << "/report.log)\n";
    return 1;
  }
  std::ostringstream table;
  print_run_summary(table, summarize_run(dir, scenario), dir);
  std::ofstream(dir + "/report.txt") << table.str();
  std::cout << "report: " << dir << "/report.png, report.svg, report.txt\n";
  return 0;
}

}  // namespace heli
