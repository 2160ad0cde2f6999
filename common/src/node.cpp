#include "heli/common/node.hpp"

#include <spdlog/sinks/stdout_sinks.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <random>
#include <mutex>

namespace heli {
namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// The node whose heartbeat this process beats, and the thread that beats it (its main thread).
std::mutex g_heartbeat_mutex;
NodeLifecycle* g_heartbeat = nullptr;
std::thread::id g_heartbeat_thread;

// The process's node is built by run_joining, which builds it again on JoinAgain; the time of
// its first start-up wait (0: none yet), from which its start-up timeout runs.
bool g_joining = false;
double g_first_join = 0;
}  // namespace

void beat_heartbeat() {
  std::lock_guard<std::mutex> lock(g_heartbeat_mutex);
  if (g_heartbeat != nullptr && std::this_thread::get_id() == g_heartbeat_thread) g_heartbeat->beat();
}

void install_stop_handlers() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  // A closed terminal stops a node as Ctrl-C does (a gateway disarms its board; by default the
  // hangup killed it on the spot), except under nohup, which ignores SIGHUP for it.
  if (std::signal(SIGHUP, on_signal) == SIG_IGN) std::signal(SIGHUP, SIG_IGN);
}
bool stop_requested() {
  beat_heartbeat();
  return g_stop;
}

