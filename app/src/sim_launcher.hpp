// `heli sim`: plant, estimator, controller, set-point source and recorder as separate processes.
#pragma once

#include <string>

#include "heli/common/config.hpp"

namespace heli {

struct SimOptions {
  std::string config_path;   // as given (the run folder gets the effective config)
  bool lockstep = true;
  std::string record_dir;    // empty: heli-runs/<date-time>
};

// Exit codes: 0 success; 2 bad input; 130 interrupted; 10 + i when child i failed
// (plant 10, estimator 11, controller 12, setpoints 13, recorder 14).
int run_sim(const SimOptions& options, const Config& config, const Scenario& scenario);

}  // namespace heli
