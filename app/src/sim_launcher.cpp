#include "sim_launcher.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <string_view>
#include <thread>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/common/realtime.hpp"
#include "heli/common/stale_segments.hpp"
#include "report.hpp"
#include "run_report.hpp"
#include "spawn.hpp"

namespace heli {

const char* const kSimExitCodes =
    "Exit codes: 0 success; 2 bad input (nothing started); 10 the plant or gateway, 11 the estimator, 12 the "
    "controller, 13 the set-point source, 14 the recorder, 15 the virtual board died or froze (no heartbeat); 16 "
    "samples were flown in failsafe (plant or board); 17 the recording misses samples of the flight; 18 the run did "
    "not end within its time limit; 19 the hot-standby controller died or froze; 70 Fast DDS did not finish deleting "
    "heli sim's own participant (a node's: that node's code); 130 interrupted.";

namespace {

using topics::NodeStateValue;

// s between two turns of the launcher's loop (each waits 5 ms) that mean it was not running.
constexpr double kSelfStall = 0.25;
// A node that ends by itself (the recorder, once it saw the run finished) may have seen the
// driver's "finished" before this launcher did: its exit 0 is a failure only if the driver has
// not finished this long after it (s).
constexpr double kCleanExitGrace = 2.0;
const char* const kFaultNodes[] = {"plant", "estimator", "controller", "standby", "setpoints", "recorder", "gateway", "board"};
const char* const kFaultActions[] = {"kill", "stop", "cont", "restart"};

struct Child {
  Child(std::string name, std::vector<std::string> args, int failure_code, bool essential = false)
      : name(std::move(name)), args(std::move(args)), failure_code(failure_code), essential(essential) {}
  std::string name;  // as on heli/node_state and in --fault
  std::vector<std::string> args;
  int failure_code = 1;    // the launcher's exit code when this node fails
  bool essential = false;  // the flight cannot go on without it (plant, gateway, board)
  pid_t pid = -1;
  bool exited = false;
  int status = 0;
  long peak_memory_kb = 0;  // the largest VmHWM read of its processes (note_peak_memory)
  bool killed_by_fault = false;
  std::string stopped_by;  // the --fault that stopped it (until a cont)
  bool replaced = false;   // the primary controller, dead or frozen, whose standby flies on
  // While its heartbeat is lost: its main thread's count of sleeps, and since when it is so.
  long sleeps = -1;
  double sleeps_since = 0;
};

// A lost heartbeat means a frozen node only if the OS agrees: its main thread is stopped
// (SIGSTOP, a debugger) or has not gone to sleep by itself for this long (s; a live main loop
// sleeps every 20 ms at most). One that goes on sleeping and waking is alive, its beats late: on
// a loaded machine a live estimator's and recorder's heartbeats once lapsed, two runs at once.
constexpr double kFrozenConfirm = 0.25;

// One thread of a process, as /proc/PID/task/TID tells it.
struct ProcThread {
  char state = '?';              // R running, S sleeping, D in I/O, T stopped, t traced, ...
  long voluntary_switches = -1;  // how often it went to sleep by itself
};

// The number after `key` ("VmHWM:") on a line of a /proc status file, or -1 on another line.
long status_number(const std::string& line, std::string_view key) {
  return line.compare(0, key.size(), key) == 0 ? std::atol(line.c_str() + key.size()) : -1;
}

ProcThread read_thread(const std::string& task_dir) {
  ProcThread t;
  std::ifstream status(task_dir + "/status");
  for (std::string line; std::getline(status, line);) {
    const std::size_t state = line.rfind("State:", 0) == 0 ? line.find_first_not_of(" \t", 6) : std::string::npos;
    if (state != std::string::npos) t.state = line[state];
    if (const long switches = status_number(line, "voluntary_ctxt_switches:"); switches >= 0) t.voluntary_switches = switches;
  }
  return t;
}

// The kernel function a thread sleeps in, or "?".
std::string wait_channel(const std::string& task_dir) {
  std::ifstream wchan(task_dir + "/wchan");
  std::string text;
  return std::getline(wchan, text) && !text.empty() ? text : "?";
}

std::string task_dir(pid_t pid, pid_t tid) { return "/proc/" + std::to_string(pid) + "/task/" + std::to_string(tid); }

// What /proc says of a process's main thread: "" if it is running its loop, else why not.
std::string main_thread_stuck(Child& c, double now) {
  const ProcThread main = read_thread(task_dir(c.pid, c.pid));
  if (main.state == 'T' || main.state == 't') return "its main thread is stopped";
  if (main.voluntary_switches != c.sleeps) {
    c.sleeps = main.voluntary_switches;
    c.sleeps_since = now;
    return "";
  }
  if (now - c.sleeps_since < kFrozenConfirm) return "";
  return main.voluntary_switches < 0 ? "" : "its main thread has not slept, nor beaten, for " + std::to_string(int(kFrozenConfirm * 1000)) + " ms";
}

// Starts the nodes of one run: this executable, at the nice the run calls for, where the
// machine allows it (root, CAP_SYS_NICE or RLIMIT_NICE), so other processes on a busy machine do not starve a
// real-time loop past its 200 ms timeouts. A lockstep node has no deadline (its inputs may come
// late), and it runs flat out: at kNodeNice it starved the real-time runs beside it (a board-sim
// 200 ms without frames, a plant without commands), so it takes kLockstepNodeNice. Every node
// gets a session of its own (set_session_nice says why): the launcher stops its children itself,
// so they need not share its terminal's signals. spawn() says what else a node gets.
class NodeSpawner {
 public:
  NodeSpawner(bool on_wall_clock, spdlog::logger& log)
      : exe_(self_executable()), nice_(on_wall_clock ? kNodeNice : kLockstepNodeNice), log_(log) {}

