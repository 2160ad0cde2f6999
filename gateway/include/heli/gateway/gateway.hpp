// The gateway participant: maps the board's serial protocol to the same DDS topics the Bullet
// plant uses (so estimator and controller cannot tell them apart), plus board telemetry and the
// link status; sends the controller's commands (host control) or the set-points (on-board MPC).
#pragma once

#include <string>
#include <vector>

#include "heli/config/config.hpp"
#include "heli/protocol/protocol.hpp"

namespace heli {

struct GatewayOptions {
  std::string port;  // serial device (a pty for the virtual board)
  int baud = 115200;
  proto::Mode mode = proto::Mode::host_control;
  double duration = 0;  // s of board time after arming; 0 = until stopped
  std::vector<std::string> wait_for;  // peers that must be ready before the board is armed
  double startup_timeout = 30;        // s
};

// Opens `port` raw 8N1 at `baud` (one of proto::kBaudRates); -1 and a reason when it cannot.
int open_serial(const std::string& port, int baud, std::string& error);

// A board's fault record in words: the exception, where, and the fault status bits by name.
std::string describe_fault(const proto::FaultReport& report);

// What grew from `before` to `now` ("+2 tick overruns, +1 frames out dropped"), or "".
std::string diagnostics_growth(const proto::Diagnostics& before, const proto::Diagnostics& now);

// Why a --baud is refused: the rates OpenSDA's USB-serial bridge reproduces, and what else does.
std::string baud_refusal();

// Why `port` can never be the board's serial device, or "" if it is one or does not exist yet.
// A path that exists but is no terminal (a file, a directory, /dev/null) will not become one, so
// it is refused at once; a missing one may still appear (a USB board plugged in, the virtual
// board's link), so the gateway waits for it as for a re-plugged device.
std::string serial_device_problem(const std::string& port);

int run_gateway(const Config& config, const GatewayOptions& options);

}  // namespace heli
