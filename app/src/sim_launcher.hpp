// `heli sim`: plant, estimator, controller, set-point source and recorder as separate processes,
// supervised by process and by heartbeat, with optional fault injection.
#pragma once

#include <string>
#include <vector>

#include "heli/config/config.hpp"

namespace heli {

enum class Rig { sim, virtual_board, board };

// `--fault NODE:ACTION@T`: at T s of the flight (run time, from its first measurement) the
// launcher sends NODE a signal: kill SIGKILL, stop SIGSTOP, cont SIGCONT, restart SIGKILL and
// the same node started again with the same arguments.
enum class FaultAction { kill, stop, cont, restart };
struct Fault {
  std::string node;  // plant, estimator, controller, standby, setpoints, recorder, gateway, board
  FaultAction action = FaultAction::kill;
  double at = 0;     // s of run time
  std::string text;  // as given
};
// Parses "NODE:ACTION@T"; false with `why` naming what is wrong and what is allowed.
bool parse_fault(const std::string& text, Fault& fault, std::string& why);

struct SimOptions {
  std::string config_path;   // as given (the run folder gets the effective config)
  bool lockstep = true;      // the Bullet plant only; a board runs on its own clock
  std::string record_dir;    // empty: heli-runs/<date-time>
  Rig rig = Rig::sim;
  std::string port;          // serial device of the board (rig board)
  int baud = 115200;
  bool onboard_mpc = false;  // board rigs: the board runs estimator and MPC (the paper's mode)
  double speed = 1.0;        // virtual board: board time per wall time
  std::vector<Fault> faults;
  bool standby = false;      // a hot-standby controller beside the primary (MPC on the host)
  std::string log_time = "wall";  // of the recording's MCAP messages: wall or sim (heli monitor --log-time)
  bool plot = true;          // draw report.png/svg at the end (heli tune leaves it to heli report)
};

// The exit codes of `heli sim` (README and `heli sim --help` list the same).
namespace sim_exit {
constexpr int ok = 0;
constexpr int bad_input = 2;
constexpr int node_failed = 10;  // + i: plant or gateway 10, estimator 11, controller 12,
                                 // setpoints 13, recorder 14, virtual board 15 (died or froze)
constexpr int failsafe = 16;     // some sample was flown in failsafe (plant or board)
constexpr int incomplete_recording = 17;  // a loop topic misses samples of the flight
constexpr int timed_out = 18;    // the run did not end within its time limit
constexpr int standby_failed = 19;  // the hot-standby controller died or froze
constexpr int interrupted = 130;
}  // namespace sim_exit
extern const char* const kSimExitCodes;  // the list above, for --help

// Why options.faults cannot be injected into the run of `options` (a node it does not start), or
// "" if they can. run_sim checks it too, before anything starts.
std::string fault_problem(const SimOptions& options);

int run_sim(const SimOptions& options, const Config& config, const Scenario& scenario);

}  // namespace heli
