// Shared by the end-to-end tests: run folders, recorded values, and the launcher's children.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "heli/monitor/csv_table.hpp"
#include "process_support.hpp"

namespace heli::test {

// A config file that puts a test on a DDS domain of its own (tests run in parallel).
inline std::string domain_config(const std::string& dir, int domain, const std::string& extra = "") {
  return write_file(dir + "/config.yaml", "dds: {domain: " + std::to_string(domain) + "}\n" + extra);
}

// The value of `column` at the last row with stamp <= t.
inline double at(const CsvTable& table, const std::string& column, double t) {
  const auto& stamp = table.column("stamp");
  const auto& values = table.column(column);
  double v = NAN;
  for (std::size_t i = 0; i < stamp.size() && stamp[i] <= t + 1e-9; ++i) v = values[i];
  return v;
}

// Every command within 0..100 % and the 5 %/sample rate limit (float rounding allowed).
inline void expect_commands_within_limits(const CsvTable& commands) {
  for (const char* u : {"vm_pitch", "vm_yaw"})
    for (double v : commands.column(u)) {
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 100.0);
    }
  for (const char* du : {"du_pitch", "du_yaw"})
    for (double v : commands.column(du)) EXPECT_LE(std::abs(v), 5.0 + 1e-4);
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

// The child of `parent` whose first argument is `role` (one of the launcher's nodes), or -1.
inline pid_t child_with_role(pid_t parent, const std::string& role) {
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
      return std::stoi(name);
  }
  return -1;
}

}  // namespace heli::test
