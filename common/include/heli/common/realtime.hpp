// Real-time scheduling of a node process (the `realtime.*` keys, `--rt-priority`, `--cpu`):
// SCHED_FIFO with locked memory, and CPU affinity. Applied before the node's DDS participant
// exists, so every thread Fast DDS starts inherits them.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace heli {

struct RealtimeSettings {
  int priority = 0;  // SCHED_FIFO priority 1..99; 0 = the normal scheduler
  std::string cpus;  // CPUs the process may run on, as taskset lists them ("0", "0,1", "0-3"); "" = any
};

// The CPUs of a list such as "0,2-3", or nothing if the text is not such a list or names a CPU
// this machine does not have (`online` CPUs: 0 .. online-1).
std::optional<std::vector<int>> parse_cpu_list(const std::string& text, int online);
int online_cpus();

// What apply_realtime did: a line for the log, and what it could not do (not permitted), which
// the node warns about and runs on without.
struct RealtimeOutcome {
  std::string applied;
  std::vector<std::string> refused;
};
RealtimeOutcome apply_realtime(const RealtimeSettings& settings);

// The nice values of heli's nodes where the machine allows it (root, CAP_SYS_NICE, or a nice
// limit that allows it, RLIMIT_NICE). A loop on the wall clock comes first, so other work on a
// busy machine does not starve it past its 200 ms timeouts. A lockstep node has no deadline but runs flat out: it comes below the real-time loops
// (at their level it starved one beside it) and above ordinary work (at 0, beside two CPU hogs,
// it went without CPU for seconds and its heartbeat lapsed).
constexpr int kNodeNice = -10;
constexpr int kLockstepNodeNice = -5;

// With autogroup scheduling (Linux's default), nice acts only between the processes of one
// session: the CPU is shared between sessions first, by each session's own nice value. Sets this
// process's session's nice value (`/proc/self/autogroup`), so call it in a session of its own.
// Without CAP_SYS_ADMIN it may wait up to 2.2 s for its turn (realtime.cpp). Async-signal-safe
// (no stdio, no allocation): heli sim calls it in a child forked from its multithreaded
// launcher, before the exec.
void set_session_nice(int nice);

// A node process started at the default nice value (0) takes `nice` if it may; one started with
// `nice` keeps what it was given. heli sim gives each of its nodes a session of its own at that
// value. A node started by hand without a terminal (has_terminal(): by a test harness, CI, cron,
// a service) takes one too: in the session it shares, beside a flight whose nodes each have one, it
// got a fraction of the CPU whatever its nice (a board-sim fell 866 ms behind real time beside a
// lockstep sweep). A node with a terminal stays in its session, so that Ctrl-C reaches it.
void favour_node_process(int nice);

// A lockstep flight is batch work: its processes (launcher, nodes, recorder) run SCHED_BATCH. A
// woken batch thread does not preempt the running one, so a node finishes its writes and its
// callback before the next node's thread runs, instead of the two trading the CPU at each
// datagram (interleaved lockstep flights: 4 614-4 997 samples/s against 3 898-4 197; heli tune
// 18 % faster). The price: beside two CPU hogs the slowest flight was slower (984 against 2 446
// samples/s). The processes it starts inherit it. `batch` false: a process that inherited it (a
// real-time node started by a lockstep process) gets the normal scheduler back. Needs no privilege.
void schedule_as_batch_work(bool batch);

// Whether this process has a controlling terminal (it can open /dev/tty).
bool has_terminal();

// The slots of a loop that runs at a fixed period of wall-clock time (seconds on the clock of
// wall_seconds()). A loop that fell more than a period behind (it was frozen, or the machine
// stalled) restarts the clock from now instead of racing through the slots it missed: a real-time
// plant or board-sim would find no input in them and fail safe on inputs that were never late.
class RealTimeClock {
 public:
  RealTimeClock(double period, double start) : period_(period), start_(start) {}
  double slot(long k) const { return start_ + double(k) * period_; }  // when slot k begins
  // If slot k began more than a period before `now`: slot k begins now, and how late it was (s)
  // is returned. Otherwise 0.
  double catch_up(long k, double now) {
    const double late = now - slot(k);
    if (late <= period_) return 0;
    start_ += late;
    return late;
  }

 private:
  double period_, start_;
};

// The gaps between the turns of a loop whose turns are short. A gap longer than `stall` s means
// the loop itself was not running (stopped, or the whole machine stalled): what it timed
// meanwhile says nothing about its peers.
class StallWatch {
 public:
  StallWatch(double stall, double now) : stall_(stall), last_(now) {}
  // A turn at `now`: true if the loop was stalled since the previous one.
  bool turn(double now) {
    const bool stalled = now - last_ > stall_;
    last_ = now;
    return stalled;
  }

 private:
  double stall_, last_;
};

}  // namespace heli
