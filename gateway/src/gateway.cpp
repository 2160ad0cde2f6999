#include "heli/gateway/gateway.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>

#include "heli/common/freshness.hpp"
#include "heli/common/node.hpp"
#include "heli/common/realtime.hpp"
#include "heli/controller/setpoint_intake.hpp"
#include "heli/gateway/command_due.hpp"
#include "heli/protocol/link_rate.hpp"

namespace heli {
namespace {

using topics::NodeStateValue;

// A turn of the gateway's loop takes 2 ms at most when the machine runs it; a longer gap is a
// stall of the gateway itself (s).
constexpr double kSelfStall = 0.05;

class Gateway {
 public:
  Gateway(const Config& config, const GatewayOptions& options)
      : config_(config),
        options_(options),
        node_(config.dds, "gateway"),
        measurement_writer_(node_.dds.writer<msg::Measurement>({config.estimate_timeout})),
        telemetry_writer_(node_.dds.writer<msg::BoardTelemetry>()),
        link_writer_(node_.dds.writer<msg::LinkStatus>()),
        command_reader_(node_.dds.reader<msg::ActuatorCommand>(ReaderHistory::latest)),
        setpoint_reader_(node_.dds.any_durability_reader<msg::SetPoint>(ReaderHistory::all)),
        arm_reader_(node_.dds.reader<msg::ArmRequest>(ReaderHistory::all)),
        arm_reply_writer_(node_.dds.writer<msg::ArmReply>()) {
    publish_latency_.reserve(1 << 16);
    if (options.mode == proto::Mode::onboard_mpc) ack_writer_.emplace(node_.dds.writer<msg::SetpointAck>());
  }

  ~Gateway() { disconnect(); }

  int run() {
    const bool host = options_.mode == proto::Mode::host_control;
    std::string nodes;
    for (const std::string& n : options_.wait_for) nodes += (nodes.empty() ? "" : ",") + n;
    node_.log->info("waiting up to {:g} s for {} and the nodes {} (--wait-for) before arming the board",
                    options_.startup_timeout, options_.port, nodes.empty() ? "(none)" : nodes);
    const bool ok = node_.wait_to_join(
        [&] {
          service_serial(0.0);
          return fd_ >= 0 && measurement_writer_.matched() > 0 && (!host || command_reader_.matched() > 0) &&
                 node_.peers.all_ready(options_.wait_for) &&
                 node_.peers.all_reach_if_waited("estimator", options_.wait_for, measurement_writer_) && recorded();
        },
        options_.startup_timeout);
    if (!ok) {
      if (stop_requested()) return 0;
      const std::string waiting = node_.peers.not_ready(options_.wait_for);
      node_.log->error("not ready within {} s: serial {} ({}), measurement readers {} (the estimator's among them: {}), "
                       "command writers {}, nodes waited for (--wait-for {}) not ready: {}{}",
                       options_.startup_timeout, options_.port, fd_ >= 0 ? "open" : "not open", measurement_writer_.matched(),
                       node_.peers.all_reach_if_waited("estimator", options_.wait_for, measurement_writer_) ? "yes" : "no",
                       command_reader_.matched(), nodes, waiting.empty() ? "none" : waiting,
                       recorded() ? "" : "; the recorder does not read its measurements, telemetry and link status yet");
      return 1;
    }
    arm();
    double last_heartbeat = 0, last_link_status = 0;
    StallWatch turns(kSelfStall, wall_seconds());
    while (!stop_requested() && !finished()) {
      service_serial(0.002);
      if (const double now = wall_seconds(); turns.turn(now)) command_due_.resumed(now);
      handle_arm_requests();
      if (host) forward_commands();
      else forward_setpoints();
      const double now = wall_seconds();
      if (now - last_heartbeat >= 0.05) {
        send_simple(proto::MsgId::heartbeat);
        last_heartbeat = now;
      }
      if (host && armed_ && command_due_.waited(now) > config_.command_timeout) {
        node_.log->warn("no command from the controller for measurement k={} in {} ms: disarming the board",
                        command_due_.oldest(), int(command_due_.waited(now) * 1000));
        send_simple(proto::MsgId::disarm);
        armed_ = false;
        node_.lifecycle.set(NodeStateValue::failsafe, "controller silent: board disarmed");
      }
      if (now - last_link_status >= 1.0) {
        publish_link_status();
        last_link_status = now;
      }
    }
    send_simple(proto::MsgId::disarm);
    publish_link_status();
    wait_acknowledged_at_exit(measurement_writer_, telemetry_writer_, link_writer_);
    node_.lifecycle.set(NodeStateValue::finished, "board disarmed; frames ok " + std::to_string(decoder_.counters().frames_ok) +
                                                 ", bad " + std::to_string(decoder_.counters().bad()) + "; " +
                                                 std::to_string(diagnostics_.plan_samples) +
                                                 " samples flown on a command's plan; " + latency_summary());
    return 0;
  }

