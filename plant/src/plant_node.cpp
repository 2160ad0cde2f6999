#include "heli/plant/plant_node.hpp"

#include <algorithm>
#include <cmath>

#include "heli/common/node.hpp"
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

class PlantNode {
 public:
  PlantNode(const Config& config, const PlantNodeOptions& options)
      : config_(config),
        options_(options),
        rig_(config.plant.params, config.plant.rig, config.plant.initial),
        encoders_(config.plant.encoder_counts, config.plant.noise_std, config.plant.seed),
        motors_(config.plant.motor_lag, trim_inputs(config.plant.params)),
        command_(motors_.applied()),
        node_(config.domain, "plant"),
        measurement_writer_(node_.dds.writer<msg::Measurement>({config.estimate_timeout})),
        truth_writer_(node_.dds.writer<msg::PlantTruth>()),
        command_reader_(node_.dds.reader<msg::ActuatorCommand>(ReaderHistory::latest)) {
    command_reader_.notify(waiter_);
    latencies_.reserve(std::size_t(options.duration / config.mpc.Ts) + 2);
  }

  int run() {
    if (!wait_for_peers()) return stop_requested() ? 0 : 1;
    const double Ts = config_.mpc.Ts;
    const int samples = int(std::lround(options_.duration / Ts));
    node_.lifecycle.set(NodeStateValue::running, std::string(options_.lockstep ? "lockstep" : "real time") +
                                                ", " + std::to_string(samples) + " samples of " +
                                                std::to_string(Ts) + " s");
    start_wall_ = wall_seconds();
    MotorSignals applied_over_last = motors_.applied();
    int flown = 0;
    for (int k = 0; k <= samples && !stop_requested(); ++k, ++flown) {
      const double t = k * Ts;
      const RigState x = rig_.state();
      publish_measurement(k, t, x, applied_over_last);
      const double latency = await_command(k);
      check_failsafe(t);
      publish_truth(k, t, x, latency);
      applied_over_last = advance_one_sample();
    }
    finish(flown, flown == samples + 1);
    return 0;
  }

 private:
  bool wait_for_peers() {
    const bool ok = wait_until(
        [&] { return measurement_writer_.matched() > 0 && command_reader_.matched() > 0 && node_.peers.all_ready(options_.wait_for); },
        options_.startup_timeout);
    if (!ok && !stop_requested())
      node_.log->error("peers not ready within {} s (waiting for: {}; measurement readers {}, command writers {})",
                  options_.startup_timeout, join(options_.wait_for), measurement_writer_.matched(),
                  command_reader_.matched());
    return ok;
  }

  void publish_measurement(int k, double t, const RigState& x, const MotorSignals& applied) {
    msg::Measurement m;
    m.k(k);
    m.stamp(t);
    m.theta(encoders_.read(x.theta));
    m.psi(encoders_.read(x.psi));
    m.vm_pitch(applied.pitch);
    m.vm_yaw(applied.yaw);
    published_at_ = wall_seconds();
    measurement_writer_.write(m);
  }

  // Takes commands until the one for sample k arrives (lockstep) or the sample's wall-clock slot
  // ends (real time, and lockstep once commands have stopped). Returns the latency of command k
  // (s), or -1 if it did not come.
  double await_command(int k) {
    const bool pace_by_clock = !options_.lockstep || failsafe_;
    const double slot_end = pace_by_clock ? start_wall_ + (k + 1) * config_.mpc.Ts
                                          : published_at_ + config_.command_timeout;
    double latency = -1;
    for (;;) {
      msg::ActuatorCommand c;
      while (command_reader_.take(c)) {
        if (!accept(c)) continue;
        if (int(c.k()) == k && latency < 0) latency = wall_seconds() - published_at_;
      }
      if (latency >= 0 && !pace_by_clock) break;
      const double remaining = slot_end - wall_seconds();
      if (remaining <= 0 || stop_requested()) break;
      waiter_.wait(std::min(remaining, 0.02));
    }
    if (latency >= 0) latencies_.push_back(latency);
    return latency;
  }

