// The virtual board: the firmware core built for the host, its encoders and motors wired to the
// nonlinear plant (RK4 of eqs (1)-(2), with the plant's realism knobs), its UART a pseudo-terminal.
#pragma once

#include <string>

#include "heli/config/config.hpp"
#include "heli/firmware/firmware.hpp"

namespace heli {

struct BoardSimOptions {
  std::string link;    // if set, a symlink to the pty is kept here (stable across re-plugs)
  double speed = 1.0;  // board time per wall time (1 = real time)
  double duration = 0; // s of board time; 0 = until stopped
  bool hand = false;   // read hand moves of the axes from stdin (see run_board_sim)
};

// The firmware configuration the virtual board (and the gateway) derive from a heli config.
fw::FirmwareConfig firmware_config(const Config& config);

// Runs the board; prints "pty: <path>" on stdout once the UART is up. SIGUSR1 unplugs the UART
// for one second (the pty closes and a new one appears behind `link`). With `hand`, each stdin line
// `move pitch|yaw DEGREES [SECONDS]` takes that axis by hand and moves it by DEGREES over SECONDS
// (default 1), then holds it there; `release` lets go of both (what a person does during the
// encoder steps of `heli board check`).
int run_board_sim(const Config& config, const BoardSimOptions& options);

}  // namespace heli
