#include "heli/monitor/foxglove_bridge.hpp"

// websocketpp on standalone asio (ASIO_STANDALONE is set by the target).
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <functional>
#include <future>
#include <map>
#include <thread>
#include <vector>

#include "heli/common/node.hpp"
#include "heli/monitor/cdr.hpp"

#include <spdlog/sinks/stdout_sinks.h>

namespace heli {
namespace {

using WsServer = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;
using json = nlohmann::json;
using topics::NodeStateValue;

constexpr const char* kSubprotocol = "foxglove.websocket.v1";
constexpr std::uint8_t kOpMessageData = 0x01;

std::uint64_t now_ns() {
  return std::uint64_t(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
}

// One serialized sample on its way to the server thread.
struct Outgoing {
  std::uint32_t channel;
  std::uint64_t receive_ns;
  std::vector<std::uint8_t> cdr;
};

// The part of a bridged topic that does not depend on its type.
class Topic {
 public:
  virtual ~Topic() = default;
  virtual const char* name() const = 0;
  virtual std::string schema_name() const = 0;
  // A schedule topic (set-points: durable, a few entries): a client that subscribes later still
  // gets every sample, as a DDS reader of it would.
  virtual bool latched() const = 0;
  // Takes every pending sample, serialized, into `sink`; returns how many.
  virtual int poll(const std::function<void(std::vector<std::uint8_t>&&)>& sink) = 0;
};

template <class T>
class TypedTopic : public Topic {
 public:
  TypedTopic(Participant& dds, Waiter& waiter) : reader_(dds.reader<T>(ReaderHistory::all)) { reader_.notify(waiter); }
  const char* name() const override { return topics::Traits<T>::name; }
  std::string schema_name() const override { return type_name<T>(); }
  bool latched() const override { return topics::Traits<T>::qos == topics::QosClass::schedule; }
  int poll(const std::function<void(std::vector<std::uint8_t>&&)>& sink) override {
    int n = 0;
    while (reader_.take(sample_)) {
      std::vector<std::uint8_t> bytes;
      if (!cdr_bytes(sample_, bytes)) continue;
      sink(std::move(bytes));
      ++n;
    }
    return n;
  }

 private:
  Reader<T> reader_;
  T sample_;
};

constexpr std::size_t kLatchedDepth = 256;  // samples kept of a latched topic

struct Client {
  std::string remote;
  std::map<std::uint32_t, std::uint32_t> subscriptions;  // subscription id -> channel id
  std::uint64_t dropped = 0;
};

// node_logger()'s loggers are single-threaded; the bridge logs from two threads.
std::shared_ptr<spdlog::logger> bridge_logger() {
  if (auto log = spdlog::get("bridge")) return log;
  auto log = spdlog::stderr_logger_mt("bridge");
  log->set_pattern("[%H:%M:%S.%e] [bridge] %^%l%$: %v");
  return log;
}

}  // namespace

bool origin_allowed(const std::string& origin, const std::vector<std::string>& allowed) {
  // No Origin: not a browser (a browser always sends one), so no page can be behind it.
  if (origin.empty()) return true;
  for (const std::string& a : allowed)
    if (a == "*" || a == origin) return true;
  if (origin == "file://") return true;  // a local page or Foxglove's desktop app
  // scheme://host[:port] with host localhost, 127.x.x.x or [::1]: a page served by this host.
  const std::size_t scheme_end = origin.find("://");
  if (scheme_end == std::string::npos) return false;
  const std::string scheme = origin.substr(0, scheme_end);
  if (scheme != "http" && scheme != "https") return false;
  std::string host = origin.substr(scheme_end + 3);
  if (host.rfind("[::1]", 0) == 0) host = host.substr(5);
  else {
    const std::size_t colon = host.find(':');
    const std::string name = host.substr(0, colon);
    if (name != "localhost" && name.rfind("127.", 0) != 0) return false;
    if (name.rfind("127.", 0) == 0 && name.find_first_not_of("0123456789.") != std::string::npos) return false;
    host = colon == std::string::npos ? "" : host.substr(colon);
  }
  // What may follow the host: nothing, or ":PORT".
  return host.empty() || (host[0] == ':' && host.size() > 1 && host.find_first_not_of("0123456789", 1) == std::string::npos);
}

struct FoxgloveBridge::Impl {
  Impl(const Config& config, const BridgeOptions& opts)
      : options(opts),
        log(bridge_logger()),
        dds(config.dds, "bridge"),
        lifecycle(dds, "bridge", log) {
    topics::for_each_data_topic([&](auto topic) {
      topics.push_back(std::make_unique<TypedTopic<typename decltype(topic)::type>>(dds, waiter));
    });
    build_announcements(config);
    listen();
    thread = std::thread([this] {
      try {
        server.run();
      } catch (const std::exception& e) {
        log->error("websocket server stopped: {}", e.what());
      }
      done.set_value();
    });
    lifecycle.set(NodeStateValue::ready, "serving ws://" + options.bind + ":" + std::to_string(bound_port));
  }