  // A node that cannot be forked keeps pid -1: collect() reports it as exited (code 127, as a
  // failed exec), and send_signal() sends it nothing (kill(-1) would signal every process).
  void start(Child& c) const {
    c.pid = spawn(exe_, c.args, {nice_, -1});
    if (c.pid < 0) log_.error("cannot start the {}: fork: {}", c.name, std::strerror(errno));
  }

 private:
  std::string exe_;
  int nice_;
  spdlog::logger& log_;
};

std::string describe_exit(int status) {
  if (WIFSIGNALED(status)) return std::string("was killed by signal ") + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  return "exited with code " + std::to_string(WEXITSTATUS(status));
}

bool succeeded(const Child& c) { return c.exited && WIFEXITED(c.status) && WEXITSTATUS(c.status) == 0; }

void send_signal(const Child& c, int sig) {
  if (c.pid > 0) kill(c.pid, sig);
}

// Reaps the child if it has exited (or, with `block`, once it has). A stopped child is not
// reported (no WUNTRACED): the heartbeat tells about those.
bool collect(Child& c, bool block) {
  if (c.pid < 0) {
    c.status = 127 << 8;
  } else if (waitpid(c.pid, &c.status, block ? 0 : WNOHANG) != c.pid) {
    return false;
  }
  c.exited = true;
  return true;
}

// The node's peak resident memory so far: VmHWM, which counts from its exec (wait4's ru_maxrss
// would also count the launcher's pages that the fork copied). Read while the node runs, every
// kMemoryReadPeriod and before it is stopped; a zombie no longer has one.
constexpr double kMemoryReadPeriod = 0.1;  // s
void note_peak_memory(Child& c) {
  if (c.exited) return;
  std::ifstream status("/proc/" + std::to_string(c.pid) + "/status");
  for (std::string line; std::getline(status, line);) c.peak_memory_kb = std::max(c.peak_memory_kb, status_number(line, "VmHWM:"));
}

// Reaps every child that has exited; returns the first newly exited one (or nullptr).
Child* reap(std::vector<Child>& children) {
  Child* first = nullptr;
  for (Child& c : children)
    if (!c.exited && collect(c, false) && !first) first = &c;
  return first;
}

// Where a process's threads wait, from /proc: "main thread S in futex_wait_queue; 9 others: 7 in
// futex_wait_queue, 2 in do_sys_poll", and the main thread's kernel stack where it is readable
// (root). Said of a node that ignored SIGTERM, so that a hang at exit can be found afterwards.
std::string where_threads_wait(pid_t pid) {
  const std::string proc = "/proc/" + std::to_string(pid) + "/task/";
  std::map<std::string, int> others;
  std::string main;
  std::error_code error;
  for (std::filesystem::directory_iterator task(proc, error), end; !error && task != end; task.increment(error)) {
    const std::string dir = task->path().string();
    if (task->path().filename() != std::to_string(pid))
      ++others[wait_channel(dir)];
    else
      main = std::string("main thread ") + read_thread(dir).state + " in " + wait_channel(dir);
  }
  int count = 0;
  std::string listed;
  for (const auto& [wchan, n] : others) {
    count += n;
    listed += (listed.empty() ? "" : ", ") + std::to_string(n) + " in " + wchan;
  }
  std::string stack;
  std::ifstream frames(task_dir(pid, pid) + "/stack");
  for (std::string line; std::getline(frames, line) && stack.size() < 300;) stack += (stack.empty() ? "" : " < ") + line.substr(line.find(' ') + 1);
  return main + "; " + std::to_string(count) + " others: " + listed + (stack.empty() ? "" : "; main thread's kernel stack: " + stack);
}

// SIGTERM (and SIGCONT, so a stopped child gets it) to every named child still running, then
// waits up to `grace` s before SIGKILL.
void stop(std::vector<Child>& children, const std::vector<std::string>& names, double grace, spdlog::logger& log) {
  auto selected = [&](const Child& c) {
    if (names.empty()) return true;
    for (const auto& n : names)
      if (n == c.name) return true;
    return false;
  };
  for (Child& c : children)
    if (!c.exited && selected(c)) {
      note_peak_memory(c);
      send_signal(c, SIGTERM);
      send_signal(c, SIGCONT);
    }
  const double deadline = wall_seconds() + grace;
  for (;;) {
    reap(children);
    bool running = false;
    for (const Child& c : children) running = running || (!c.exited && selected(c));
    if (!running) return;
    if (wall_seconds() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  for (Child& c : children)
    if (!c.exited && selected(c)) {
      log.error("the {} (pid {}) did not exit within {:g} s of SIGTERM: killing it ({})", c.name, c.pid, grace,
                where_threads_wait(c.pid));
      send_signal(c, SIGKILL);
    }
  for (Child& c : children)
    if (!c.exited && selected(c)) collect(c, true);
}

// A frozen node does not react to SIGTERM: it is killed at once, then the others stopped.
void stop_after_freeze(std::vector<Child>& children, Child& frozen, spdlog::logger& log) {
  send_signal(frozen, SIGKILL);
  collect(frozen, true);
  stop(children, {}, kNodeStopGrace, log);
}

// "plant 28.1 MiB, estimator 23.4 MiB, ...": each node's peak resident memory (of the larger
// process where a fault restarted one).
std::string describe_peak_memory(const std::vector<Child>& children) {
  std::string text;
  for (const Child& c : children) {
    char figure[64];
    std::snprintf(figure, sizeof figure, "%s %.1f MiB", c.name.c_str(), c.peak_memory_kb / 1024.0);
    text += (text.empty() ? "" : ", ") + std::string(figure);
  }
  return text;
}

// heli-runs/<date-time>, or <date-time>-2, -3, ... when runs start within the same second: a
// new folder, so a run never replaces another.
std::string default_run_dir() {
  const std::time_t now = std::time(nullptr);
  char name[32];
  std::strftime(name, sizeof name, "%Y%m%d-%H%M%S", std::localtime(&now));
  const std::string base = std::string("heli-runs/") + name;
  std::string dir = base;
  for (int n = 2; std::filesystem::exists(dir); ++n) dir = base + "-" + std::to_string(n);
  return dir;
}

void write_scenario(const std::string& path, const Scenario& scenario) {
  std::ofstream out(path);
  out.precision(17);
  out << "duration: " << scenario.duration << "\nsetpoints:\n";
  for (const ScenarioStep& s : scenario.steps) out << "  - {t: " << s.t << ", theta: " << s.theta << ", psi: " << s.psi << "}\n";
}

// What the launcher sees on the domain: every node's state and heartbeat (heli/node_state, whose
// writers offer MANUAL_BY_TOPIC liveliness asserted by each node's main loop), the flight's run
// time (heli/measurement) and, on a board, the board's state (heli/link_status).
class DomainWatch {
 public:
  // `timed_faults`: wake wait() on every measurement, so a fault is sent at its sample (a
  // lockstep flight runs hundreds of samples a second).
  // `Ts`, `speed`: the sample time and run time per wall time, for the run's clock while no
  // measurement arrives.
  DomainWatch(const DdsSettings& dds, bool board, bool timed_faults, double Ts, double speed)
      : Ts_(Ts),
        speed_(speed),
        dds_(dds, "sim"),
        states_(dds_.reader<msg::NodeState>(ReaderHistory::all, {0, topics::kHeartbeatLease})),
        measurements_(dds_.reader<msg::Measurement>(ReaderHistory::latest)) {
    states_.on_liveliness([this](const fdds::InstanceHandle_t& writer, Liveliness change) {
      std::lock_guard<std::mutex> lock(mutex_);
      events_.emplace_back(writer, change);
    });
    if (board) links_ = std::make_unique<Reader<msg::LinkStatus>>(dds_.reader<msg::LinkStatus>(ReaderHistory::all));
    if (timed_faults) measurements_.notify(waiter_);
  }
  ~DomainWatch() { measurements_.on_data(nullptr); }

  // Until a measurement arrives (with timed faults) or `timeout_s` passes.
  void wait(double timeout_s) { waiter_.wait(timeout_s); }

  // Liveliness changes first, then the states: a state written before a change (a node's last
  // "finished" before its writer leaves) is then never judged by a later change.
  void poll() {
    std::vector<std::pair<fdds::InstanceHandle_t, Liveliness>> events;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      events.swap(events_);
    }
    for (const auto& [writer, change] : events) heartbeats_[writer].liveliness = change;
    take_states();
    take_measurements();
    take_links();
  }

  // Its heartbeat was lost (not gone: a process that exits is the process watch's) after it was
  // ready, and it has not finished: its main loop is frozen.
  bool frozen(const std::string& node) const {
    auto state = states_of_.find(node);
    if (state == states_of_.end() || state->second == NodeStateValue::starting || state->second == NodeStateValue::finished)
      return false;
    bool lost = false;
    for (const auto& [writer, h] : heartbeats_) {
      if (h.forgotten || h.node != node) continue;
      if (h.liveliness == Liveliness::alive) return false;
      lost = lost || h.liveliness == Liveliness::lost;
    }
    return lost;
  }

  bool reached(const std::string& node, NodeStateValue state) const {
    auto it = states_of_.find(node);
    return it != states_of_.end() && it->second == state;
  }

  // A restarted node: the heartbeat and state of the process that was killed no longer count.
  void forget(const std::string& node) {
    poll();
    for (auto& [writer, h] : heartbeats_)
      if (h.node == node) h.forgotten = true;
    states_of_.erase(node);
  }

  bool flying() const { return started_; }
  // s flown since the first measurement. While measurements are late (a frozen plant or gateway),
  // the run's clock goes on with the wall clock, as a real rig's would: a `cont` still comes.
  double run_time() const {
    return std::max(floor_, flown_ + lateness());
  }
  const SampleRef& latest() const { return latest_; }
  const FlightSpans& spans() const { return spans_; }  // per epoch, the first and last k seen
  // The first failsafe of the board (link_status) or of the node that drives the run.
  const FailsafeReport& failsafe() const { return failsafe_; }

 private:
  struct Heartbeat {
    std::string node;
    Liveliness liveliness = Liveliness::alive;
    bool forgotten = false;
  };

  void take_states() {
    msg::NodeState s;
    fdds::SampleInfo info;
    while (states_.take(s, info)) {
      Heartbeat& h = heartbeats_[info.publication_handle];
      if (h.forgotten) continue;
      h.node = s.node().to_string();
      const auto state = static_cast<NodeStateValue>(s.state());
      states_of_[h.node] = state;
      if (state == NodeStateValue::failsafe && (h.node == "plant" || h.node == "gateway"))
        note_failsafe(h.node, s.detail().to_string());
    }
  }

  // Run time adds up across restarts of the plant (whose stamps start again from 0).
  void take_measurements() {
    msg::Measurement m;
    while (measurements_.take(m)) {
      floor_ = std::max(floor_, flown_ + lateness());  // the clock never goes back
      if (started_ && m.stamp() > latest_.stamp) flown_ += m.stamp() - latest_.stamp;
      started_ = true;
      last_arrival_ = wall_seconds();
      latest_ = {long(m.epoch()), long(m.k()), m.stamp()};
      auto [span, fresh] = spans_.try_emplace(latest_.epoch, latest_.k, latest_.k);
      span->second.first = std::min(span->second.first, latest_.k);
      span->second.second = std::max(span->second.second, latest_.k);
    }
  }

  // Run time since the latest measurement beyond the next one's (0 while they come in time).
  double lateness() const {
    if (!started_) return 0;
    return std::max(0.0, (wall_seconds() - last_arrival_) * speed_ - Ts_);
  }

  void take_links() {
    if (!links_) return;
    msg::LinkStatus l;
    while (links_->take(l))
      if (l.board_state() == 3) note_failsafe("board", "fault " + std::to_string(l.board_fault()));
  }

  void note_failsafe(const std::string& source, const std::string& reason) {
    if (!failsafe_.source.empty()) return;
    failsafe_.source = source;
    failsafe_.reason = reason;
    failsafe_.first = latest_;
  }

  const double Ts_, speed_;
  // Before the participant, which outlives them otherwise: a DDS thread can call the readers'
  // callbacks (which use them) until the participant is gone.
  Waiter waiter_;
  std::mutex mutex_;
  std::vector<std::pair<fdds::InstanceHandle_t, Liveliness>> events_;  // from a DDS thread
  Participant dds_;
  Reader<msg::NodeState> states_;
  Reader<msg::Measurement> measurements_;
  std::unique_ptr<Reader<msg::LinkStatus>> links_;
  std::map<fdds::InstanceHandle_t, Heartbeat> heartbeats_;      // by node_state writer
  std::map<std::string, NodeStateValue> states_of_;
  bool started_ = false;
  double flown_ = 0, floor_ = 0, last_arrival_ = 0;  // s of stamps; s of the run's clock; wall s
  SampleRef latest_;
  FlightSpans spans_;
  FailsafeReport failsafe_;
};

const char* action_name(FaultAction a) { return kFaultActions[int(a)]; }

// A restarted recorder keeps what it wrote (--append) and does not wait for the topics' writers:
// in flight they are there, or gone with a node that a fault killed.
void restart_recorder_args(std::vector<std::string>& args) {
  const auto wait = std::find(args.begin(), args.end(), "--wait-for-topics");
  if (wait != args.end()) args.erase(wait, wait + 2);
  args.erase(std::remove(args.begin(), args.end(), "--overwrite"), args.end());  // it continues the recording
  if (args.back() != "--append") args.push_back("--append");
}

// Sends a due fault; a restart kills and spawns the node again (the watch forgets the old one).
void inject(const Fault& f, Child& c, DomainWatch& watch, const NodeSpawner& spawner, double run_time,
            spdlog::logger& log) {
  log.warn("--fault {} at t = {:.2f} s: {} the {} (pid {})", f.text, run_time, action_name(f.action), c.name, c.pid);
  if (c.exited && f.action != FaultAction::restart) return;  // nothing left to signal
  switch (f.action) {
    case FaultAction::kill:
      c.killed_by_fault = true;
      send_signal(c, SIGKILL);
      return;
    case FaultAction::stop:
      c.stopped_by = f.text;
      send_signal(c, SIGSTOP);
      return;
    case FaultAction::cont:
      c.stopped_by.clear();
      send_signal(c, SIGCONT);
      return;
    case FaultAction::restart:  // also a node that an earlier fault killed
      if (!c.exited) {
        note_peak_memory(c);
        send_signal(c, SIGKILL);
        collect(c, true);
      }
      watch.forget(c.name);
      c.exited = c.killed_by_fault = false;
      c.stopped_by.clear();
      if (c.name == "recorder") restart_recorder_args(c.args);
      spawner.start(c);
      log.warn("the {} restarted (pid {})", c.name, c.pid);
      return;
  }
}

// Once the run's nodes are gone (every return of run_sim stops them first): the data-sharing
// segments that a node killed by a signal left in /dev/shm (stale_segments.hpp), also those of
// an earlier run.
class StaleSegmentSweep {
 public:
  StaleSegmentSweep(bool data_sharing, spdlog::logger& log) : data_sharing_(data_sharing), log_(log) {}
  ~StaleSegmentSweep() {
    if (!data_sharing_) return;
    const SegmentSweep sweep = remove_stale_data_sharing_segments();
    if (sweep.removed > 0)
      log_.info("removed {} data-sharing segments ({:.1f} MB) from /dev/shm that writers killed by a signal left",
                sweep.removed, sweep.bytes / 1e6);
  }
  StaleSegmentSweep(const StaleSegmentSweep&) = delete;
  StaleSegmentSweep& operator=(const StaleSegmentSweep&) = delete;

 private:
  bool data_sharing_;
  spdlog::logger& log_;
};

Child* find(std::vector<Child>& children, const std::string& name) {
  for (Child& c : children)
    if (c.name == name) return &c;
  return nullptr;
}

// A primary controller that died or froze in flight while its hot standby runs: the standby has
// taken over (it follows the primary's commands and commands alone once they stop), so the
// flight goes on. A frozen primary is killed first (fenced), so that it cannot resume with stale
// commands. Before the flight, the plant waits for the primary: that is a failed start.
bool hand_over_to_standby(std::vector<Child>& children, Child& failed, const DomainWatch& watch) {
  Child* standby = find(children, "standby");
  if (failed.name != "controller" || !watch.flying() || standby == nullptr || standby->exited) return false;
  if (!failed.exited) {
    send_signal(failed, SIGKILL);
    collect(failed, true);
  }
  failed.replaced = true;
  return true;
}

// The loop topics whose recording must be complete (CSV names).
std::vector<std::string> loop_topics(bool on_board, bool host_loop) {
  if (!on_board) return {"measurement", "state_estimate", "actuator_command", "controller_status", "plant_truth"};
  if (host_loop) return {"measurement", "state_estimate", "actuator_command", "controller_status"};
  return {"measurement"};
}

// The config the nodes of a run get: lockstep advances only on each reply, so its loop readers
// take every sample reliably (topics.hpp).
Config run_config(Config config, const SimOptions& options) {
  if (options.rig == Rig::sim && options.lockstep) config.dds.loop_delivery = LoopDelivery::reliable;
  return config;
}

}  // namespace

// The nodes run_sim starts for `options`, by their names on heli/node_state.
std::vector<std::string> sim_nodes(const SimOptions& options) {
  const bool on_board = options.rig != Rig::sim;
  std::vector<std::string> nodes;
  if (options.rig == Rig::virtual_board) nodes.push_back("board");
  nodes.push_back(on_board ? "gateway" : "plant");
  if (!on_board || !options.onboard_mpc) nodes.insert(nodes.end(), {"estimator", "controller"});
  if ((!on_board || !options.onboard_mpc) && options.standby) nodes.push_back("standby");
  nodes.insert(nodes.end(), {"setpoints", "recorder"});
  return nodes;
}

std::string fault_problem(const SimOptions& options) {
  const std::vector<std::string> nodes = sim_nodes(options);
  for (const Fault& f : options.faults) {
    if (std::find(nodes.begin(), nodes.end(), f.node) != nodes.end()) continue;
    std::string names;
    for (const std::string& n : nodes) names += (names.empty() ? "" : ", ") + n;
    return "--fault " + f.text + ": there is no " + f.node + " in this run (its nodes: " + names + ")";
  }
  return "";
}

bool parse_fault(const std::string& text, Fault& fault, std::string& why) {
  const auto colon = text.find(':'), at = text.find('@');
  const std::string nodes = "plant, estimator, controller, standby, setpoints, recorder, gateway, board";
  if (colon == std::string::npos || at == std::string::npos || at < colon) {
    why = "--fault " + text + ": expected NODE:ACTION@T, e.g. controller:kill@5";
    return false;
  }
  fault.text = text;
  fault.node = text.substr(0, colon);
  const std::string action = text.substr(colon + 1, at - colon - 1), time = text.substr(at + 1);
  bool known = false;
  for (const char* n : kFaultNodes) known = known || fault.node == n;
  if (!known) {
    why = "--fault " + text + ": unknown node '" + fault.node + "' (one of " + nodes + ")";
    return false;
  }
  int a = -1;
  for (int i = 0; i < 4; ++i)
    if (action == kFaultActions[i]) a = i;
  if (a < 0) {
    why = "--fault " + text + ": unknown action '" + action + "' (one of kill, stop, cont, restart)";
    return false;
  }
  fault.action = FaultAction(a);
  char* end = nullptr;
  fault.at = std::strtod(time.c_str(), &end);
  if (time.empty() || *end != '\0' || !std::isfinite(fault.at) || fault.at < 0) {
    why = "--fault " + text + ": T = '" + time + "' must be a time >= 0 s of the flight";
    return false;
  }
  return true;
}

int run_sim(const SimOptions& options, const Config& config, const Scenario& scenario) {
  auto log = node_logger("sim");
  const std::string dir = options.record_dir.empty() ? default_run_dir() : options.record_dir;
  const std::string config_file = dir + "/config.yaml", scenario_file = dir + "/scenario.yaml";

  const std::vector<std::string> common = {"--config", config_file};
  auto with = [&](std::vector<std::string> head, std::vector<std::string> tail) {
    head.insert(head.end(), common.begin(), common.end());
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };
  const bool on_board = options.rig != Rig::sim;
  const bool host_loop = !on_board || !options.onboard_mpc;  // estimator and controller on the host
  const std::string duration = std::to_string(scenario.duration);
  std::string peers = host_loop ? "estimator,controller,setpoints,recorder" : "setpoints,recorder";
  if (host_loop && options.standby) peers += ",standby";
  // The recorder waits for a writer of each topic, the set-points' too (a secured recorder rejoins
  // until every handshake it needs is done).
  std::string topics = on_board ? (host_loop ? "measurement,state_estimate,actuator_command,controller_status,link_status"
                                             : "measurement,board_telemetry,link_status")
                                : "measurement,state_estimate,actuator_command,controller_status,plant_truth";
  topics += ",setpoint";
  std::vector<Child> children;
  if (!on_board) {
    children.push_back({"plant", with({"plant"}, {options.lockstep ? "--lockstep" : "--realtime", "--duration", duration, "--wait-for", peers}), 10, true});
  } else {
    const std::string port = options.rig == Rig::virtual_board ? dir + "/board.pty" : options.port;
    if (options.rig == Rig::virtual_board)
      children.push_back({"board", with({"board-sim"}, {"--link", port, "--speed", std::to_string(options.speed)}), 15, true});
    children.push_back({"gateway", with({"gateway"}, {"--port", port, "--baud", std::to_string(options.baud), "--mode",
                                                      options.onboard_mpc ? "onboard" : "host", "--duration", duration,
                                                      "--wait-for", peers}),
                        10, true});
  }
  if (host_loop) {
    // --stay: the launcher ends every node itself, once the recording is complete.
    // In lockstep their inputs are late on a busy machine, not lost (topics::kLockstepPatience).
    std::vector<std::string> loop = {"--stay", "--wait-for", "recorder"};
    if (!on_board && options.lockstep) loop.push_back("--lockstep");
    children.push_back({"estimator", with({"estimator"}, loop), 11});
    children.push_back({"controller", with({"controller", "--wait-setpoints"}, loop), 12});
    if (options.standby)
      children.push_back({"standby", with({"controller", "--wait-setpoints", "--standby"}, loop), sim_exit::standby_failed});
  }
  children.push_back({"setpoints", with({"scenario"}, {"--scenario", scenario_file}), 13});
  // --overwrite: the folder was checked before the launch (heli sim --overwrite replaces it).
  children.push_back({"recorder", with({"monitor"}, {"--record", dir, "--overwrite", "--until-finished", "--wait-for-topics", topics,
                                                     "--quiet", "--log-time", options.log_time}),
                      14});
  if (const std::string why = fault_problem(options); !why.empty()) {
    log->error("{}", why);
    return sim_exit::bad_input;
  }

  std::filesystem::create_directories(dir);
  std::ofstream(config_file) << describe_config(run_config(config, options));
  write_scenario(scenario_file, scenario);
  const NodeSpawner spawner(on_board || !options.lockstep, *log);  // on_wall_clock: a run with deadlines
  install_stop_handlers();
  const char* kind = on_board ? (options.rig == Rig::board ? "board" : "virtual-board") : options.lockstep ? "lockstep" : "real-time";
  log->info("{} run of {} s ({}), recording to {}", kind, scenario.duration,
            host_loop ? "MPC on the host" : "MPC on the board", dir);
  const double speed = options.rig == Rig::virtual_board ? options.speed : 1.0;
  DomainWatch watch(config.dds, on_board, !options.faults.empty(), config.mpc.Ts, speed);
  // Start-up (each node waits at most 30 s for its peers), the flight at its speed, the end.
  const double time_limit = 60.0 + scenario.duration / speed;
  const double started = wall_seconds();
  double deadline = started + time_limit;
  const StaleSegmentSweep sweep(config.dds.transport != DdsTransport::udp, *log);
  for (Child& c : children) spawner.start(c);

  Child& driver = *find(children, on_board ? "gateway" : "plant");
  std::vector<bool> injected(options.faults.size(), false);
  StallWatch turns(kSelfStall, wall_seconds());
  double judge_heartbeats_from = 0;
  Child* clean_exit = nullptr;  // the first node that exited 0 by itself, and when
  double clean_exit_at = 0;
  double next_memory_read = 0;
  while (!stop_requested()) {
    watch.poll();
    for (std::size_t i = 0; i < options.faults.size(); ++i) {
      const Fault& f = options.faults[i];
      if (injected[i] || !watch.flying() || watch.run_time() < f.at - 1e-9) continue;
      injected[i] = true;
      Child& target = *find(children, f.node);
      inject(f, target, watch, spawner, watch.run_time(), *log);
      if (f.action == FaultAction::restart && target.essential) deadline = wall_seconds() + time_limit;
    }
    Child* done = reap(children);
    if (succeeded(driver)) break;  // also when reaped together with another child
    if (done != nullptr && done->killed_by_fault && !done->essential) {
      log->warn("the {} is gone (killed by --fault): the run goes on without it", done->name);
      continue;
    }
    // Once the driver has finished the run, the others leave by themselves (the recorder when
    // the topics are quiet), maybe before the driver's process is gone: no failure, unless the
    // driver has not finished kCleanExitGrace after the first of them left.
    if (done != nullptr && succeeded(*done) && clean_exit == nullptr) {
      clean_exit = done;
      clean_exit_at = wall_seconds();
    }
    if (clean_exit != nullptr && !watch.reached(driver.name, NodeStateValue::finished) &&
        wall_seconds() - clean_exit_at > kCleanExitGrace)
      done = clean_exit;
    else if (done != nullptr && succeeded(*done))
      continue;
    if (done != nullptr && hand_over_to_standby(children, *done, watch)) {
      log->error("the {} (pid {}) {}: the standby controller flies on alone", done->name, done->pid,
                 describe_exit(done->status));
      continue;
    }
    if (done != nullptr) {
      const int code = done->failure_code;
      log->error("the {} (pid {}) {}{}: stopping the others", done->name, done->pid, describe_exit(done->status),
                 done->killed_by_fault ? " (by --fault; the flight cannot go on without it)" : "");
      stop(children, {}, kNodeStopGrace, *log);
      return code;
    }
    // While this launcher itself was not running (the whole machine stalled: two runs on one
    // machine once called a node frozen at the same instant), every lease ran out; heartbeats
    // are judged again one lease after it runs on, by when a live node has asserted its own.
    const double now = wall_seconds();
    if (turns.turn(now)) judge_heartbeats_from = now + topics::kHeartbeatLease;
    if (now >= next_memory_read) {
      for (Child& c : children) note_peak_memory(c);
      next_memory_read = now + kMemoryReadPeriod;
    }
    Child* frozen = nullptr;
    std::string stuck;
    for (Child& c : children) {
      if (c.exited || now < judge_heartbeats_from || !watch.frozen(c.name)) continue;
      if (const std::string why = main_thread_stuck(c, now); !why.empty()) {
        frozen = &c;
        stuck = why;
      }
    }
    if (frozen != nullptr) {
      const bool replaced = hand_over_to_standby(children, *frozen, watch);
      log->error("the {} (pid {}) is frozen: no heartbeat for {:.2f} s, and {}{}: {}", frozen->name, frozen->pid,
                 topics::kHeartbeatLease, stuck, frozen->stopped_by.empty() ? "" : " (stopped by --fault " + frozen->stopped_by + ")",
                 replaced ? "killed it; the standby controller flies on alone" : "stopping every node");
      if (replaced) continue;
      stop_after_freeze(children, *frozen, *log);
      return frozen->failure_code;
    }
    if (wall_seconds() > deadline) {
      log->error("the run did not end within {:.0f} s (flight at t = {:.2f} s): stopping every node", time_limit,
                 watch.run_time());
      stop(children, {}, kNodeStopGrace, *log);
      return sim_exit::timed_out;
    }
    watch.wait(0.005);
  }
  if (stop_requested()) {
    log->warn("interrupted: stopping every node");
    stop(children, {}, kNodeStopGrace, *log);
    return sim_exit::interrupted;
  }
  const double flown = wall_seconds() - started;
  // A node leaves once the recorder has acknowledged what it wrote (wait_acknowledged_at_exit):
  // with the writers gone, the recording is complete, and the recorder is stopped at once rather
  // than after its quiet time.
  stop(children, {"estimator", "controller", "standby", "setpoints", "board"}, kNodeStopGrace, *log);
  stop(children, {"recorder"}, kNodeStopGrace, *log);
  for (const Child& c : children) {
    if (succeeded(c) || c.killed_by_fault || c.replaced) continue;
    log->error("the {} {} while stopping", c.name, describe_exit(c.status));
    return c.failure_code;
  }
  std::printf("\nrun took %.2f s of wall time, start-up included (the plant's last log line gives the loop rate)\n", flown);
  std::printf("peak memory (VmHWM): %s\n", describe_peak_memory(children).c_str());
  const std::vector<RecordingGap> gaps = check_recording(dir, loop_topics(on_board, host_loop), watch.spans(), watch.latest().epoch);
  RunSummary summary;
  try {
    summary = summarize_run(dir, scenario, watch.failsafe().source == "plant" ? FailsafeReport{} : watch.failsafe());
    if (options.plot) write_report(dir);
    print_run_summary(std::cout, summary, dir);
    if (options.lockstep && summary.without_command > 0)
      log->warn("lockstep: {} samples had no command within the command timeout (a busy machine?): this flight is not "
                "the exact lockstep one, and another run will differ",
                summary.without_command);
  } catch (const std::exception& e) {
    log->error("no step table: {}", e.what());
  }
  for (const RecordingGap& g : gaps)
    log->error("the recording of heli/{} misses {} samples of the flight{}{}", g.topic, g.missing,
               g.missing ? ": " + g.missing_k : "", g.duplicates ? " and holds " + std::to_string(g.duplicates) + " twice" : "");
  if (summary.failsafe.samples > 0) {
    log->error("flown in failsafe: {}", describe(summary.failsafe));
    return sim_exit::failsafe;
  }
  return gaps.empty() ? sim_exit::ok : sim_exit::incomplete_recording;
}

}  // namespace heli
