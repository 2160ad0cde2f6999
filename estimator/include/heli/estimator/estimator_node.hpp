// The estimator participant: measurements in, state estimates out.
#pragma once

#include "heli/config/config.hpp"

namespace heli {

struct EstimatorNodeOptions {
  double startup_timeout = 30;  // s
};

int run_estimator_node(const Config& config, const EstimatorNodeOptions& options);

}  // namespace heli
