#include "heli/firmware/firmware.hpp"

#include <cmath>

#include "heli/common/freshness.hpp"

namespace heli::fw {
namespace {

constexpr float kTwoPi = 6.2831853071795864769f;
// Clipping by less than this (%) is rounding, not worth counting.
constexpr float kClipTolerance = 1e-4f;

bool finite(float v) { return std::isfinite(v); }

bool finite(const proto::MotorCommand& c) {
  if (!finite(c.vm_pitch) || !finite(c.vm_yaw)) return false;
  for (int i = 0; i < 2 * c.plan_length; ++i)
    if (!finite(c.plan[i])) return false;
  return true;
}

std::uint32_t ticks_of(double seconds, double Ts) { return std::uint32_t(std::ceil(seconds / Ts - 1e-9)); }

}  // namespace

bool Firmware::configure(const FirmwareConfig& config) {
  configured_ = false;
  state_ = proto::BoardState::disarmed;
  config_ = config;
  const double Ts = config.mpc.Ts;
  if (!(Ts > 0) || config.encoder_counts_per_rev <= 0 || !(config.link_timeout > 0)) return false;
  if (!mpc_.configure(incremental_model(zoh_discretize(continuous_model(config.model), Ts)), config.mpc)) return false;
  if (!estimator_.configure(config.derivative_filter, Ts)) return false;
  const MotorSignals trim = trim_inputs(config.model);
  trim_ << float(trim.pitch), float(trim.yaw);
  limits_ = actuator_limits<float>(config.mpc);
  link_timeout_ticks_ = ticks_of(config.link_timeout, Ts);
  status_ticks_ = ticks_of(config.status_period, Ts);
  configured_ = true;
  return true;
}

void Firmware::step(Board& board) {
  board.kick_watchdog();
  Mpc::Input applied_before = u_;  // what drove the motors over the sample that ends now
  const bool was_armed = state_ == proto::BoardState::armed;
  receive(board);
  // Armed in this tick: the loop starts from the trim (u_), so that is what the host's
  // controller must take as u(k-1) for its first move, not the 0 of the disarmed motors.
  if (!was_armed && state_ == proto::BoardState::armed) applied_before = u_;
  std::int32_t pitch_counts = 0, yaw_counts = 0;
  board.read_encoders(pitch_counts, yaw_counts);
  const float counts_to_rad = kTwoPi / float(config_.encoder_counts_per_rev);
  const float theta = float(pitch_counts) * counts_to_rad, psi = float(yaw_counts) * counts_to_rad;

  const bool flying = state_ == proto::BoardState::armed || state_ == proto::BoardState::running;
  if (flying && ++ticks_since_link_ > link_timeout_ticks_) enter(proto::BoardState::failsafe, proto::Fault::link_lost);

  if (configured_ && (state_ == proto::BoardState::armed || state_ == proto::BoardState::running)) {
    control(board, theta, psi);
  } else {
    u_.setZero();
    board.set_motors(0, 0);
  }
  send_measurement(board, theta, psi, applied_before);
  if (state_changed_ || ++ticks_since_status_ >= status_ticks_) send_status(board);
  ++k_;
}

void Firmware::receive(Board& board) {
  std::uint8_t bytes[64];
  proto::Message m;
  for (int burst = 0; burst < 8; ++burst) {  // bounded: a flood cannot stall the loop
    const std::size_t n = board.uart_read(bytes, sizeof bytes);
    for (std::size_t i = 0; i < n; ++i)
      if (decoder_.push(bytes[i], m)) handle(m);
    if (n < sizeof bytes) return;
  }
}

void Firmware::handle(const proto::Message& m) {
  sequence_.observe(m.seq);
  switch (m.id) {
    case proto::MsgId::arm:
      if (state_ != proto::BoardState::disarmed || !configured_) return;  // failsafe: disarm first
      mode_ = m.arm.mode;
      // The operating point the MPC and the host controller start from; a motor test starts at 0.
      if (mode_ == proto::Mode::motor_test) u_.setZero();
      else u_ = trim_;
      host_command_ = u_;
      plan_length_ = 0;
      has_command_k_ = false;
      estimator_started_ = false;
      held_in_a_row_ = 0;
      ticks_since_link_ = 0;
      enter(proto::BoardState::armed, proto::Fault::none);
      return;
    case proto::MsgId::disarm:
      enter(proto::BoardState::disarmed, proto::Fault::none);
      return;
    case proto::MsgId::motor_command:
      take_command(m.motor_command);
      return;
    case proto::MsgId::setpoint:
      if (finite(m.setpoint.theta) && finite(m.setpoint.psi) && std::fabs(m.setpoint.theta) <= config_.theta_limit &&
          std::fabs(m.setpoint.psi) <= config_.psi_limit)
        ysp_ << m.setpoint.theta, m.setpoint.psi;
      if (mode_ == proto::Mode::onboard_mpc) ticks_since_link_ = 0;
      return;
    case proto::MsgId::heartbeat:
      if (mode_ == proto::Mode::onboard_mpc) ticks_since_link_ = 0;
      return;
    default:
      return;  // board-to-host ids are not for us
  }
}

void Firmware::take_command(const proto::MotorCommand& c) {
  if (!finite(c)) {
    if (state_ != proto::BoardState::disarmed) enter(proto::BoardState::failsafe, proto::Fault::nonfinite_state);
    return;
  }
  if (!fresh(c.k)) {
    ++commands_refused_;
    return;
  }
  host_command_ << c.vm_pitch, c.vm_yaw;
  plan_length_ = c.plan_length;
  for (int j = 0; j < plan_length_; ++j) plan_[j] << c.plan[2 * j], c.plan[2 * j + 1];
  last_command_k_ = c.k;
  has_command_k_ = true;
  if (mode_ != proto::Mode::onboard_mpc) ticks_since_link_ = 0;
}

void Firmware::enter(proto::BoardState state, proto::Fault fault) {
  if (state == state_ && fault == fault_) return;
  if (state == proto::BoardState::failsafe || state == proto::BoardState::disarmed) u_.setZero();
  state_ = state;
  fault_ = fault;
  state_changed_ = true;
}

void Firmware::control(Board& board, float theta, float psi) {
  const Eigen::Matrix<float, kOutputs, 1> y(theta, psi);
  if (!estimator_started_) {
    estimator_.reset(y);
    estimator_started_ = true;
  }
  const Eigen::Matrix<float, kStates, 1> x = estimator_.update(y).x;
  if (!x.allFinite()) {
    enter(proto::BoardState::failsafe, proto::Fault::nonfinite_state);
    board.set_motors(0, 0);
    return;
  }
  if (state_ == proto::BoardState::armed) {
    x_prev_ = x;  // at rest before the first sample: dx = 0
    enter(proto::BoardState::running, proto::Fault::none);
  }
  Mpc::Input wanted;
  if (mode_ != proto::Mode::onboard_mpc && !host_input(wanted)) {  // the plan is used up
    enter(proto::BoardState::failsafe, proto::Fault::link_lost);
    board.set_motors(0, 0);
    return;
  }
  if (mode_ == proto::Mode::onboard_mpc) {
    Mpc::IncrementalState xi;
    xi << x - x_prev_, x.head<kOutputs>();  // x_i(k) = [x(k) - x(k-1); y(k)]
    const std::uint32_t start = board.cycles();
    const Mpc::Step& s = mpc_.step(xi, ysp_, u_);
    const std::uint32_t cycles = board.cycles() - start;
    held_in_a_row_ = s.status == QpStatus::optimal ? 0 : held_in_a_row_ + 1;
    if (held_in_a_row_ > config_.max_held_samples) {
      enter(proto::BoardState::failsafe, proto::Fault::solver);
      board.set_motors(0, 0);
      return;
    }
    wanted = s.u;
    proto::Message t;
    t.id = proto::MsgId::telemetry;
    t.telemetry = {k_, x(0), x(1), x(2), x(3), s.u(0), s.u(1), s.du(0), s.du(1), std::uint8_t(s.status),
                   std::uint8_t(s.iterations > 255 ? 255 : s.iterations), cycles};
    send(board, t);
  }
  if (mode_ == proto::Mode::motor_test) wanted = wanted.cwiseMin(float(config_.motor_test_max));
  x_prev_ = x;
  u_ = safe(wanted);
  board.set_motors(u_(0), u_(1));
}

// Packetized predictive control (Quevedo & Nesic): the host's input for this sample. The command
// answering measurement k drives the sample after it (tick k + 1); at tick k + 1 + j its own
// command is missing and the plan's u(k+j|k) stands in, until the plan has no input left for the
// sample (false: fail safe). Before the first command the operating point of the arming holds,
// until the link timeout.
bool Firmware::host_input(Mpc::Input& wanted) {
  wanted = host_command_;
  if (!has_command_k_) return true;
  const std::uint32_t age = k_ - last_command_k_;  // >= 0: fresh() took no k from the future
  if (age <= 1) return true;
  const std::uint32_t j = age - 1;
  if (j > std::uint32_t(plan_length_)) return false;
  wanted = plan_[j - 1];
  ++plan_samples_;
  return true;
}

// A motor command counts (and keeps the link alive) only if it answers a measurement of the
// board's that is younger than the link timeout, and is newer than the one in force: a stale
// or forged k cannot hold off the link timeout, nor reorder the commands.
bool Firmware::fresh(std::uint32_t k) const {
  return answers_recent(0, k_, 0, k, link_timeout_ticks_) && (!has_command_k_ || k > last_command_k_);
}

Firmware::Mpc::Input Firmware::safe(const Mpc::Input& wanted) {
  const Mpc::Input u = limits_.rate_limit(wanted, u_);
  if ((u - wanted).cwiseAbs().maxCoeff() > kClipTolerance) ++commands_clipped_;
  return u;
}

void Firmware::send(Board& board, proto::Message& m) {
  m.seq = tx_seq_++;
  std::uint8_t frame[proto::kMaxFrame];
  const std::size_t n = proto::encode_frame(m, frame, sizeof frame);
  if (board.uart_write(frame, n) < n) ++tx_dropped_;  // a full transmit buffer drops the frame; the host sees the gap
}

void Firmware::send_measurement(Board& board, float theta, float psi, const Mpc::Input& applied) {
  proto::Message m;
  m.id = proto::MsgId::measurement;
  m.measurement = {k_, theta, psi, applied(0), applied(1)};
  send(board, m);
}

void Firmware::send_status(Board& board) {
  proto::Message m;
  m.id = proto::MsgId::status;
  m.status = {state_, mode_, fault_, decoder_.counters().frames_ok, decoder_.counters().bad(), sequence_.gaps()};
  send(board, m);
  if (has_fault_report_) {
    proto::Message f;
    f.id = proto::MsgId::fault_report;
    f.fault_report = fault_report_;
    send(board, f);
  }
  const Board::Counters c = board.counters();
  proto::Message d;
  d.id = proto::MsgId::diagnostics;
  d.diagnostics = {c.encoder_errors, c.tick_overruns, c.rx_dropped, tx_dropped_, plan_samples_};
  send(board, d);
  state_changed_ = false;
  ticks_since_status_ = 0;
}

}  // namespace heli::fw
