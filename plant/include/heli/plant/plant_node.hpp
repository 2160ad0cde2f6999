// The plant participant: the Bullet rig behind encoders and motors, on DDS.
#pragma once

#include <string>
#include <vector>

#include "heli/config/config.hpp"

namespace heli {

struct PlantNodeOptions {
  bool lockstep = true;   // advance a sample only once its command arrived (else: wall clock)
  double duration = 60;   // s of simulated time
  std::vector<std::string> wait_for = {"estimator", "controller"};  // peers that must be ready
  double startup_timeout = 30;  // s
};

// Runs until the duration is flown or a stop is requested; returns the process exit code.
int run_plant_node(const Config& config, const PlantNodeOptions& options);

}  // namespace heli
