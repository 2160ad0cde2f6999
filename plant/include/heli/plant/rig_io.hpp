// The rig's sensors and actuators as the plant node sees them (MODEL.md §3 realism knobs):
// encoders that quantize (and optionally add noise to) the angles, and motors with an optional
// first-order lag between the commanded and the applied signal.
#pragma once

#include <cmath>
#include <random>

#include "heli/model/nonlinear_model.hpp"

namespace heli {

class Encoders {
 public:
  // counts = 0: ideal angles; noise_std in rad.
  Encoders(int counts_per_rev, double noise_std, unsigned seed)
      : resolution_(counts_per_rev > 0 ? 2 * M_PI / counts_per_rev : 0), noise_std_(noise_std), rng_(seed) {}

  double read(double angle) {
    if (noise_std_ > 0) angle += noise_std_ * normal_(rng_);
    return resolution_ > 0 ? resolution_ * std::round(angle / resolution_) : angle;
  }

 private:
  double resolution_, noise_std_;
  std::mt19937 rng_;
  std::normal_distribution<double> normal_;
};

// Applied signal u_a with tau * du_a/dt = u_cmd - u_a, integrated exactly over each step.
class Motors {
 public:
  Motors(double time_constant, MotorSignals initial) : tau_(time_constant), applied_(initial) {}

  const MotorSignals& advance(const MotorSignals& command, double dt) {
    const double a = tau_ > 0 ? std::exp(-dt / tau_) : 0;
    applied_ = {command.pitch + a * (applied_.pitch - command.pitch), command.yaw + a * (applied_.yaw - command.yaw)};
    return applied_;
  }
  // Motors off at once (failsafe): the ESCs cut the signal, whatever the lag.
  void cut() { applied_ = {0, 0}; }
  const MotorSignals& applied() const { return applied_; }

 private:
  double tau_;
  MotorSignals applied_;
};

}  // namespace heli
