// The everyday topic tools, as `ros2 topic list -v / echo / hz` are for ROS 2: `heli topics`
// lists every heli topic on the domain with its type, QoS, writers and readers; `heli echo`
// prints a topic's samples as they arrive; `heli hz` its rate, jitter and deadline misses. They
// join the domain as plain participants (no heli/node_state), so a run never waits for them,
// and end cleanly on SIGINT/SIGTERM (install_stop_handlers first) with exit code 0.
#pragma once

#include <string>

#include "heli/config/config.hpp"

namespace heli {

// "heli/measurement" or "measurement" -> "heli/measurement"; empty if no data topic has that name.
std::string data_topic_named(const std::string& name);
// The data topics, for messages: "measurement, state_estimate, ...".
std::string data_topic_list();

// Waits `wait_s` for discovery, prints every heli topic seen and exits 0 (1 if none was seen).
int run_topics(const Config& config, double wait_s);

enum class EchoFormat { yaml, csv, json };
struct EchoOptions {
  std::string topic;  // a data topic (data_topic_named)
  long count = 0;     // exit after this many samples; 0 = until stopped
  EchoFormat format = EchoFormat::yaml;
};
// Prints every sample: YAML documents ("field: value", "---" between), CSV (a header, then one
// row per sample: the recorder's layout) or JSON lines (one object per sample).
int run_echo(const Config& config, const EchoOptions& options);

struct HzOptions {
  std::string topic;  // a data topic
  int window = 100;   // intervals the statistics are taken over
  double period = 1;  // s between two printed lines
};
// Once a period: the rate over the window (from the samples' reception times), the shortest and
// longest interval and their standard deviation, and how many intervals exceeded the deadline
// the writers offer (the consumer's failsafe timeout) since the start.
int run_hz(const Config& config, const HzOptions& options);

}  // namespace heli
