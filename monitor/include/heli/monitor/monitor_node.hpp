// `heli monitor`: joins the domain, shows every heli topic (writers, rate, latest values) and
// optionally records each topic to DIR/<topic>.csv.
#pragma once

#include <string>

#include "heli/common/config.hpp"

namespace heli {

struct MonitorOptions {
  std::string record_dir;      // empty: do not record
  bool live = true;            // print the topic table every `period` seconds
  double period = 1.0;         // s
  bool until_finished = false; // exit once the plant reports finished and the topics went quiet
  bool wait_for_writers = false;  // report ready only once every data topic has a writer
  double startup_timeout = 30;    // s, for wait_for_writers
};

int run_monitor_node(const Config& config, const MonitorOptions& options);

}  // namespace heli
