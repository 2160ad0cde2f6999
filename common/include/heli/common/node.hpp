// What every heli node shares: its lifecycle on heli/node_state (starting -> ready -> running ->
// finished, or failsafe, each with the reason), the start-up handshake with its peers, logging,
// and a stop flag set by SIGINT/SIGTERM.
#pragma once

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "heli/common/dds.hpp"
#include "heli/common/freshness.hpp"

namespace heli {

// s heli sim gives a node between its SIGTERM and a SIGKILL.
constexpr double kNodeStopGrace = 5.0;
// s an exiting node waits for its peers to acknowledge its last state: a frozen peer costs at
// most this much at exit.
constexpr double kLastStateTimeout = 1.0;
// A node's stop: its writers' last samples acknowledged, its last state, its participant deleted
// (or its stack written), with 0.2 s left for the launcher to see the node gone.
static_assert(kExitAckTimeout + kLastStateTimeout + kTeardownPatience + kStackDumpWait + 0.2 <= kNodeStopGrace,
              "a node must stop within heli sim's grace");

// The names the nodes report their states under on heli/node_state, which --wait-for takes.
inline constexpr const char* kNodeNames[] = {"plant",   "estimator", "controller", "standby", "setpoints",
                                             "recorder", "monitor",  "bridge",     "gateway", "board"};

// SIGINT, SIGTERM and SIGHUP (unless ignored, as under nohup) set the flag that stop_requested()
// reads; nodes poll it between waits.
// Polling it also beats the node's heartbeat (beat_heartbeat(), from the main thread only): every
// node's main loop polls it, so its heartbeat stops exactly when that loop stops.
void install_stop_handlers();
bool stop_requested();

// A logger named after the node, on stderr ("[controller] ...").
std::shared_ptr<spdlog::logger> node_logger(const std::string& node);

double wall_seconds();  // monotonic

// A fresh, non-zero id for one start of a plant (or one arming of a board): the epoch of its
// samples (idl/heli.idl).
std::uint32_t new_epoch();

// The node's state on heli/node_state, and its heartbeat: that writer's MANUAL_BY_TOPIC
// liveliness (topics::kHeartbeatLease), asserted by beat() from the thread that created the
// lifecycle (the node's main thread), through stop_requested() and every wait.
class NodeLifecycle {
 public:
  NodeLifecycle(Participant& participant, std::string node, std::shared_ptr<spdlog::logger> log);
  ~NodeLifecycle();
  NodeLifecycle(const NodeLifecycle&) = delete;
  NodeLifecycle& operator=(const NodeLifecycle&) = delete;
  void set(topics::NodeStateValue state, const std::string& detail);
  topics::NodeStateValue state() const { return state_; }
  // Asserts the heartbeat if the last assertion is kHeartbeatPeriod old.
  void beat();

 private:
  std::string node_;
  std::shared_ptr<spdlog::logger> log_;
  Writer<msg::NodeState> writer_;
  topics::NodeStateValue state_ = topics::NodeStateValue::starting;
  double last_beat_ = 0;
};

// The nodes of an estimator's or controller's --wait-for that must be ready before it is: all but
// a recorder, which must receive its samples instead (PeerStates::all_reach_if_waited). A recorder
// is ready once it has a writer of every topic, so a secured node that waited for that would join
// again, for nothing, whenever another node's handshake with the recorder was slow.
std::vector<std::string> ready_before_producing(std::vector<std::string> wait_for);

// The latest state of every other node on the domain.
class PeerStates {
 public:
  explicit PeerStates(Participant& participant);
  void poll();
  // True once every named node has reported ready, running or failsafe (alive, waiting for input).
  bool all_ready(const std::vector<std::string>& nodes);
  // Those of `nodes` that are not, with what was last seen of each: "controller (starting),
  // setpoints (never seen)"; empty when all are ready.
  std::string not_ready(const std::vector<std::string>& nodes);
  // The same for a start-up error: "; --wait-for, not ready: controller (starting)", or "".
  std::string not_ready_note(const std::vector<std::string>& nodes);
  bool reached(const std::string& node, topics::NodeStateValue state);
  // True once `writer` has matched a reader of one of `consumers` (nodes seen on node_state): a
  // producer that waits for this before its first sample loses none of it to that consumer.
  template <class T>
  bool reaches_one_of(const Writer<T>& writer, std::initializer_list<std::string> consumers) {
    poll();
    for (const std::string& node : consumers) {
      auto found = participants_.find(node);
      if (found != participants_.end() && writer.reaches(found->second)) return true;
    }
    return false;
  }
  // True once each of `writers` has matched a reader of `consumer`.
  template <class... W>
  bool all_reach(const std::string& consumer, const W&... writers) {
    return (reaches_one_of(writers, {consumer}) && ...);
  }
  // The same, for a producer that waits for `waited` (--wait-for): only if `consumer` is one.
  template <class... W>
  bool all_reach_if_waited(const std::string& consumer, const std::vector<std::string>& waited, const W&... writers) {
    return std::find(waited.begin(), waited.end(), consumer) == waited.end() || all_reach(consumer, writers...);
  }
  // "plant: running (lockstep, ...)" for every node seen.
  std::vector<std::string> describe();
  // The node that drives the run (the plant, or the gateway for a board) has finished it.
  bool run_finished() {
    return reached("plant", topics::NodeStateValue::finished) || reached("gateway", topics::NodeStateValue::finished);
  }

