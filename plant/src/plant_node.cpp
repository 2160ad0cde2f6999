#include "heli/plant/plant_node.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "heli/common/freshness.hpp"
#include "heli/common/node.hpp"
#include "heli/common/realtime.hpp"
#include "heli/plant/bullet_rig.hpp"
#include "heli/plant/rig_io.hpp"

namespace heli {
namespace {

using topics::NodeStateValue;

std::string join(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// Samples without a primary command after which a hot standby's commands are taken (100 ms:
// a takeover then fits in the 200 ms failsafe window).
constexpr std::uint32_t kStandbyHandover = 2;

// The command reader keeps the latest command of each controller (a primary and a hot standby).
QosOptions one_per_controller() {
  QosOptions o;
  o.depth = 2;
  return o;
}
// A command this far outside [u_min, u_max] (%) is a fault, not rounding: refused, not saturated.
constexpr double kBoundTolerance = 1e-6;
// Clipping by less than this (%) is rounding, not worth counting.
constexpr double kClipTolerance = 1e-9;

class PlantNode {
 public:
  PlantNode(const Config& config, const PlantNodeOptions& options)
      : config_(config),
        options_(options),
        limits_(actuator_limits<double>(config.mpc)),
        rig_(config.plant.params, config.plant.rig, config.plant.initial),
        encoders_(config.plant.encoder_counts, config.plant.noise_std, config.plant.seed),
        motors_(config.plant.motor_lag, trim_inputs(config.plant.params)),
        command_(motors_.applied()),
        command_window_(std::uint32_t(std::floor(config.command_timeout / config.mpc.Ts + 1e-9))),
        epoch_(new_epoch()),
        node_(config.dds, "plant"),
        measurement_writer_(node_.dds.writer<msg::Measurement>({offered_deadline(config.estimate_timeout, options.lockstep)})),
        truth_writer_(node_.dds.writer<msg::PlantTruth>()),
        command_reader_(node_.dds.reader<msg::ActuatorCommand>(ReaderHistory::latest, one_per_controller())),
        arm_reader_(node_.dds.reader<msg::ArmRequest>(ReaderHistory::all)),
        arm_reply_writer_(node_.dds.writer<msg::ArmReply>()) {
    command_reader_.notify(waiter_);
    latencies_.reserve(std::size_t(options.duration / config.mpc.Ts) + 2);
  }

  int run() {
    if (!wait_for_peers()) return stop_requested() ? 0 : 1;
    const double Ts = config_.mpc.Ts;
    const int samples = int(std::lround(options_.duration / Ts));
    node_.lifecycle.set(NodeStateValue::running, std::string(options_.lockstep ? "lockstep" : "real time") +
                                                ", " + std::to_string(samples) + " samples of " +
                                                fmt::format("{:g}", Ts) + " s, epoch " + std::to_string(epoch_));
    start_wall_ = wall_seconds();
    clock_ = RealTimeClock(Ts, start_wall_);
    MotorSignals applied_over_last = motors_.applied();
    int flown = 0;
    for (k_ = 0; int(k_) <= samples && !stop_requested(); ++k_, ++flown) {
      const double t = k_ * Ts;
      const RigState x = rig_.state();
      keep_real_time();
      publish_measurement(t, x, applied_over_last);
      handle_arm_requests(t);
      const double latency = await_command();
      if (!commanded_this_sample_) follow_plan();
      check_failsafe(t);
      publish_truth(t, x, latency);
      applied_over_last = advance_one_sample();
    }
    finish(flown, flown == samples + 1);
    return 0;
  }

 private:
  // A recorder it waits for receives every sample: a writer sends a reader nothing before it
  // has matched it, so the first samples of a node that died just after the start would never
  // reach the recording (their durable history goes with it).
  bool recorded() {
    return node_.peers.all_reach_if_waited("recorder", options_.wait_for, measurement_writer_, truth_writer_);
  }

  bool wait_for_peers() {
    const bool ok = node_.wait_to_join(
        [&] {
          return measurement_writer_.matched() > 0 && command_reader_.matched() > 0 && node_.peers.all_ready(options_.wait_for) &&
                 node_.peers.all_reach_if_waited("estimator", options_.wait_for, measurement_writer_) && recorded();
        },
        options_.startup_timeout);
    if (!ok && !stop_requested())
      node_.log->error("peers not ready within {} s (--wait-for {}; not ready: {}; measurement readers {}, the estimator's "
                       "among them: {}; command writers {}{})",
                       options_.startup_timeout, join(options_.wait_for), node_.peers.not_ready(options_.wait_for),
                       measurement_writer_.matched(),
                       node_.peers.all_reach_if_waited("estimator", options_.wait_for, measurement_writer_) ? "yes" : "no",
                       command_reader_.matched(), recorded() ? "" : "; the recorder does not read its measurements and truth yet");
    return ok;
  }

  // Real time: a plant that fell more than a sample behind its clock restarts it (RealTimeClock).
  void keep_real_time() {
    if (options_.lockstep) return;
    if (const double late = clock_.catch_up(long(k_), wall_seconds()); late > 0)
      node_.log->warn("k={}: {:.0f} ms behind real time: clock restarted from now", k_, late * 1e3);
  }

  void publish_measurement(double t, const RigState& x, const MotorSignals& applied) {
    msg::Measurement m;
    m.k(k_);
    m.epoch(epoch_);
    m.stamp(t);
    m.theta(encoders_.read(x.theta));
    m.psi(encoders_.read(x.psi));
    m.vm_pitch(applied.pitch);
    m.vm_yaw(applied.yaw);
    published_at_ = wall_seconds();
    measurement_writer_.write(m);
  }

  // Takes commands until the one for this sample arrives (lockstep) or the sample's wall-clock
  // slot ends (real time). Lockstep with the motors off does not wait at all: nothing is flown,
  // so a dead controller costs at most one timeout. Returns the latency of this sample's command
  // (s), or -1 if it did not come.
  double await_command() {
    const double slot_end = !options_.lockstep ? clock_.slot(long(k_) + 1)
                            : armed_ ? published_at_ + input_timeout(config_.command_timeout, true)
                                     : published_at_;
    in_force_at_start_ = command_;
    commanded_this_sample_ = false;
    double latency = -1;
    for (;;) {
      msg::ActuatorCommand c;
      while (command_reader_.take(c)) {
        if (!accept(c)) continue;
        if (c.k() == k_ && latency < 0) latency = wall_seconds() - published_at_;
      }
      if (latency >= 0 && options_.lockstep) break;
      const double remaining = slot_end - wall_seconds();
      if (remaining <= 0 || stop_requested()) break;
      waiter_.wait(std::min(remaining, 0.02));
    }
    if (latency >= 0) latencies_.push_back(latency);
    return latency;
  }

  // A command is acceptable if it answers one of this plant's measurements younger than the
  // command timeout (a real-time command may come a sample late), newer than
  // the command in force, and is finite and within the bounds (to rounding). A hot standby's
  // is taken only while the primary is silent. It is then saturated and rate-limited against
  // the signal in force when the sample began, as the motors would, and what was clipped is
  // counted.
  bool accept(const msg::ActuatorCommand& c) {
    // The same sample answered twice (a hot standby whose command came before the primary
    // owned the output) is a duplicate, neither news nor a fault.
    if (last_command_k_ >= 0 && c.k() == std::uint32_t(last_command_k_) && c.epoch() == epoch_) return false;
    const char* why = refusal(c);
    if (why != nullptr) {
      ++rejected_;
      if (rejected_ <= 10 || rejected_ % 1000 == 0)
        node_.log->error("refused command k={} epoch {} (vm_pitch {}, vm_yaw {}) at k={}: {} ({} refused so far)",
                         c.k(), c.epoch(), c.vm_pitch(), c.vm_yaw(), k_, why, rejected_);
      return false;
    }
    if (!arbiter_.takes(c.controller(), k_)) return false;  // a standby while the primary lives
    last_command_k_ = c.k();
    last_acceptable_at_ = k_;
    commanded_this_sample_ = true;
    keep_plan(c);
    if (!armed_) return true;  // fresh, but the motors stay off until re-armed
    const ActuatorLimits<double>::Input wanted(c.vm_pitch(), c.vm_yaw()),
        before(in_force_at_start_.pitch, in_force_at_start_.yaw);
    const ActuatorLimits<double>::Input u = limits_.rate_limit(wanted, before);
    if ((u - wanted).cwiseAbs().maxCoeff() > kClipTolerance && ++clipped_ <= 10)
      node_.log->warn("command k={} clipped to the limits: ({}, {}) -> ({}, {}) %", c.k(), wanted(0), wanted(1), u(0), u(1));
    command_ = {u(0), u(1)};
    commanded_by_ = c.controller();
    return true;
  }

  // The command's plan u(k+1|k) .. u(k+m-1|k), kept to fly on while commands are lost.
  void keep_plan(const msg::ActuatorCommand& c) {
    plan_length_ = std::min<int>(c.plan_length(), int(c.plan().size()) / kInputs);
    std::copy(c.plan().begin(), c.plan().end(), plan_.begin());
  }

  // Packetized predictive control: a sample without a command applies u(j|k) of the plan of
  // the command in force (k its measurement, j this sample), through the rate limit and the
  // bounds as any command; once the plan is used up the last input holds, until the command
  // timeout (check_failsafe) turns the motors off.
  void follow_plan() {
    if (!armed_ || last_command_k_ < 0) return;
    const long j = long(k_) - last_command_k_;
    if (j < 1 || j > plan_length_) return;
    const ActuatorLimits<double>::Input planned(plan_[kInputs * (j - 1)], plan_[kInputs * (j - 1) + 1]),
        before(in_force_at_start_.pitch, in_force_at_start_.yaw);
    if (!planned.allFinite()) return;
    const ActuatorLimits<double>::Input u = limits_.rate_limit(planned, before);
    command_ = {u(0), u(1)};
    ++planned_;
  }

  const char* refusal(const msg::ActuatorCommand& c) const {
    if (!answers_recent(epoch_, k_, c.epoch(), c.k(), command_window_))
      return c.epoch() != epoch_ ? "another epoch" : c.k() > k_ ? "k in the future" : "stale k";
    if (last_command_k_ >= 0 && c.k() < std::uint32_t(last_command_k_)) return "older than the command in force";
    const double u[2] = {c.vm_pitch(), c.vm_yaw()};
    for (int i = 0; i < kInputs; ++i) {
      if (!std::isfinite(u[i])) return "not finite";
      if (u[i] < limits_.u_min(i) - kBoundTolerance || u[i] > limits_.u_max(i) + kBoundTolerance)
        return "outside the bounds";
    }
    return nullptr;
  }

  // Motors off, latched until re-armed, once no acceptable command has arrived for
  // command_timeout of the plant's own clock.
  void check_failsafe(double t) {
    if (!armed_) return;
    const double silence = (k_ - last_acceptable_at_) * config_.mpc.Ts;
    if (silence < config_.command_timeout - 1e-9) return;
    motors_off("no acceptable command for " + std::to_string(int(std::lround(silence * 1000))) + " ms (limit " +
               std::to_string(int(std::lround(config_.command_timeout * 1000))) + " ms) at t = " + std::to_string(t) +
               " s: motors off until `heli arm`");
  }

  void motors_off(const std::string& why) {
    armed_ = false;
    motors_.cut();
    command_ = {0, 0};
    node_.lifecycle.set(NodeStateValue::failsafe, why);
  }

  // `heli arm` after a failsafe: the motors start again from 0 through the rate limit, and the
  // controller has one command timeout to answer. `heli disarm`: motors off.
  void handle_arm_requests(double t) {
    msg::ArmRequest r;
    while (arm_reader_.take(r)) {
      msg::ArmReply reply;
      reply.id(r.id());
      reply.node("plant");
      reply.accepted(true);
      if (r.arm() && !armed_) {
        armed_ = true;
        last_acceptable_at_ = k_;
        node_.lifecycle.set(NodeStateValue::running, fmt::format("re-armed at t = {:.2f} s", t));
        reply.detail(fmt::format("armed at t = {:.2f} s", t));
      } else if (!r.arm() && armed_) {
        motors_off(fmt::format("disarmed at t = {:.2f} s", t));
        reply.detail(fmt::format("disarmed at t = {:.2f} s", t));
      } else {
        reply.detail(armed_ ? "already armed" : "already disarmed");
      }
      reply.armed(armed_);
      arm_reply_writer_.write(reply);
    }
  }

  void publish_truth(double t, const RigState& x, double latency) {
    msg::PlantTruth truth;
    truth.k(k_);
    truth.stamp(t);
    truth.theta(x.theta);
    truth.psi(x.psi);
    truth.theta_dot(x.theta_dot);
    truth.psi_dot(x.psi_dot);
    truth.vm_pitch(command_.pitch);
    truth.vm_yaw(command_.yaw);
    truth.failsafe(!armed_);
    truth.command_latency(latency);
    truth.epoch(epoch_);
    truth.commands_clipped(clipped_);
    truth.commands_rejected(rejected_);
    truth.controller(commanded_by_);
    truth_writer_.write(truth);
  }

  // One control sample of physics with the command held (zero-order hold); returns the mean
  // applied signal, which the next measurement reports.
  MotorSignals advance_one_sample() {
    const int substeps = int(std::lround(config_.mpc.Ts / config_.plant.rig.physics_step));
    const double dt = config_.plant.rig.physics_step;
    MotorSignals mean{0, 0};
    for (int i = 0; i < substeps; ++i) {
      const MotorSignals u = armed_ ? motors_.advance(command_, dt) : MotorSignals{0, 0};
      rig_.step(u);
      mean.pitch += u.pitch / substeps;
      mean.yaw += u.yaw / substeps;
    }
    return mean;
  }

  void finish(int samples, bool complete) {
    const double flown = wall_seconds() - start_wall_;
    wait_acknowledged_at_exit(truth_writer_, measurement_writer_);
    char rate[64];
    std::snprintf(rate, sizeof rate, " in %.3f s (%.0f samples/s)", flown, samples / flown);
    std::string detail = (complete ? "flew " : "stopped after ") + std::to_string(samples) + " samples" + rate;
    if (!latencies_.empty()) {
      std::sort(latencies_.begin(), latencies_.end());
      const auto at = [&](double q) { return latencies_[std::size_t(q * (latencies_.size() - 1))] * 1e6; };
      detail += "; measurement->command latency median " + std::to_string(int(at(0.5))) + " us, p99 " +
                std::to_string(int(at(0.99))) + " us";
    }
    if (planned_ > 0) detail += "; " + std::to_string(planned_) + " samples flown on a command's plan";
    if (clipped_ + rejected_ > 0)
      detail += "; commands clipped " + std::to_string(clipped_) + ", refused " + std::to_string(rejected_);
    node_.lifecycle.set(NodeStateValue::finished, detail);
  }

  const Config& config_;
  PlantNodeOptions options_;
  ActuatorLimits<double> limits_;
  BulletRig rig_;
  Encoders encoders_;
  Motors motors_;
  MotorSignals command_;             // in force (held over the sample)
  MotorSignals in_force_at_start_;  // of this sample: what the rate limit is measured from
  const std::uint32_t command_window_;  // samples: a command answering an older measurement is stale
  CommandArbiter arbiter_{kStandbyHandover};
  const std::uint32_t epoch_;
  std::uint32_t k_ = 0;              // the plant's own clock, in samples
  std::uint32_t last_acceptable_at_ = 0;  // own k when the last acceptable command arrived
  long last_command_k_ = -1;
  std::uint32_t clipped_ = 0, rejected_ = 0, planned_ = 0;
  bool commanded_this_sample_ = false;
  std::array<double, kInputs * (kMaxControlHorizon - 1)> plan_{};  // of the command in force
  int plan_length_ = 0;
  std::uint8_t commanded_by_ = 0;  // ActuatorCommand::controller of the command in force
  bool armed_ = true;
  double start_wall_ = 0, published_at_ = 0;
  RealTimeClock clock_{0, 0};
  std::vector<double> latencies_;
  Waiter waiter_;  // before the participant, whose reader notifies it until it is deleted
  NodeContext node_;
  Writer<msg::Measurement> measurement_writer_;
  Writer<msg::PlantTruth> truth_writer_;
  Reader<msg::ActuatorCommand> command_reader_;
  Reader<msg::ArmRequest> arm_reader_;
  Writer<msg::ArmReply> arm_reply_writer_;
};

}  // namespace

int run_plant_node(const Config& config, const PlantNodeOptions& options) {
  return run_joining([&] { return PlantNode(config, options).run(); });
}

}  // namespace heli
