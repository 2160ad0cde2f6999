// The controller participant: state estimates and set-points in, actuator commands and
// controller status out, through the incremental MPC.
#pragma once

#include <string>
#include <vector>

#include "heli/config/config.hpp"

namespace heli {

struct ControllerNodeOptions {
  bool wait_for_setpoints = false;  // be ready only once a complete set-point schedule arrived
  bool standby = false;  // a hot standby: commands with a lower ownership strength than a primary,
                         // following the primary's u(k-1), so that its takeover is bumpless
  double startup_timeout = 30;      // s
  bool stay = false;  // once the run is over, wait for the next plant instead of exiting
  bool lockstep = false;  // the plant runs in lockstep: a silent input is late (topics::kLockstepPatience)
  // Nodes that must be ready before it is (--wait-for). A recorder among them must receive every
  // command and status instead (see the estimator's): a controller killed 9 ms into a lockstep
  // flight had left none of its commands in the recording.
  std::vector<std::string> wait_for;
};

int run_controller_node(const Config& config, const ControllerNodeOptions& options);

}  // namespace heli