 private:
  // A recorder it waits for receives every sample (the plant's recorded() says why).
  bool recorded() {
    return node_.peers.all_reach_if_waited("recorder", options_.wait_for, measurement_writer_, telemetry_writer_, link_writer_);
  }

  // Frame in (read from the device) to measurement published on DDS.
  std::string latency_summary() {
    if (publish_latency_.empty()) return "no measurement published";
    std::sort(publish_latency_.begin(), publish_latency_.end());
    const auto at = [&](double q) { return publish_latency_[std::size_t(q * (publish_latency_.size() - 1))] * 1e6; };
    char text[96];
    std::snprintf(text, sizeof text, "frame in -> DDS publish median %.0f us, p99 %.0f us", at(0.5), at(0.99));
    return text;
  }

  bool finished() const {
    return options_.duration > 0 && armed_at_k_ >= 0 && (last_k_ - armed_at_k_) * config_.mpc.Ts >= options_.duration - 1e-9;
  }

  // The first arming starts the run's clock (k = 0 at the board's next sample) and its epoch;
  // a re-arming continues both, so the estimator and controller carry on without a restart.
  void arm() {
    send_simple(proto::MsgId::disarm);  // clears a failsafe left from before
    proto::Message m;
    m.id = proto::MsgId::arm;
    m.arm.mode = options_.mode;
    send(m);
    armed_ = true;
    board_ran_since_arm_ = false;
    if (epoch_ == 0) epoch_ = new_epoch();
    command_due_.clear();
    const bool host = options_.mode == proto::Mode::host_control;
    node_.lifecycle.set(NodeStateValue::running, std::string(host ? "host control" : "on-board MPC") + " on " +
                                                     options_.port + ", epoch " + std::to_string(epoch_));
  }

  // A board that failed safe since it was armed (link lost, plan used up) is latched until
  // disarm and arm: the gateway stops forwarding commands and says so in its own state. Status
  // frames sent before the board took the arm still show the old state: those are not its news.
  void follow_board_state(const proto::Status& status) {
    if (status.state == proto::BoardState::running) board_ran_since_arm_ = true;
    if (status.state != proto::BoardState::failsafe || !armed_ || !board_ran_since_arm_) return;
    armed_ = false;
    node_.lifecycle.set(NodeStateValue::failsafe, std::string("board in failsafe (fault ") + proto::to_string(status.fault) + ")");
  }

  // `heli arm` re-arms the board (after a failsafe, or a disarm); `heli disarm` turns its motors off.
  void handle_arm_requests() {
    msg::ArmRequest r;
    while (arm_reader_.take(r)) {
      msg::ArmReply reply;
      reply.id(r.id());
      reply.node("gateway");
      const bool connected = fd_ >= 0;
      reply.accepted(connected);
      if (!connected) {
        reply.detail("the serial link to the board is down");
      } else if (r.arm()) {
        arm();
        reply.detail("arm sent to the board, epoch " + std::to_string(epoch_));
      } else {
        send_simple(proto::MsgId::disarm);
        armed_ = false;
        node_.lifecycle.set(NodeStateValue::failsafe, "disarmed by the operator");
        reply.detail("disarm sent to the board");
      }
      reply.armed(armed_);
      arm_reply_writer_.write(reply);
    }
  }

