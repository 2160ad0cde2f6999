// Real-time scheduling of a node process (the `realtime.*` keys, `--rt-priority`, `--cpu`):
// SCHED_FIFO with locked memory, and CPU affinity. Applied before the node's DDS participant
// exists, so every thread Fast DDS starts inherits them.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace heli {

struct RealtimeSettings {
  int priority = 0;  // SCHED_FIFO priority 1..99; 0 = the normal scheduler
  std::string cpus;  // CPUs the process may run on, as taskset lists them ("0", "0,1", "0-3"); "" = any
};

// The CPUs of a list such as "0,2-3", or nothing if the text is not such a list or names a CPU
// this machine does not have (`online` CPUs: 0 .. online-1).
std::optional<std::vector<int>> parse_cpu_list(const std::string& text, int online);
int online_cpus();

// What apply_realtime did: a line for the log, and what it could not do (not permitted), which
// the node warns about and runs on without.
struct RealtimeOutcome {
  std::string applied;
  std::vector<std::string> refused;
};
RealtimeOutcome apply_realtime(const RealtimeSettings& settings);

}  // namespace heli
