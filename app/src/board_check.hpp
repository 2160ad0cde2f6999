// heli board check: a guided bring-up of a board for its first power-on (link and protocol
// version, the last fault record, each encoder while the user moves its axis by hand, each motor
// at a low bounded duty once the user says the propellers are clear, a summary).
#pragma once

#include <string>

#include "heli/config/config.hpp"

namespace heli {

struct BoardCheckOptions {
  std::string port;
  int baud = 115200;
  double duty = 10;  // % for each motor in turn (the board itself holds motor tests at <= 15 %)
  double spin = 2;   // s per motor
};

// Exit codes: 0 every step passed, 1 a step failed, 2 bad input (the device cannot be opened),
// 3 aborted by a key, 130 interrupted (Ctrl-C). The motors are off (board disarmed) on every exit.
int run_board_check(const Config& config, const BoardCheckOptions& options);

}  // namespace heli