  // Opens the device when it is closed (retrying), then reads and handles what arrived.
  void service_serial(double timeout_s) {
    if (fd_ < 0 && !reconnect()) {
      std::this_thread::sleep_for(std::chrono::duration<double>(timeout_s));  // not a busy loop while the link is down
      return;
    }
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, int(timeout_s * 1000)) <= 0) return;
    if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) return disconnect("the device hung up");
    std::uint8_t bytes[256];
    const ssize_t n = ::read(fd_, bytes, sizeof bytes);
    if (n < 0 && errno != EAGAIN) return disconnect(std::strerror(errno));
    read_at_ = wall_seconds();
    proto::Message m;
    for (ssize_t i = 0; i < n; ++i)
      if (decoder_.push(bytes[i], m)) handle(m);
    warn_of_foreign_version();
  }

  // Frames of another protocol version are refused whole (a version-1 board would take none of
  // this gateway's commands): say so once, by version, instead of a silent link.
  void warn_of_foreign_version() {
    const std::uint8_t seen = decoder_.foreign_version();
    if (seen == 0 || seen == warned_version_) return;
    warned_version_ = seen;
    node_.log->error("the board sends frames of protocol version {}, this gateway speaks version {}: they are refused "
                     "(flash the board with the firmware of this heli)",
                     unsigned(seen), unsigned(proto::kVersion));
  }

  bool reconnect() {
    const double now = wall_seconds();
    if (now < next_attempt_) return false;
    next_attempt_ = now + 0.25;
    std::string error;
    fd_ = open_serial(options_.port, options_.baud, error);
    if (fd_ < 0) {
      if (error != last_error_) node_.log->warn("cannot open {}: {} (retrying every 0.25 s)", options_.port, error);
      last_error_ = error;
      return false;
    }
    last_error_.clear();
    ++reconnects_;
    node_.log->info("serial link up on {}", options_.port);
    publish_link_status();
    return true;
  }

  void disconnect(const std::string& why = "") {
    if (fd_ < 0) return;
    ::close(fd_);
    fd_ = -1;
    if (!why.empty()) node_.log->warn("serial link down: {}", why);
    publish_link_status();
  }

  void handle(const proto::Message& m) {
    sequence_.observe(m.seq);
    switch (m.id) {
      case proto::MsgId::measurement: {
        // The run's clock starts at the first sample after arming; nothing before it is published.
        last_k_ = long(m.measurement.k);
        if (armed_at_k_ < 0 && !armed_) return;
        if (armed_at_k_ < 0) armed_at_k_ = last_k_;
        msg::Measurement out;
        out.k(std::uint32_t(last_k_ - armed_at_k_));
        out.epoch(epoch_);
        out.stamp((last_k_ - armed_at_k_) * config_.mpc.Ts);
        out.theta(m.measurement.theta);
        out.psi(m.measurement.psi);
        out.vm_pitch(m.measurement.vm_pitch);
        out.vm_yaw(m.measurement.vm_yaw);
        measurement_writer_.write(out);
        command_due_.published(long(out.k()), wall_seconds());
        if (publish_latency_.size() < publish_latency_.capacity()) publish_latency_.push_back(wall_seconds() - read_at_);
        return;
      }
      case proto::MsgId::telemetry: {
        const proto::Telemetry& t = m.telemetry;
        if (armed_at_k_ < 0) return;
        msg::BoardTelemetry out;
        out.k(std::uint32_t(long(t.k) - armed_at_k_));
        out.stamp((long(t.k) - armed_at_k_) * config_.mpc.Ts);
        out.theta(t.theta);
        out.psi(t.psi);
        out.theta_dot(t.theta_dot);
        out.psi_dot(t.psi_dot);
        out.vm_pitch(t.vm_pitch);
        out.vm_yaw(t.vm_yaw);
        out.du_pitch(t.du_pitch);
        out.du_yaw(t.du_yaw);
        out.qp_status(t.qp_status);
        out.iterations(t.iterations);
        out.solve_time(t.solve_cycles * 1e-9);  // the virtual board counts nanoseconds; see board docs
        telemetry_writer_.write(out);
        return;
      }
      case proto::MsgId::status:
        if (m.status.state != board_state_ || m.status.fault != board_fault_) {
          const auto level = m.status.state == proto::BoardState::failsafe ? spdlog::level::warn : spdlog::level::info;
          node_.log->log(level, "board state {} (fault {})", proto::to_string(m.status.state), proto::to_string(m.status.fault));
        }
        follow_board_state(m.status);
        board_state_ = m.status.state;
        board_mode_ = m.status.mode;
        board_fault_ = m.status.fault;
        board_frames_bad_ = m.status.frames_bad;
        publish_link_status();
        return;
      case proto::MsgId::fault_report:  // repeated after every Status: say it once per fault
        if (m.fault_report.faults != reported_faults_)
          node_.log->warn("the board was reset by a fault: {}", describe_fault(m.fault_report));
        reported_faults_ = m.fault_report.faults;
        return;
      case proto::MsgId::diagnostics:  // once a second: say when a counter grew
        if (const std::string grew = diagnostics_growth(diagnostics_, m.diagnostics); !grew.empty())
          node_.log->warn("board counters grew: {}", grew);
        diagnostics_ = m.diagnostics;
        publish_link_status();  // with the board's count of samples flown on the plan
        return;
      default:
        return;
    }
  }

  void forward_commands() {
    msg::ActuatorCommand c;
    while (command_reader_.take(c)) {
      if (c.epoch() != epoch_) {
        if (++foreign_commands_ <= 10)
          node_.log->error("ignored command k={} of epoch {}: the board's epoch is {}", c.k(), c.epoch(), epoch_);
        continue;
      }
      if (!arbiter_.takes(c.controller(), std::uint32_t(std::max(0L, last_k_ - armed_at_k_)))) continue;
      command_due_.answered(long(c.k()));
      if (!armed_) continue;
      proto::Message m;
      m.id = proto::MsgId::motor_command;
      m.motor_command = board_command(c);
      send(m);
    }
  }

  // The command in the board's sample numbering, with as much of its plan as a frame carries
  // (u(k+1|k) .. u(k+4|k): the whole plan of the paper's m = 5).
  proto::MotorCommand board_command(const msg::ActuatorCommand& c) const {
    proto::MotorCommand m{};
    m.k = std::uint32_t(c.k() + std::max(0L, armed_at_k_));
    m.vm_pitch = float(c.vm_pitch());
    m.vm_yaw = float(c.vm_yaw());
    const int planned = std::min<int>(c.plan_length(), int(c.plan().size()) / 2);
    m.plan_length = std::uint8_t(std::min(planned, proto::kMaxPlan));
    for (int i = 0; i < 2 * m.plan_length; ++i) m.plan[i] = float(c.plan()[i]);
    return m;
  }

  // The set-point in force at the board's time, sent once per board sample: it is also what
  // keeps the board's link alive, at the board's own rate whatever the wall clock does.
  void forward_setpoints() {
    take_setpoints(setpoint_reader_, *ack_writer_, config_.setpoints, schedule_, *node_.log);
    if (last_k_ == setpoint_sent_for_k_) return;
    setpoint_sent_for_k_ = last_k_;
    const double t = armed_at_k_ < 0 ? 0.0 : (last_k_ - armed_at_k_) * config_.mpc.Ts;
    const SetpointSchedule::Entry& e = schedule_.at(t);
    proto::Message m;
    m.id = proto::MsgId::setpoint;
    m.setpoint = {float(e.theta), float(e.psi)};
    send(m);
  }

  void send_simple(proto::MsgId id) {
    proto::Message m;
    m.id = id;
    send(m);
  }

  void send(proto::Message& m) {
    if (fd_ < 0) return;
    m.seq = tx_seq_++;
    std::uint8_t frame[proto::kMaxFrame];
    const std::size_t n = proto::encode_frame(m, frame, sizeof frame);
    if (::write(fd_, frame, n) < 0 && errno != EAGAIN) disconnect(std::strerror(errno));
  }

  void publish_link_status() {
    msg::LinkStatus s;
    s.connected(fd_ >= 0);
    s.board_state(std::uint8_t(board_state_));
    s.board_mode(std::uint8_t(board_mode_));
    s.board_fault(std::uint8_t(board_fault_));
    s.frames_ok(decoder_.counters().frames_ok);
    s.frames_bad(decoder_.counters().bad());
    s.sequence_gaps(sequence_.gaps());
    s.board_frames_bad(board_frames_bad_);
    s.reconnects(reconnects_);
    s.board_plan_samples(diagnostics_.plan_samples);
    link_writer_.write(s);
  }

  const Config& config_;
  GatewayOptions options_;
  int fd_ = -1;
  double next_attempt_ = 0;
  std::string last_error_;
  std::uint32_t reconnects_ = 0;
  proto::FrameDecoder decoder_;
  proto::SequenceTracker sequence_;
  std::uint16_t tx_seq_ = 0;
  proto::BoardState board_state_ = proto::BoardState::disarmed;
  proto::Mode board_mode_ = proto::Mode::host_control;
  proto::Fault board_fault_ = proto::Fault::none;
  std::uint32_t board_frames_bad_ = 0;
  std::uint32_t reported_faults_ = 0;
  proto::Diagnostics diagnostics_{};
  std::uint8_t warned_version_ = 0;
  bool armed_ = false, board_ran_since_arm_ = false;
  std::uint32_t epoch_ = 0;
  std::uint32_t foreign_commands_ = 0;
  CommandArbiter arbiter_{2};  // a hot standby's commands go to the board after 2 board samples without the primary's
  long armed_at_k_ = -1, last_k_ = 0;
  CommandDue command_due_;
  SetpointSchedule schedule_;
  long setpoint_sent_for_k_ = -1;
  double read_at_ = 0;
  std::vector<double> publish_latency_ = std::vector<double>();
  NodeContext node_;
  Writer<msg::Measurement> measurement_writer_;
  Writer<msg::BoardTelemetry> telemetry_writer_;
  Writer<msg::LinkStatus> link_writer_;
  Reader<msg::ActuatorCommand> command_reader_;
  AnyDurabilityReader<msg::SetPoint> setpoint_reader_;  // heli's and other vendors' writers
  Reader<msg::ArmRequest> arm_reader_;
  Writer<msg::ArmReply> arm_reply_writer_;
  // On-board MPC only: the board's set-points are taken here, so the answers come from here.
  std::optional<Writer<msg::SetpointAck>> ack_writer_;
};

