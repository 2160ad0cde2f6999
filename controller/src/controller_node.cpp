#include "heli/controller/controller_node.hpp"

#include <chrono>
#include <cmath>
#include <mutex>

#include "heli/common/freshness.hpp"
#include "heli/common/node.hpp"
#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/reference.hpp"
#include "heli/controller/setpoint_intake.hpp"

namespace heli {
namespace {

using topics::NodeStateValue;
using Mpc = IncrementalMpc<double>;
static_assert(std::tuple_size_v<std::decay_t<decltype(std::declval<msg::ActuatorCommand&>().plan())>> ==
                  kInputs * (kMaxControlHorizon - 1),
              "ActuatorCommand::plan holds u(k+1|k) .. u(k+m-1|k) of the longest control horizon");

class ControllerNode {
 public:
  ControllerNode(const Config& config, const ControllerNodeOptions& options)
      : config_(config),
        options_(options),
        ready_peers_(ready_before_producing(options.wait_for)),
        estimates_(SampleStream::for_timeout(config.estimate_timeout, config.mpc.Ts,
                                             input_timeout(config.estimate_timeout, options.lockstep))),
        role_(options.standby ? Role::standby : Role::primary),
        node_(config.dds, options.standby ? "standby" : "controller"),
        estimate_reader_(node_.dds.reader<msg::StateEstimate>(ReaderHistory::latest)),
        setpoint_reader_(node_.dds.any_durability_reader<msg::SetPoint>(ReaderHistory::all)),
        command_writer_(node_.dds.writer<msg::ActuatorCommand>({offered_deadline(config.command_timeout, options.lockstep)})),
        command_reader_(node_.dds.reader<msg::ActuatorCommand>(ReaderHistory::latest)),
        status_writer_(node_.dds.writer<msg::ControllerStatus>()),
        ack_writer_(node_.dds.writer<msg::SetpointAck>()) {
    if (!mpc_.configure(controller_model(config), config.mpc))
      throw std::runtime_error("the MPC could not be built: H is not positive definite for this tuning");
    reference_.configure(config.prefilter, config.mpc.Ts, config.mpc.prediction_horizon, config.mpc.preview);
  }

  int run() {
    const bool ok = node_.wait_to_join(
        [&] {
          take_setpoints();
          // Not matched(): the controller's own command reader (watch_owner) is matched too.
          return estimate_reader_.matched() > 0 && node_.peers.reaches_one_of(command_writer_, {"plant", "gateway"}) &&
                 (!options_.wait_for_setpoints || schedule_.complete()) && node_.peers.all_ready(ready_peers_) &&
                 recorded();
        },
        options_.startup_timeout);
    if (!ok) {
      if (stop_requested()) return 0;
      node_.log->error("not ready within {} s (estimate writers {}, command readers {}, a plant's or gateway's among them: "
                       "{}, set-point schedule {}{}{})",
                       options_.startup_timeout, estimate_reader_.matched(), command_writer_.matched(),
                       node_.peers.reaches_one_of(command_writer_, {"plant", "gateway"}) ? "yes" : "no",
                       schedule_.complete() ? "complete" : "incomplete", node_.peers.not_ready_note(ready_peers_),
                       recorded() ? "" : "; the recorder does not read its commands and status yet");
      return 1;
    }
    // Listening before saying ready: the plant starts on "ready", and an estimate that arrived
    // before the listener would wait unanswered until the next one (lockstep: the plant held
    // its first sample for a command timeout, and the flight was no longer repeatable).
    estimate_reader_.on_data([this] {
      std::lock_guard<std::mutex> lock(mutex_);
      take_setpoints();
      watch_owner();
      msg::StateEstimate e;
      while (estimate_reader_.take(e)) handle(e);
    });
    {
      std::lock_guard<std::mutex> lock(mutex_);  // unless an estimate came first and it runs already
      if (node_.lifecycle.state() == NodeStateValue::starting)
        node_.lifecycle.set(NodeStateValue::ready, "MPC p=" + std::to_string(config_.mpc.prediction_horizon) +
                                                  " m=" + std::to_string(config_.mpc.control_horizon) + ", " +
                                                  std::to_string(schedule_.pending()) + " set-points scheduled");
    }
    while (!stop_requested()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(mutex_);
      take_setpoints();
      if (watch_silence()) break;
    }
    estimate_reader_.on_data(nullptr);  // returns once a callback in progress has finished
    wait_acknowledged_at_exit(command_writer_, status_writer_);  // the recorder has it all once we are gone
    return 0;
  }

 private:
  bool recorded() {
    return node_.peers.all_reach_if_waited("recorder", options_.wait_for, command_writer_, status_writer_);
  }

  // Every set-point is answered on heli/setpoint_ack, so a refusal reaches its sender.
  void take_setpoints() {
    heli::take_setpoints(setpoint_reader_, ack_writer_, config_.setpoints, schedule_, *node_.log);
  }