  bool accept(const msg::ActuatorCommand& c) {
    const double lo[2] = {config_.mpc.u_min[0], config_.mpc.u_min[1]};
    const double hi[2] = {config_.mpc.u_max[0], config_.mpc.u_max[1]};
    const double u[2] = {c.vm_pitch(), c.vm_yaw()};
    for (int i = 0; i < 2; ++i) {
      if (!std::isfinite(u[i]) || u[i] < lo[i] || u[i] > hi[i]) {
        node_.log->error("rejected command k={}: {} = {} outside [{}, {}] %", c.k(), i == 0 ? "vm_pitch" : "vm_yaw",
                    u[i], lo[i], hi[i]);
        return false;
      }
    }
    command_ = {u[0], u[1]};
    last_command_sample_ = int(c.k());
    return true;
  }

  // Motors off, latched, once no command has arrived for command_timeout of rig time.
  void check_failsafe(double t) {
    if (failsafe_) return;
    const double last = last_command_sample_ < 0 ? 0.0 : last_command_sample_ * config_.mpc.Ts;
    const double silence = t - last;
    if (silence < config_.command_timeout - 1e-9) return;
    failsafe_ = true;
    motors_.cut();
    node_.lifecycle.set(NodeStateValue::failsafe, "no command for " + std::to_string(int(std::lround(silence * 1000))) +
                                                 " ms (limit " + std::to_string(int(std::lround(config_.command_timeout * 1000))) +
                                                 " ms) at t = " + std::to_string(t) + " s: motors off");
  }

  void publish_truth(int k, double t, const RigState& x, double latency) {
    msg::PlantTruth truth;
    truth.k(k);
    truth.stamp(t);
    truth.theta(x.theta);
    truth.psi(x.psi);
    truth.theta_dot(x.theta_dot);
    truth.psi_dot(x.psi_dot);
    const MotorSignals u = failsafe_ ? MotorSignals{0, 0} : command_;
    truth.vm_pitch(u.pitch);
    truth.vm_yaw(u.yaw);
    truth.failsafe(failsafe_);
    truth.command_latency(latency);
    truth_writer_.write(truth);
  }

  // One control sample of physics with the command held (zero-order hold); returns the mean
  // applied signal, which the next measurement reports.
  MotorSignals advance_one_sample() {
    const int substeps = int(std::lround(config_.mpc.Ts / config_.plant.rig.physics_step));
    const double dt = config_.plant.rig.physics_step;
    MotorSignals mean{0, 0};
    for (int i = 0; i < substeps; ++i) {
      const MotorSignals u = failsafe_ ? MotorSignals{0, 0} : motors_.advance(command_, dt);
      rig_.step(u);
      mean.pitch += u.pitch / substeps;
      mean.yaw += u.yaw / substeps;
    }
    return mean;
  }

  void finish(int samples, bool complete) {
    const double flown = wall_seconds() - start_wall_;
    truth_writer_.wait_acknowledged(2.0);
    measurement_writer_.wait_acknowledged(2.0);
    char rate[64];
    std::snprintf(rate, sizeof rate, " in %.3f s (%.0f samples/s)", flown, samples / flown);
    std::string detail = (complete ? "flew " : "stopped after ") + std::to_string(samples) + " samples" + rate;
    if (!latencies_.empty()) {
      std::sort(latencies_.begin(), latencies_.end());
      const auto at = [&](double q) { return latencies_[std::size_t(q * (latencies_.size() - 1))] * 1e6; };
      detail += "; measurement->command latency median " + std::to_string(int(at(0.5))) + " us, p99 " +
                std::to_string(int(at(0.99))) + " us";
    }
    node_.lifecycle.set(NodeStateValue::finished, detail);
  }

  const Config& config_;
  PlantNodeOptions options_;
  BulletRig rig_;
  Encoders encoders_;
  Motors motors_;
  MotorSignals command_;
  int last_command_sample_ = -1;
  bool failsafe_ = false;
  double start_wall_ = 0, published_at_ = 0;
  std::vector<double> latencies_;
  NodeContext node_;
  Writer<msg::Measurement> measurement_writer_;
  Writer<msg::PlantTruth> truth_writer_;
  Reader<msg::ActuatorCommand> command_reader_;
  Waiter waiter_;
};

}  // namespace

int run_plant_node(const Config& config, const PlantNodeOptions& options) {
  return PlantNode(config, options).run();
}

}  // namespace heli
