#include "heli/estimator/estimator_node.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "heli/common/freshness.hpp"
#include "heli/common/node.hpp"
#include "heli/estimator/estimators.hpp"

namespace heli {
namespace {

using topics::NodeStateValue;
using Output = Eigen::Matrix<double, kOutputs, 1>;
using Input = Eigen::Matrix<double, kInputs, 1>;

// The configured estimator behind one interface; built once, before the loop.
class StateEstimator {
 public:
  explicit StateEstimator(const Config& config) : kind_(config.estimator.kind) {
    const bool ok = kind_ == EstimatorKind::kalman
                        ? kalman_.configure(config.model, config.estimator.kalman, config.mpc.Ts)
                        : derivative_.configure(config.estimator.derivative_filter, config.mpc.Ts);
    if (!ok) throw std::runtime_error("estimator settings rejected (see `heli config` for the ranges)");
  }

  // `missed`: measurements lost just before y, which the filter predicts through.
  const Estimate<double>& update(const Output& y, const Input& u_applied, int missed) {
    if (!started_) {
      started_ = true;
      if (kind_ == EstimatorKind::kalman) {
        Eigen::Matrix<double, kStates, 1> x0 = Eigen::Matrix<double, kStates, 1>::Zero();
        x0.head<kOutputs>() = y;
        kalman_.reset(x0);
      } else {
        derivative_.reset(y);
      }
    }
    return kind_ == EstimatorKind::kalman ? kalman_.update(y, u_applied, missed) : derivative_.update(y, missed);
  }

  // The next update starts from the measurement, as at the very first one.
  void restart() { started_ = false; }

  const char* name() const { return kind_ == EstimatorKind::kalman ? "Kalman filter" : "derivative filter"; }

 private:
  EstimatorKind kind_;
  bool started_ = false;
  DerivativeFilter<double> derivative_;
  KalmanFilter<double> kalman_;
};

class EstimatorNode {
 public:
  EstimatorNode(const Config& config, const EstimatorNodeOptions& options)
      : config_(config),
        options_(options),
        ready_peers_(ready_before_producing(options.wait_for)),
        estimator_(config),
        measurements_(SampleStream::for_timeout(config.estimate_timeout, config.mpc.Ts,
                                                input_timeout(config.estimate_timeout, options.lockstep))),
        node_(config.dds, "estimator"),
        measurement_reader_(node_.dds.reader<msg::Measurement>(ReaderHistory::latest)),
        estimate_writer_(node_.dds.writer<msg::StateEstimate>({offered_deadline(config.estimate_timeout, options.lockstep)})) {
  }

  int run() {
    if (!node_.wait_to_join(
            [&] {
              return measurement_reader_.matched() > 0 &&
                     node_.peers.reaches_one_of(estimate_writer_, {"controller", "standby"}) &&
                     node_.peers.all_ready(ready_peers_) && recorded();
            },
            options_.startup_timeout)) {
      if (stop_requested()) return 0;
      node_.log->error("no plant and controller within {} s (measurement writers {}, estimate readers {}, a controller's "
                       "among them: {}{}{})",
                       options_.startup_timeout, measurement_reader_.matched(), estimate_writer_.matched(),
                       node_.peers.reaches_one_of(estimate_writer_, {"controller", "standby"}) ? "yes" : "no",
                       node_.peers.not_ready_note(ready_peers_), recorded() ? "" : "; the recorder's not among them");
      return 1;
    }
    // Listening before saying ready: the plant starts on "ready" (see the controller).
    measurement_reader_.on_data([this] {
      std::lock_guard<std::mutex> lock(mutex_);
      msg::Measurement m;
      while (measurement_reader_.take(m)) handle(m);
    });
    {
      std::lock_guard<std::mutex> lock(mutex_);  // unless a measurement came first and it runs already
      if (node_.lifecycle.state() == NodeStateValue::starting)
        node_.lifecycle.set(NodeStateValue::ready, std::string(estimator_.name()) + ", peers matched");
    }
    while (!stop_requested()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> lock(mutex_);
      if (watch_silence()) break;
    }
    measurement_reader_.on_data(nullptr);  // returns once a callback in progress has finished
    wait_acknowledged_at_exit(estimate_writer_);  // the recorder has it all once we are gone
    return 0;
  }