// Whether the character device `rdev` belongs to one of the kernel's terminal drivers, as listed
// in /proc/tty/drivers ("name node major minor-range type"). The device itself is not opened to
// ask isatty(): closing a pseudo-terminal's last slave descriptor hangs up the link of the
// virtual board behind it. Unknown (true) when the list cannot be read.
bool is_terminal_device(dev_t rdev) {
  std::ifstream drivers("/proc/tty/drivers");
  if (!drivers) return true;
  std::string name, node, minors, type;
  unsigned major = 0;
  while (drivers >> name >> node >> major >> minors >> type) {
    unsigned first = 0, last = 0;
    const int n = std::sscanf(minors.c_str(), "%u-%u", &first, &last);
    if (n < 1) continue;
    if (n == 1) last = first;
    if (major == major(rdev) && minor(rdev) >= first && minor(rdev) <= last) return true;
  }
  return false;
}

}  // namespace

std::string serial_device_problem(const std::string& port) {
  struct stat info {};
  if (::stat(port.c_str(), &info) != 0) return errno == ENOENT ? "" : std::strerror(errno);
  if (S_ISDIR(info.st_mode)) return "is a directory, not a serial device";
  if (!S_ISCHR(info.st_mode)) return "is not a serial device (not a character device)";
  if (!is_terminal_device(info.st_rdev)) return "is not a serial device (no terminal driver owns it)";
  return "";
}

int run_gateway(const Config& config, const GatewayOptions& options) {
  if (!proto::supported_baud(options.baud)) {
    node_logger("gateway")->error("--baud {}: {}", options.baud, baud_refusal());
    return 2;
  }
  const std::uint32_t needed = proto::required_baud(config.mpc.Ts, options.mode);
  if (needed == 0 || std::uint32_t(options.baud) < needed)
    node_logger("gateway")->warn("--baud {} is too slow for Ts = {} s in this mode: the board will drop frames (see the "
                                 "rate table in firmware/README.md)", options.baud, config.mpc.Ts);
  if (const std::string why = serial_device_problem(options.port); !why.empty()) {
    node_logger("gateway")->error("--port {}: {}", options.port, why);
    return 2;
  }
  return run_joining([&] { return Gateway(config, options).run(); });
}

}  // namespace heli
