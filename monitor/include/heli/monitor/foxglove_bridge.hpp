// `heli bridge`: a Foxglove WebSocket server (subprotocol foxglove.websocket.v1) that advertises
// one channel per heli topic (message encoding "cdr", schema encoding "omgidl", the schema being
// idl/heli.idl) and forwards every sample a client subscribed to, so Foxglove plots any field
// live. Bound to 127.0.0.1:8765 unless told otherwise.
//
// Threads: the WebSocket server runs on its own thread (every connection handler and every send
// happens there); the DDS side takes the samples, serializes them and hands them over through a
// bounded queue. Nothing on the DDS side ever waits for a client: when the hand-over queue is
// full, or a client's send buffer is above `client_buffer_limit`, the message is dropped for
// that client (or all) and counted.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "heli/config/config.hpp"

namespace heli {

struct BridgeOptions {
  std::string bind = "127.0.0.1";  // address to listen on ("localhost" = 127.0.0.1, "0.0.0.0" = all)
  int port = 8765;                 // 0: any free port (see FoxgloveBridge::port)
  std::size_t client_buffer_limit = 4u << 20;  // bytes queued for one client before it drops
  std::size_t queue_limit = 4096;               // messages waiting for the server thread
  // Origins (as a browser sends them, "https://app.foxglove.dev") admitted besides the local
  // ones; "*" admits any. See origin_allowed.
  std::vector<std::string> allowed_origins;
};

// Whether a WebSocket handshake with this Origin header is admitted: none (not a browser),
// "file://", http(s) from localhost, 127.x.x.x or [::1] (any port), or one of `allowed`. Any other
// page a browser on this host opens could otherwise read the rig's data (cross-site WebSocket).
bool origin_allowed(const std::string& origin, const std::vector<std::string>& allowed);

struct BridgeStats {
  std::uint64_t received = 0;      // samples taken from DDS
  std::uint64_t sent = 0;          // messages sent to clients (one per client and sample)
  std::uint64_t dropped_slow = 0;  // not sent because a client's send buffer was full
  std::uint64_t dropped_queue = 0; // not handed over because the server thread was behind
  int clients = 0;                 // connected now
};

// The bridge as an object (tests, embedding): the constructor joins the DDS domain and starts
// listening (std::runtime_error naming the address when it cannot, e.g. the port is in use),
// the server thread runs until stop() or destruction.
class FoxgloveBridge {
 public:
  FoxgloveBridge(const Config& config, const BridgeOptions& options);
  ~FoxgloveBridge();
  FoxgloveBridge(const FoxgloveBridge&) = delete;
  FoxgloveBridge& operator=(const FoxgloveBridge&) = delete;

  int port() const;  // the port actually bound
  // Takes every pending sample and hands it to the server thread; returns how many. Never blocks
  // on a client.
  int poll();
  // Waits up to `timeout_s` for data on any topic, then polls.
  int wait_and_poll(double timeout_s);
  BridgeStats stats() const;
  // Closes every connection (going away), stops the server thread. Idempotent.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Runs the bridge until SIGINT/SIGTERM (install_stop_handlers first). Returns 0.
int run_foxglove_bridge(const Config& config, const BridgeOptions& options);

}  // namespace heli
