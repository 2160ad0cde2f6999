// The estimator participant: measurements in, state estimates out.
#pragma once

#include "heli/config/config.hpp"

namespace heli {

struct EstimatorNodeOptions {
  double startup_timeout = 30;  // s
  bool stay = false;  // once the run is over, wait for the next plant instead of exiting
  bool lockstep = false;  // the plant runs in lockstep: a silent input is late (topics::kLockstepPatience)
};

int run_estimator_node(const Config& config, const EstimatorNodeOptions& options);

}  // namespace heli