  void handle(const msg::StateEstimate& e) {
    const double x[kStates] = {e.theta(), e.psi(), e.theta_dot(), e.psi_dot()};
    for (double v : x) {
      if (std::isfinite(v)) continue;
      node_.log->error("estimate k={} is not finite: no command for it", e.k());
      return;
    }
    const Mpc::Input applied(e.u_applied()[0], e.u_applied()[1]);
    if (!applied.allFinite()) {
      node_.log->error("estimate k={}: applied signal is not finite: no command for it", e.k());
      return;
    }
    const Eigen::Matrix<double, kStates, 1> state(x[0], x[1], x[2], x[3]);
    if (!admit(e, state)) return;
    last_estimate_wall_ = wall_seconds();
    follow_owner(e);
    follow_applied(applied, e.k());

    const auto started = std::chrono::steady_clock::now();
    Mpc::IncrementalState xi;
    xi << state - x_prev_, state.head<kOutputs>();  // x_i(k) = [x(k) - x(k-1); y(k)]
    const Mpc::Output& ysp = reference_.advance(schedule_, e.stamp());  // y_sp(k), filtered
    const Mpc::Step& step =
        reference_.previewing() ? mpc_.step(xi, reference_.preview(), u_prev_) : mpc_.step(xi, ysp, u_prev_);
    const double solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();

    publish(e, xi, ysp, step, solve_time);
    if (step.status != QpStatus::optimal)
      node_.log->warn("k={}: QP {} after {} iterations: holding u(k-1)", e.k(), to_string(step.status), step.iterations);
    u_prev_ = step.u;
    x_prev_ = state;
  }

  // Answers only the next estimates of the stream it follows; a forged, stale or foreign one is
  // ignored. The first estimate, or one after a silence (a restarted plant, a frozen
  // controller), starts afresh: at rest (dx = 0) and from the signal the plant applies.
  bool admit(const msg::StateEstimate& e, const Eigen::Matrix<double, kStates, 1>& state) {
    const std::uint32_t last = estimates_.last_k();
    const auto v = admit_sample(node_, estimates_, "estimate", "commanding", e.epoch(), e.k());
    const Mpc::Input applied =
        Mpc::Input(e.u_applied()[0], e.u_applied()[1]).cwiseMax(mpc_.limits().u_min).cwiseMin(mpc_.limits().u_max);
    if (v == SampleStream::Verdict::resync) {
      x_prev_ = state;
      reference_.reset(state.head<kOutputs>());
      u_prev_ = applied;
    }
    if (v == SampleStream::Verdict::next && e.k() - last > 1) bridge_gap(e.k() - last, state, applied);
    return v == SampleStream::Verdict::next || v == SampleStream::Verdict::resync;
  }

  // Estimates (or the measurements before them, e.missed()) were lost over `samples` samples:
  // the plant flew its last command's plan meanwhile. The increment x(k) - x(k-1) of x_i (section 3.1) is
  // taken as the mean over the gap, and u(k-1) as what the plant applied, so the next move's rate
  // limit counts from the real motor signal.
  void bridge_gap(std::uint32_t samples, const Eigen::Matrix<double, kStates, 1>& state, const Mpc::Input& applied) {
    x_prev_ = state - (state - x_prev_) / double(samples);
    u_prev_ = applied;
    if (++gaps_ <= 3 || gaps_ % 100 == 0)
      node_.log->warn("estimate k={}: {} sample(s) without an estimate before it ({} gaps so far): continuing from "
                      "the applied signal",
                      estimates_.last_k(), samples - 1, gaps_);
  }

  // The primary's commands: a standby remembers the latest, to continue from it; a primary
  // that sees another primary's says so, since the plant would take both.
  void watch_owner() {
    msg::ActuatorCommand c;
    fdds::SampleInfo info;
    while (command_reader_.take(c, info)) {
      if (c.controller() == std::uint8_t(Role::standby) || info.publication_handle == command_writer_.handle()) continue;
      if (role_ == Role::standby) {
        owner_command_ = c;
        has_owner_command_ = true;
        continue;
      }
      if (rival_reported_) continue;
      rival_reported_ = true;
      node_.log->error("another primary controller commands on domain {}: the plant would take the commands of both; "
                       "start the second one with --standby",
                       config_.dds.domain);
      node_.lifecycle.set(NodeStateValue::running, "another primary controller on the domain");
    }
  }

  // A standby continues from the primary's command for the previous sample, so its own
  // commands, which the plant leaves while the primary lives, match the primary's, and the first
  // one taken after a takeover is within the rate limit of the last one the plant had.
  void follow_owner(const msg::StateEstimate& e) {
    if (!has_owner_command_ || owner_command_.epoch() != e.epoch() || owner_command_.k() + 1 != e.k()) return;
    u_prev_ << owner_command_.vm_pitch(), owner_command_.vm_yaw();
  }

