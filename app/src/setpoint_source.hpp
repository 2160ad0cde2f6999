// Set-point participants: the scenario source of a run, and `heli setpoint` by hand.
#pragma once

#include "heli/config/config.hpp"

namespace heli {

// Publishes the whole schedule (durable, so a late controller still gets it), then stays until
// stopped so that the schedule stays available.
int run_scenario_source(const Config& config, const Scenario& scenario);

// Sends one set-point, in force from `at` (0 = at once), and waits for every listening
// controller's answer on heli/setpoint_ack. 0 accepted; 1 no controller listens, or one does not
// answer, within `timeout` s (each); 2 invalid here (not finite, outside config.setpoints); 3
// refused by a controller (e.g. its schedule is full), with its reason.
int send_setpoint(const Config& config, double theta, double psi, double at, double timeout);

}  // namespace heli