  ~Impl() { stop(); }

  void build_announcements(const Config& config) {
    server_info = json{{"op", "serverInfo"},
                       {"name", "heli bridge"},
                       {"capabilities", json::array()},
                       {"supportedEncodings", json::array()},
                       {"metadata", {{"dds_domain", std::to_string(config.dds.domain)}}},
                       {"sessionId", std::to_string(now_ns())}}
                      .dump();
    json channels = json::array();
    for (std::size_t i = 0; i < topics.size(); ++i)
      channels.push_back({{"id", i + 1},
                          {"topic", topics[i]->name()},
                          {"encoding", "cdr"},
                          {"schemaName", topics[i]->schema_name()},
                          {"schema", heli_idl_text()},
                          {"schemaEncoding", "omgidl"}});
    advertise = json{{"op", "advertise"}, {"channels", channels}}.dump();
  }

  void listen() {
    server.clear_access_channels(websocketpp::log::alevel::all);
    server.clear_error_channels(websocketpp::log::elevel::all);
    server.set_error_channels(websocketpp::log::elevel::fatal);  // rerror includes the accept cancelled by a stop
    server.get_elog().set_ostream(&std::cerr);
    server.init_asio();
    server.set_reuse_addr(true);  // a restart right after a stop binds despite TIME_WAIT
    server.set_max_message_size(1u << 20);
    server.set_validate_handler([this](Hdl h) { return validate(h); });
    server.set_open_handler([this](Hdl h) { on_open(h); });
    server.set_close_handler([this](Hdl h) { on_close(h); });
    server.set_message_handler([this](Hdl h, WsServer::message_ptr m) { on_message(h, m); });

    const std::string where = options.bind + ":" + std::to_string(options.port);
    asio::error_code ec;
    const std::string host = options.bind == "localhost" ? "127.0.0.1" : options.bind;
    const asio::ip::address address = asio::ip::make_address(host, ec);
    if (ec) throw std::runtime_error("bridge: bad bind address '" + options.bind + "': " + ec.message());
    if (options.port < 0 || options.port > 65535)
      throw std::runtime_error("bridge: bad port " + std::to_string(options.port));
    server.listen(asio::ip::tcp::endpoint(address, std::uint16_t(options.port)), ec);
    if (ec) {
      std::string hint;
      if (ec.value() == EADDRINUSE)
        hint = " (another program, perhaps another heli bridge, listens there: stop it or choose --port)";
      else if (ec.value() == EADDRNOTAVAIL)
        hint = " (not an address of this host)";
      else if (ec.value() == EACCES)
        hint = " (ports below 1024 need privileges)";
      throw std::runtime_error("bridge: cannot listen on " + where + ": " + ec.message() + hint);
    }
    const auto local = server.get_local_endpoint(ec);
    bound_port = ec ? options.port : local.port();
    server.start_accept(ec);
    if (ec) throw std::runtime_error("bridge: cannot accept on " + where + ": " + ec.message());
  }

  // ---- server thread -------------------------------------------------------------------------

  bool validate(Hdl h) {
    WsServer::connection_ptr con = server.get_con_from_hdl(h);
    const std::string origin = con->get_request_header("Origin");
    if (!origin_allowed(origin, options.allowed_origins)) {
      log->warn("refused {}: Origin '{}' is not local (heli bridge --allow-origin {} admits it)",
                con->get_remote_endpoint(), origin, origin);
      con->set_status(websocketpp::http::status_code::forbidden);
      return false;
    }
    for (const std::string& p : con->get_requested_subprotocols())
      if (p == kSubprotocol) {
        con->select_subprotocol(kSubprotocol);
        return true;
      }
    log->warn("refused {}: it did not offer the subprotocol {}", con->get_remote_endpoint(), kSubprotocol);
    return false;
  }

