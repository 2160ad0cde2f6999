// `heli sim`: plant, estimator, controller, set-point source and recorder as separate processes.
#pragma once

#include <string>

#include "heli/config/config.hpp"

namespace heli {

enum class Rig { sim, virtual_board, board };

struct SimOptions {
  std::string config_path;   // as given (the run folder gets the effective config)
  bool lockstep = true;      // the Bullet plant only; a board runs on its own clock
  std::string record_dir;    // empty: heli-runs/<date-time>
  Rig rig = Rig::sim;
  std::string port;          // serial device of the board (rig board)
  int baud = 115200;
  bool onboard_mpc = false;  // board rigs: the board runs estimator and MPC (the paper's mode)
  double speed = 1.0;        // virtual board: board time per wall time
};

// Exit codes: 0 success; 2 bad input; 130 interrupted; when a node failed: plant or gateway 10,
// estimator 11, controller 12, setpoints 13, recorder 14, virtual board 15.
int run_sim(const SimOptions& options, const Config& config, const Scenario& scenario);

}  // namespace heli
