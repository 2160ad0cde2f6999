// Set-point participants: the scenario source of a run, and `heli setpoint` by hand.
#pragma once

#include "heli/config/config.hpp"

namespace heli {

// Publishes the whole schedule (durable, so a late controller still gets it), then stays until
// stopped so that the schedule stays available.
int run_scenario_source(const Config& config, const Scenario& scenario);

// Sends one set-point, in force from `at` (0 = at once); fails if no controller listens.
int send_setpoint(const Config& config, double theta, double psi, double at);

}  // namespace heli