  // u(k-1) is this controller's last command while the plant follows it. When the plant applied
  // something else, further than one rate limit away (re-armed from 0 after a failsafe, or
  // commanded by another controller), the controller continues from what was applied: its
  // next move then stays within the rate limit of the real motor signal (bumpless).
  void follow_applied(const Mpc::Input& applied, std::uint32_t k) {
    const Mpc::Input off = (applied - u_prev_).cwiseAbs();
    const auto& du_max = mpc_.limits().du_max;
    if ((off.array() <= du_max.array()).all()) return;
    // Every other sample while the plant's motors are off: logged at the start, then sparsely.
    if (++followed_applied_ <= 3 || followed_applied_ % 200 == 0)
      node_.log->warn("k={}: the plant applied ({}, {}) %, not u(k-1) = ({}, {}) %: continuing from the applied signal ({} "
                      "times so far)",
                      k, applied(0), applied(1), u_prev_(0), u_prev_(1), followed_applied_);
    u_prev_ = applied.cwiseMax(mpc_.limits().u_min).cwiseMin(mpc_.limits().u_max);
  }

  // The planned inputs u(k+j|k), j = 1..m-1: the QP's increments applied one by one to u(k),
  // each projected onto the limits as the actuator would (packetized predictive control).
  void fill_plan(msg::ActuatorCommand& c, const Mpc::Step& step) const {
    c.plan_length(0);
    if (step.status != QpStatus::optimal) return;
    const int m = mpc_.tuning().control_horizon;
    const auto& du = mpc_.qp().x();
    Mpc::Input u = step.u;
    for (int j = 1; j < m; ++j) {
      u = mpc_.limits().rate_limit(u + du.segment<kInputs>(kInputs * j), u);
      c.plan()[kInputs * (j - 1)] = u(0);
      c.plan()[kInputs * (j - 1) + 1] = u(1);
    }
    c.plan_length(std::uint8_t(m - 1));
  }

  void publish(const msg::StateEstimate& e, const Mpc::IncrementalState& xi, const Mpc::Output& ysp,
               const Mpc::Step& step, double solve_time) {
    const bool held = step.status != QpStatus::optimal;
    msg::ActuatorCommand c;
    c.k(e.k());
    c.epoch(e.epoch());
    c.stamp(e.stamp());
    c.vm_pitch(step.u(0));
    c.vm_yaw(step.u(1));
    c.du_pitch(step.du(0));
    c.du_yaw(step.du(1));
    for (int i = 0; i < kIncrementalStates; ++i) c.xi()[i] = xi(i);
    c.u_prev()[0] = u_prev_(0);
    c.u_prev()[1] = u_prev_(1);
    c.setpoint()[0] = ysp(0);
    c.setpoint()[1] = ysp(1);
    c.qp_status(static_cast<std::uint8_t>(step.status));
    c.held(held);
    c.controller(std::uint8_t(role_));
    fill_plan(c, step);
    command_writer_.write(c);

    msg::ControllerStatus s;
    s.k(e.k());
    s.stamp(e.stamp());
    s.qp_status(static_cast<std::uint8_t>(step.status));
    s.held(held);
    s.iterations(step.iterations);
    s.solve_time(solve_time);
    s.cost(step.cost);
    s.active_lower(step.active_lower);
    s.active_upper(step.active_upper);
    status_writer_.write(s);
  }

  // Without fresh estimates the controller must not act on stale state: it stops commanding,
  // and the plant's command timeout turns the motors off.
  // True once the run is over (and the node is to exit).
  bool watch_silence() {
    return watch_input_silence(node_.lifecycle, node_.peers, last_estimate_wall_,
                               input_timeout(config_.estimate_timeout, options_.lockstep),
                               "estimate", "stopped commanding",
                               options_.stay);
  }

  const Config& config_;
  ControllerNodeOptions options_;
  const std::vector<std::string> ready_peers_;
  Mpc mpc_;
  SetpointSchedule schedule_;
  ReferenceTrajectory reference_;
  Mpc::Input u_prev_ = Mpc::Input::Zero();
  Eigen::Matrix<double, kStates, 1> x_prev_ = Eigen::Matrix<double, kStates, 1>::Zero();
  SampleStream estimates_;
  double last_estimate_wall_ = 0;
  enum class Role : std::uint8_t { primary = 1, standby = 2 };  // as ActuatorCommand::controller
  const Role role_;
  msg::ActuatorCommand owner_command_;
  bool has_owner_command_ = false, rival_reported_ = false;
  std::uint64_t followed_applied_ = 0, gaps_ = 0;
  NodeContext node_;
  Reader<msg::StateEstimate> estimate_reader_;
  AnyDurabilityReader<msg::SetPoint> setpoint_reader_;  // heli's and other vendors' writers
  Writer<msg::ActuatorCommand> command_writer_;
  Reader<msg::ActuatorCommand> command_reader_;
  Writer<msg::ControllerStatus> status_writer_;
  Writer<msg::SetpointAck> ack_writer_;
  std::mutex mutex_;  // the receive thread answers estimates, the main thread watches for silence
};

}  // namespace

int run_controller_node(const Config& config, const ControllerNodeOptions& options) {
  return run_joining([&] { return ControllerNode(config, options).run(); });
}

}  // namespace heli
