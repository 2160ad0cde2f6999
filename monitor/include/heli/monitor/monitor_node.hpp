// `heli monitor`: joins the domain, shows every heli topic (writers, rate, latest values) and
// optionally records each topic to DIR/<topic>.csv.
#pragma once

#include <string>
#include <vector>

#include "heli/config/config.hpp"
#include "heli/monitor/mcap_writer.hpp"

namespace heli {

struct MonitorOptions {
  std::string record_dir;      // empty: do not record
  bool live = true;            // print the topic table every `period` seconds
  double period = 1.0;         // s
  bool until_finished = false; // exit once the plant reports finished and the topics went quiet
  std::vector<std::string> wait_for_topics;  // report ready only once these topics have a writer
                                             // (names without "heli/", e.g. "measurement")
  double startup_timeout = 30;    // s, for wait_for_writers
  bool append = false;            // continue the CSVs of record_dir; MCAP into the first free run-N.mcap
  LogTime log_time = LogTime::wall;  // of the MCAP messages
};

int run_monitor_node(const Config& config, const MonitorOptions& options);

}  // namespace heli