 private:
  bool recorded() { return node_.peers.all_reach_if_waited("recorder", options_.wait_for, estimate_writer_); }

  void handle(const msg::Measurement& m) {
    if (!std::isfinite(m.theta()) || !std::isfinite(m.psi()) || !std::isfinite(m.vm_pitch()) ||
        !std::isfinite(m.vm_yaw())) {
      node_.log->error("measurement k={} is not finite (theta {}, psi {}): no estimate for it", m.k(), m.theta(), m.psi());
      return;
    }
    const int missed = admit(m);
    if (missed < 0) return;
    last_measurement_wall_ = wall_seconds();
    if (missed > 0) report_gap(m.k(), missed);
    const Estimate<double>& e = estimator_.update(Output(m.theta(), m.psi()), Input(m.vm_pitch(), m.vm_yaw()), missed);
    msg::StateEstimate out;
    out.k(m.k());
    out.epoch(m.epoch());
    out.stamp(m.stamp());
    out.theta(e.x(0));
    out.psi(e.x(1));
    out.theta_dot(e.x(2));
    out.psi_dot(e.x(3));
    out.innovation_theta(e.innovation(0));
    out.innovation_psi(e.innovation(1));
    out.u_applied()[0] = m.vm_pitch();
    out.u_applied()[1] = m.vm_yaw();
    out.missed(std::uint8_t(std::min(missed, 255)));
    estimate_writer_.write(out);
  }

  // Only the plant's next measurements go into the filter: a forged or stale one would corrupt
  // the estimate. A new epoch (a restarted plant) or a silence restarts the filter from the
  // measurement. Returns how many measurements were lost just before m (a gap shorter than the
  // timeout, which the filter predicts through), or -1 for one that is not to be used.
  int admit(const msg::Measurement& m) {
    const std::uint32_t last = measurements_.last_k();
    const auto v = admit_sample(node_, measurements_, "measurement", "estimating", m.epoch(), m.k());
    if (v == SampleStream::Verdict::resync) {
      estimator_.restart();
      return 0;
    }
    return v == SampleStream::Verdict::next ? int(m.k() - last - 1) : -1;
  }

  // Logged at the first gaps, then sparsely: on a lossy link there is one every few samples.
  void report_gap(std::uint32_t k, int missed) {
    predicted_through_ += std::uint64_t(missed);
    if (++gaps_ <= 3 || gaps_ % 100 == 0)
      node_.log->warn("k={}: predicted through {} lost measurement(s) ({} in {} gaps so far)", k, missed,
                      predicted_through_, gaps_);
  }

  // Stale state must not reach the controller: when measurements stop, so do the estimates
  // (the controller then stops commanding and the plant turns the motors off).
  // True once the run is over (and the node is to exit).
  bool watch_silence() {
    return watch_input_silence(node_.lifecycle, node_.peers, last_measurement_wall_,
                               input_timeout(config_.estimate_timeout, options_.lockstep),
                               "measurement", "no estimates",
                               options_.stay);
  }

  const Config& config_;
  EstimatorNodeOptions options_;
  const std::vector<std::string> ready_peers_;
  StateEstimator estimator_;
  SampleStream measurements_;
  NodeContext node_;
  Reader<msg::Measurement> measurement_reader_;
  Writer<msg::StateEstimate> estimate_writer_;
  std::mutex mutex_;  // the receive thread handles samples, the main thread watches for silence
  double last_measurement_wall_ = 0;
  std::uint64_t gaps_ = 0, predicted_through_ = 0;
};

}  // namespace

int run_estimator_node(const Config& config, const EstimatorNodeOptions& options) {
  return run_joining([&] { return EstimatorNode(config, options).run(); });
}

}  // namespace heli
