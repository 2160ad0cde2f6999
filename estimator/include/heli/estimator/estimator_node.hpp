// The estimator participant: measurements in, state estimates out.
#pragma once

#include <string>
#include <vector>

#include "heli/config/config.hpp"

namespace heli {

struct EstimatorNodeOptions {
  double startup_timeout = 30;  // s
  bool stay = false;  // once the run is over, wait for the next plant instead of exiting
  bool lockstep = false;  // the plant runs in lockstep: a silent input is late (topics::kLockstepPatience)
  // Nodes that must be ready before it is (--wait-for). A recorder among them must receive every
  // estimate instead (ready_before_producing says why): a writer sends a reader nothing before it
  // has matched it, so the estimates of an estimator that died just after the start would never
  // reach the recording (its durable history goes with it).
  std::vector<std::string> wait_for;
};

int run_estimator_node(const Config& config, const EstimatorNodeOptions& options);

}  // namespace heli