std::shared_ptr<spdlog::logger> node_logger(const std::string& node) {
  auto log = spdlog::get(node);
  if (log) return log;
  log = spdlog::stderr_logger_st(node);
  log->set_pattern("[%H:%M:%S.%e] [" + node + "] %^%l%$: %v");
  return log;
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::uint32_t new_epoch() {
  std::random_device entropy;
  std::uint32_t epoch = 0;
  while (epoch == 0) epoch = entropy();
  return epoch;
}

NodeLifecycle::NodeLifecycle(Participant& participant, std::string node,
                             std::shared_ptr<spdlog::logger> log)
    : node_(std::move(node)),
      log_(std::move(log)),
      writer_(participant.writer<msg::NodeState>({0, topics::kHeartbeatLease})) {
  set(topics::NodeStateValue::starting, "waiting for peers");
  std::lock_guard<std::mutex> lock(g_heartbeat_mutex);
  g_heartbeat = this;
  g_heartbeat_thread = std::this_thread::get_id();
}

NodeLifecycle::~NodeLifecycle() {
  // The last state (finished, say) must reach the peers before the writer goes: a peer that
  // missed the plant's "finished" would never learn that the run is over.
  writer_.wait_acknowledged(kLastStateTimeout);
  std::lock_guard<std::mutex> lock(g_heartbeat_mutex);
  if (g_heartbeat == this) g_heartbeat = nullptr;
}

void NodeLifecycle::beat() {
  const double now = wall_seconds();
  if (now - last_beat_ < topics::kHeartbeatPeriod) return;
  last_beat_ = now;
  writer_.assert_liveliness();
}

void NodeLifecycle::set(topics::NodeStateValue state, const std::string& detail) {
  static const char* const names[] = {"starting", "ready", "running", "failsafe", "finished"};
  state_ = state;
  msg::NodeState s;
  s.node(node_);
  s.state(static_cast<std::uint8_t>(state));
  s.detail(detail.substr(0, 128));
  writer_.write(s);
  const auto level = state == topics::NodeStateValue::failsafe ? spdlog::level::warn : spdlog::level::info;
  log_->log(level, "{}: {}", names[static_cast<int>(state)], detail);
}

PeerStates::PeerStates(Participant& participant)
    : reader_(participant.reader<msg::NodeState>(ReaderHistory::latest)) {}

void PeerStates::poll() {
  msg::NodeState s;
  fdds::SampleInfo info;
  while (reader_.take(s, info)) {
    const std::string node = s.node().to_string();
    states_[node] = static_cast<topics::NodeStateValue>(s.state());
    details_[node] = s.detail().to_string();
    participants_[node] = eprosima::fastrtps::rtps::iHandle2GUID(info.publication_handle).guidPrefix;
  }
}

namespace {
const char* state_name(topics::NodeStateValue state) {
  static const char* const names[] = {"starting", "ready", "running", "failsafe", "finished"};
  return names[int(state) < 5 ? int(state) : 0];
}
}  // namespace

std::vector<std::string> PeerStates::describe() {
  poll();
  std::vector<std::string> out;
  for (const auto& [node, state] : states_) out.push_back(node + ": " + state_name(state) + " (" + details_[node] + ")");
  return out;
}

std::string PeerStates::not_ready(const std::vector<std::string>& nodes) {
  poll();
  std::string out;
  for (const std::string& n : nodes) {
    auto it = states_.find(n);
    // A node in failsafe is alive and waiting for its input (a restarted plant's, say).
    if (it != states_.end() && it->second != topics::NodeStateValue::starting &&
        it->second != topics::NodeStateValue::finished)
      continue;
    out += (out.empty() ? "" : ", ") + n + (it == states_.end() ? " (never seen)" : std::string(" (") + state_name(it->second) + ")");
  }
  return out;
}

bool PeerStates::all_ready(const std::vector<std::string>& nodes) { return not_ready(nodes).empty(); }

std::vector<std::string> ready_before_producing(std::vector<std::string> wait_for) {
  wait_for.erase(std::remove(wait_for.begin(), wait_for.end(), "recorder"), wait_for.end());
  return wait_for;
}

std::string PeerStates::not_ready_note(const std::vector<std::string>& nodes) {
  const std::string missing = not_ready(nodes);
  return missing.empty() ? "" : "; --wait-for, not ready: " + missing;
}

bool PeerStates::reached(const std::string& node, topics::NodeStateValue state) {
  poll();
  auto it = states_.find(node);
  return it != states_.end() && it->second == state;
}

int run_joining(const std::function<int()>& node) {
  g_joining = true;
  for (;;) {
    try {
      return node();
    } catch (const JoinAgain&) {
      // The node, its participant with it, is gone: the next one is a new identity to every peer.
    }
  }
}

bool wait_to_join(const std::function<bool()>& ready, double timeout_s, bool secured, spdlog::logger& log) {
  const double now = wall_seconds();
  if (g_first_join == 0) g_first_join = now;
  const double left = g_first_join + timeout_s - now, patience = std::min(kSecuredJoinPatience, timeout_s / 2);
  const bool retry = g_joining && secured && left > patience;
  if (wait_until(ready, retry ? patience : left)) return true;
  if (!retry || stop_requested()) return false;
  log.warn("not ready after {:g} s: joining again, with a fresh participant (Fast DDS 2.9 never retries a secured "
           "handshake that failed)", patience);
  throw JoinAgain{};
}

SampleStream::Verdict admit_sample(NodeContext& node, SampleStream& stream, const char* what, const char* doing,
                                   std::uint32_t epoch, std::uint32_t k) {
  const SampleStream::Verdict v = stream.admit(epoch, k, wall_seconds());
  if (v == SampleStream::Verdict::resync)
    node.lifecycle.set(topics::NodeStateValue::running, std::string(doing) + " from " + what + " k=" + std::to_string(k) +
                                                            " of epoch " + std::to_string(epoch));
  else if (v != SampleStream::Verdict::next && (stream.rejected() <= 10 || stream.rejected() % 1000 == 0))
    node.log->error("ignored {} k={} epoch {}: {} ({} ignored so far)", what, k, epoch, to_string(v), stream.rejected());
  return v;
}

bool watch_input_silence(NodeLifecycle& lifecycle, PeerStates& peers, double last_input, double timeout,
                         const std::string& input, const std::string& consequence, bool stay) {
  // From failsafe too: an input that paused (a starved plant) and then ended with the run.
  peers.poll();  // every call, so no state waits in the reader until a later one replaces it
  const topics::NodeStateValue state = lifecycle.state();
  if (state != topics::NodeStateValue::running && state != topics::NodeStateValue::failsafe) return false;
  const double silence = wall_seconds() - last_input;
  if (silence <= timeout) return false;
  if (!peers.run_finished()) {
    if (state == topics::NodeStateValue::failsafe) return false;
    lifecycle.set(topics::NodeStateValue::failsafe,
                  "no " + input + " for " + std::to_string(int(silence * 1000)) + " ms: " + consequence);
    return false;
  }
  if (stay) {
    lifecycle.set(topics::NodeStateValue::ready, "the run is over: waiting for a plant (--stay)");
    return false;
  }
  lifecycle.set(topics::NodeStateValue::finished, "the run is over: exiting (--stay would wait for the next plant)");
  return true;
}

}  // namespace heli