  void on_open(Hdl h) {
    Client c;
    c.remote = server.get_con_from_hdl(h)->get_remote_endpoint();
    log->info("client {} connected", c.remote);
    clients.emplace(h, std::move(c));
    client_count = int(clients.size());
    send_text(h, server_info);
    send_text(h, advertise);
  }

  void on_close(Hdl h) {
    auto it = clients.find(h);
    if (it == clients.end()) return;
    log->info("client {} disconnected{}", it->second.remote,
              it->second.dropped ? " (" + std::to_string(it->second.dropped) + " messages dropped: too slow)" : "");
    clients.erase(it);
    client_count = int(clients.size());
  }

  void send_text(Hdl h, const std::string& text) {
    websocketpp::lib::error_code ec;
    server.send(h, text, websocketpp::frame::opcode::text, ec);
  }

  void send_status(Hdl h, int level, const std::string& message) {
    send_text(h, json{{"op", "status"}, {"level", level}, {"message", message}}.dump());
  }

  void on_message(Hdl h, WsServer::message_ptr m) {
    auto it = clients.find(h);
    if (it == clients.end()) return;
    Client& client = it->second;
    if (m->get_opcode() != websocketpp::frame::opcode::text) {
      send_status(h, 2, "this server accepts no binary messages (no clientPublish, no services)");
      return;
    }
    try {
      const json request = json::parse(m->get_payload());
      const std::string op = request.at("op").get<std::string>();
      if (op == "subscribe") {
        for (const json& s : request.at("subscriptions")) {
          const auto id = s.at("id").get<std::uint32_t>();
          const auto channel = s.at("channelId").get<std::uint32_t>();
          if (channel < 1 || channel > topics.size())
            send_status(h, 1, "no channel " + std::to_string(channel));
          else if (client.subscriptions.count(id))
            send_status(h, 1, "subscription id " + std::to_string(id) + " is in use");
          else {
            client.subscriptions[id] = channel;
            for (const auto& out : latched_history[channel]) send_data(h, client, id, *out);
          }
        }
      } else if (op == "unsubscribe") {
        for (const json& id : request.at("subscriptionIds")) client.subscriptions.erase(id.get<std::uint32_t>());
      } else {
        send_status(h, 1, "unsupported op '" + op + "'");
      }
    } catch (const json::exception& e) {
      send_status(h, 2, std::string("bad request: ") + e.what());
    }
  }

  // Message Data: opcode, u32 subscription id, u64 receive time (ns), the CDR bytes; little endian.
  void send_data(Hdl hdl, Client& client, std::uint32_t id, const Outgoing& out) {
    websocketpp::lib::error_code ec;
    WsServer::connection_ptr con = server.get_con_from_hdl(hdl, ec);
    if (ec) return;
    if (con->get_buffered_amount() > options.client_buffer_limit) {
      if (client.dropped++ == 0) log->warn("client {} is too slow: dropping messages for it", client.remote);
      ++dropped_slow;
      return;
    }
    frame.resize(1 + 4 + 8 + out.cdr.size());
    frame[0] = kOpMessageData;
    for (int b = 0; b < 4; ++b) frame[1 + b] = std::uint8_t(id >> (8 * b));
    for (int b = 0; b < 8; ++b) frame[5 + b] = std::uint8_t(out.receive_ns >> (8 * b));
    std::memcpy(frame.data() + 13, out.cdr.data(), out.cdr.size());
    if (!con->send(frame.data(), frame.size(), websocketpp::frame::opcode::binary)) ++sent;
  }

  void deliver(const std::shared_ptr<const Outgoing>& out) {
    if (topics[out->channel - 1]->latched()) {
      auto& history = latched_history[out->channel];
      if (history.size() == kLatchedDepth) history.erase(history.begin());
      history.push_back(out);
    }
    for (auto& [hdl, client] : clients)
      for (const auto& [id, channel] : client.subscriptions)
        if (channel == out->channel) send_data(hdl, client, id, *out);
  }

  // ---- DDS side (the caller's thread) --------------------------------------------------------

