// The controller participant: state estimates and set-points in, actuator commands and
// controller status out, through the incremental MPC.
#pragma once

#include "heli/config/config.hpp"

namespace heli {

struct ControllerNodeOptions {
  bool wait_for_setpoints = false;  // be ready only once a complete set-point schedule arrived
  double startup_timeout = 30;      // s
};

int run_controller_node(const Config& config, const ControllerNodeOptions& options);

}  // namespace heli