 private:
  Reader<msg::NodeState> reader_;
  std::map<std::string, topics::NodeStateValue> states_;
  std::map<std::string, std::string> details_;
  std::map<std::string, eprosima::fastrtps::rtps::GuidPrefix_t> participants_;
};

// How long a loop node waits for its input before it counts as missing: `timeout`, or in
// lockstep at least topics::kLockstepPatience.
inline double input_timeout(double timeout, bool lockstep) {
  return lockstep ? std::max(timeout, topics::kLockstepPatience) : timeout;
}

// The deadline a loop writer offers (QosOptions::deadline): its consumer's `timeout` on the wall
// clock; none in lockstep, where samples come as fast as the nodes go, and a consumer waits
// input_timeout. Fast DDS 2.9 restarts a writer's deadline timer at each write, which wakes the
// participant's event thread: without it, lockstep flights went from 4 338-4 918 to 4 907-5 836
// samples/s (six interleaved pairs of the default flight).
inline double offered_deadline(double timeout, bool lockstep) { return lockstep ? 0 : timeout; }

// Waits (polling in short slices) until `ready()` holds, a stop is requested, or `timeout_s`
// passes; false on stop or timeout.
template <class Predicate>
bool wait_until(Predicate ready, double timeout_s) {
  const double deadline = wall_seconds() + timeout_s;
  while (!ready()) {
    if (stop_requested() || wall_seconds() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

// Fast DDS 2.9 never retries a DDS Security handshake that failed once (a fresh remote identity
// is the only thing that starts one again; 2.10+ retries): one pair of nodes in a secured run
// on a loaded machine then never matched. A secured node that is not ready after this long (or
// half its start-up timeout, if less) starts its join over, with a fresh participant (s).
constexpr double kSecuredJoinPatience = 10.0;

// Thrown by wait_to_join to have run_joining build the node again.
struct JoinAgain {};

// Builds and runs a node (`node()` does both); on a secured domain, builds it again each time
// its start-up wait starts the join over (wait_to_join).
int run_joining(const std::function<int()>& node);

// The start-up wait of a node or tool that run_joining builds: wait_until(ready, timeout_s), the
// timeout counted from the process's first start-up wait. On a secured domain, a join that is
// not complete after its patience, and not yet at its timeout, throws JoinAgain.
bool wait_to_join(const std::function<bool()>& ready, double timeout_s, bool secured, spdlog::logger& log);

// What every node owns: its logger, its DDS participant, its lifecycle on heli/node_state and
// its view of the other nodes' states.
struct NodeContext {
  NodeContext(const DdsSettings& settings, const std::string& node, fdds::DomainParticipantListener* listener = nullptr)
      : log(node_logger(node)), dds(settings, node, listener), lifecycle(dds, node, log), peers(dds),
        secured(!settings.security_dir.empty()) {
    log->info("DDS domain {} (--domain, or dds.domain of --config; built in 0)", settings.domain);
  }
  bool wait_to_join(const std::function<bool()>& ready, double timeout_s) {
    return heli::wait_to_join(ready, timeout_s, secured, *log);
  }
  std::shared_ptr<spdlog::logger> log;
  Participant dds;
  NodeLifecycle lifecycle;
  PeerStates peers;
  const bool secured;
};

// Admits one sample (epoch, k) of `stream`, the node's input of kind `what` ("measurement"):
// logs one it ignores (the first ten, then every thousandth); on a re-synchronisation the
// node's state reads "<doing> from <what> k=K of epoch E". Act on `next` and `resync`.
SampleStream::Verdict admit_sample(NodeContext& node, SampleStream& stream, const char* what, const char* doing,
                                   std::uint32_t epoch, std::uint32_t k);

// A running node whose input went silent for longer than `timeout` (wall seconds since
// `last_input`) leaves running. If the run is over it is finished and true is returned (the node
// exits), or, with `stay`, ready again (it serves the next plant, a restarted one say); else it
// is in failsafe with the reason "no <input> for N ms: <consequence>".
bool watch_input_silence(NodeLifecycle& lifecycle, PeerStates& peers, double last_input, double timeout,
                         const std::string& input, const std::string& consequence, bool stay);

}  // namespace heli
