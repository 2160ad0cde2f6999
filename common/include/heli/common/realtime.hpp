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

// The nice value of heli's nodes where the machine allows it (root or CAP_SYS_NICE), so other
// work on a busy machine does not starve a loop past its 200 ms timeouts.
constexpr int kNodeNice = -10;

// A node process started at the default nice value (0) takes kNodeNice if it may; one started
// with `nice` keeps what it was given. It acts within the process's session (autogroup): heli
// sim gives each of its nodes a session of its own at kNodeNice as well.
void favour_node_process();

}  // namespace heli