  int poll() {
    int n = 0;
    for (std::size_t i = 0; i < topics.size(); ++i) {
      const auto channel = std::uint32_t(i + 1);
      n += topics[i]->poll([&](std::vector<std::uint8_t>&& bytes) { hand_over(channel, std::move(bytes)); });
    }
    received += std::uint64_t(n);
    return n;
  }

  // Posting only queues the message for the server thread; a full queue drops it.
  void hand_over(std::uint32_t channel, std::vector<std::uint8_t>&& bytes) {
    if (stopped || (client_count == 0 && !topics[channel - 1]->latched())) return;
    if (pending >= options.queue_limit) {
      ++dropped_queue;
      return;
    }
    ++pending;
    std::shared_ptr<const Outgoing> out = std::make_shared<Outgoing>(Outgoing{channel, now_ns(), std::move(bytes)});
    asio::post(server.get_io_service(), [this, out] {
      --pending;
      deliver(out);
    });
  }

  void stop() {
    if (stopped.exchange(true)) return;
    asio::post(server.get_io_service(), [this] {
      websocketpp::lib::error_code ec;
      server.stop_listening(ec);
      for (auto& entry : clients) server.close(entry.first, websocketpp::close::status::going_away, "bridge stopping", ec);
    });
    // The server thread ends once every close handshake is done; a client that does not answer
    // is not waited for long.
    if (done_future.wait_for(std::chrono::seconds(2)) != std::future_status::ready) server.stop();
    if (thread.joinable()) thread.join();
    lifecycle.set(NodeStateValue::finished, summary());
  }

  std::string summary() const {
    return "samples " + std::to_string(received) + ", sent " + std::to_string(sent) + ", dropped " +
           std::to_string(dropped_slow) + " (slow client) + " + std::to_string(dropped_queue) + " (queue)";
  }

  BridgeOptions options;
  std::shared_ptr<spdlog::logger> log;
  Waiter waiter;  // before the participant, whose readers notify it until it is deleted
  Participant dds;
  NodeLifecycle lifecycle;
  std::vector<std::unique_ptr<Topic>> topics;
  std::string server_info, advertise;
  WsServer server;
  // Server thread only:
  std::map<Hdl, Client, std::owner_less<Hdl>> clients;
  std::map<std::uint32_t, std::vector<std::shared_ptr<const Outgoing>>> latched_history;  // by channel
  std::vector<std::uint8_t> frame;  // reused
  std::atomic<int> client_count{0};
  std::atomic<std::size_t> pending{0};
  std::atomic<std::uint64_t> received{0}, sent{0}, dropped_slow{0}, dropped_queue{0};
  std::atomic<bool> stopped{false};
  int bound_port = 0;
  std::promise<void> done;
  std::future<void> done_future = done.get_future();
  std::thread thread;
};

FoxgloveBridge::FoxgloveBridge(const Config& config, const BridgeOptions& options)
    : impl_(std::make_unique<Impl>(config, options)) {}
FoxgloveBridge::~FoxgloveBridge() = default;

int FoxgloveBridge::port() const { return impl_->bound_port; }
int FoxgloveBridge::poll() { return impl_->poll(); }
int FoxgloveBridge::wait_and_poll(double timeout_s) {
  impl_->waiter.wait(timeout_s);
  return impl_->poll();
}
BridgeStats FoxgloveBridge::stats() const {
  BridgeStats s;
  s.received = impl_->received;
  s.sent = impl_->sent;
  s.dropped_slow = impl_->dropped_slow;
  s.dropped_queue = impl_->dropped_queue;
  s.clients = impl_->client_count;
  return s;
}
void FoxgloveBridge::stop() { impl_->stop(); }

int run_foxglove_bridge(const Config& config, const BridgeOptions& options) {
  FoxgloveBridge bridge(config, options);
  auto log = bridge_logger();
  log->info("Foxglove WebSocket server on ws://{}:{} (domain {}); in Foxglove: Open connection -> "
            "Foxglove WebSocket",
            options.bind, bridge.port(), config.dds.domain);
  while (!stop_requested()) bridge.wait_and_poll(0.1);
  bridge.stop();
  const BridgeStats s = bridge.stats();
  log->info("stopped: {} samples, {} messages sent, {} dropped for slow clients, {} dropped in the queue",
            s.received, s.sent, s.dropped_slow, s.dropped_queue);
  return 0;
}

}  // namespace heli
