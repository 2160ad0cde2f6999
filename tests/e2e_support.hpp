// Shared by the end-to-end tests: run folders, recorded values, and the launcher's children.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "heli/monitor/csv_table.hpp"
#include "process_support.hpp"

namespace heli::test {

// A config file that puts a test on a DDS domain of its own (tests run in parallel).
inline std::string domain_config(const std::string& dir, int domain, const std::string& extra = "") {
  return write_file(dir + "/config.yaml", "dds: {domain: " + std::to_string(claim_domain(domain)) + "}\n" + extra);
}

// The value of `column` at the last row with stamp <= t.
inline double at(const CsvTable& table, const std::string& column, double t) {
  const auto& stamp = table.column("stamp");
  const auto& values = table.column(column);
  double v = NAN;
  for (std::size_t i = 0; i < stamp.size() && stamp[i] <= t + 1e-9; ++i) v = values[i];
  return v;
}

// The limits of eq (24) as a run's config sets them.
struct Limits {
  double u_min[2] = {0, 0}, u_max[2] = {100, 100}, du_max[2] = {5, 5};
};

// Every command within [u_min, u_max] and the rate limit du_max of u(k-1), exactly: the
// controller projects its commands, so not even rounding may step outside. u(k-1) is the
// recorded u_prev where there is one (host commands), else the previous row (board telemetry,
// checked in the board's single precision).
inline void expect_commands_within_limits(const CsvTable& commands, const Limits& limits = {}) {
  const char* u[] = {"vm_pitch", "vm_yaw"};
  const char* du[] = {"du_pitch", "du_yaw"};
  const char* u_prev[] = {"u_prev_0", "u_prev_1"};
  for (int i = 0; i < 2; ++i) {
    const auto& values = commands.column(u[i]);
    for (std::size_t r = 0; r < commands.rows(); ++r) {
      const double v = values[r];
      EXPECT_TRUE(v >= limits.u_min[i] && v <= limits.u_max[i]) << u[i] << " = " << v << " at row " << r;
      EXPECT_LE(std::abs(commands.column(du[i])[r]), limits.du_max[i]) << du[i] << " at row " << r;
      const bool recorded = commands.has(u_prev[i]);
      if (!recorded && r == 0) continue;
      if (recorded) {
        const double before = commands.column(u_prev[i])[r];
        EXPECT_TRUE(v >= before - limits.du_max[i] && v <= before + limits.du_max[i])
            << u[i] << " = " << v << " from " << before << " at row " << r;
        continue;
      }
      // The board computes in single precision: its guarantee holds in float arithmetic.
      const float now = float(v), before = float(values[r - 1]), du_max = float(limits.du_max[i]);
      EXPECT_TRUE(now >= before - du_max && now <= before + du_max && std::abs(now - before) <= du_max)
          << u[i] << " = " << now << " from " << before << " at row " << r;
    }
  }
}

// The constrained scenario and tuning of tests/data/constrained.
inline const std::string kConstrainedDir = HELI_TEST_SOURCE_DIR "/data/constrained";
inline Limits constrained_limits() { return {{0, 0}, {50, 30}, {5, 5}}; }

// A run of the constrained scenario: every bound of eq (24) was reached (within 1e-9: the
// projection puts the command on it) on both axes, and every set-point was reached by the end
// of its step, within `tolerance` rad (`outputs`: truth or measurements, with theta and psi by
// stamp).
inline void expect_constrained_run(const CsvTable& commands, const CsvTable& outputs, double tolerance) {
  const Limits l = constrained_limits();
  expect_commands_within_limits(commands, l);
  const char* u[] = {"vm_pitch", "vm_yaw"};
  const char* du[] = {"du_pitch", "du_yaw"};
  for (int i = 0; i < 2; ++i) {
    int at_min = 0, at_max = 0, rising = 0, falling = 0;
    for (double v : commands.column(u[i])) {
      at_min += std::abs(v - l.u_min[i]) <= 1e-9;
      at_max += std::abs(v - l.u_max[i]) <= 1e-9;
    }
    for (double v : commands.column(du[i])) {
      rising += v >= l.du_max[i] - 1e-6;
      falling += v <= -l.du_max[i] + 1e-6;
    }
    EXPECT_GT(at_min, 0) << u[i] << " never at its lower bound";
    EXPECT_GT(at_max, 0) << u[i] << " never at its upper bound";
    EXPECT_GT(rising, 0) << u[i] << " never at its rate limit upwards";
    EXPECT_GT(falling, 0) << u[i] << " never at its rate limit downwards";
  }
  // The end of each step of tests/data/constrained/scenario.yaml, and where it should be.
  const double ends[][3] = {{11.95, 0.45, 0}, {21.95, 0.45, 1.5}, {31.95, -0.4, 1.5},
                            {41.95, -0.4, -1.0}, {51.95, 0.3, 0.5}, {60.0, 0, 0}};
  for (const auto& [t, theta, psi] : ends) {
    EXPECT_LT(std::abs(at(outputs, "theta", t) - theta), tolerance) << "theta at t = " << t;
    EXPECT_LT(std::abs(at(outputs, "psi", t) - psi), tolerance) << "psi at t = " << t;
  }
}

// `heli check RUN`: every decision recorded in RUN/actuator_command.csv re-solved from the
// recording and certified against the KKT conditions of its QP (1e-9), the command exactly within
// its bounds. `config`: the run's config when RUN has none (nodes started one by one).
inline void expect_decisions_certified(const std::string& run_dir, const std::string& config = "") {
  std::vector<std::string> args = {"check", run_dir};
  if (!config.empty()) args.insert(args.end(), {"--config", config});
  Process check(args, std::filesystem::path(run_dir).parent_path().string(), "check");
  ASSERT_TRUE(check.wait(60));
  EXPECT_EQ(check.exit_code(), 0) << check.err();
  EXPECT_NE(check.out().find(" decisions checked ("), std::string::npos) << check.out() << check.err();
}

// The children of `parent` whose first argument is `role` (the launcher's nodes, heli tune's runs).
inline std::vector<pid_t> children_with_role(pid_t parent, const std::string& role) {
  std::vector<pid_t> children;
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(entry.path() / "stat");
    std::string pid, comm, state;
    pid_t ppid = 0;
    stat >> pid >> comm >> state >> ppid;
    if (ppid != parent) continue;
    const std::string cmdline = Process::slurp(entry.path() / "cmdline");
    const auto first_end = cmdline.find('\0');
    if (first_end != std::string::npos && cmdline.compare(first_end + 1, role.size() + 1, role + std::string(1, '\0')) == 0)
      children.push_back(std::stoi(name));
  }
  return children;
}

// The child of `parent` whose first argument is `role`, or -1.
inline pid_t child_with_role(pid_t parent, const std::string& role) {
  const std::vector<pid_t> children = children_with_role(parent, role);
  return children.empty() ? -1 : children.front();
}

// Whether a process has ended (no longer there, or a zombie).
inline bool gone(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string skip, state;
  if (!(stat >> skip >> skip >> state)) return true;
  return state == "Z";
}

}  // namespace heli::test
