// The set-points the MPC tracks: the schedule's set-point in force, through the paper's
// suggested pre-filter (section 5: "a pre-filter could be used to reduce the overshoot"), and
// with preview its values over the prediction horizon. Fixed sizes after configure(): the
// control loop allocates nothing.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "heli/controller/setpoint_schedule.hpp"
#include "heli/model/linear_model.hpp"

namespace heli {

// Per axis (theta, psi): a second-order low-pass wn^2 / (s^2 + 2 zeta wn s + wn^2) with unit
// gain. An axis is filtered when natural_frequency or rise_time is > 0 (at most one of them).
struct PrefilterSettings {
  double natural_frequency[kOutputs] = {0, 0};  // rad/s, wn (0 = from rise_time, or off)
  double damping[kOutputs] = {1, 1};            // zeta (1 = critically damped: no overshoot)
  double rise_time[kOutputs] = {0, 0};          // s, 10-90 % of the filter's step (0 = from wn, or off)
};

// 10-90 % rise time of the filter's unit step at wn = 1 rad/s; it scales as 1/wn.
inline double unit_rise_time(double zeta) {
  const double dt = 1e-3;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();  // [r, r_dot, input] over dt
  M(0, 1) = dt;
  M(1, 0) = -dt;
  M(1, 1) = -2 * zeta * dt;
  M(1, 2) = dt;
  const Eigen::Matrix3d E = matrix_exponential<3>(M);
  Eigen::Vector3d z(0, 0, 1);
  double t10 = NAN;
  for (int i = 1; i < 10000000; ++i) {
    const double before = z(0);
    z = (E * z).eval();
    auto crossing = [&](double level) { return (i - 1 + (level - before) / (z(0) - before)) * dt; };
    if (std::isnan(t10) && z(0) >= 0.1) t10 = crossing(0.1);
    if (z(0) >= 0.9) return crossing(0.9) - t10;
  }
  return NAN;
}

// wn of an axis: as given, or designed from the rise time (0: the axis is not filtered).
inline double natural_frequency(const PrefilterSettings& s, int axis) {
  if (s.natural_frequency[axis] > 0) return s.natural_frequency[axis];
  if (s.rise_time[axis] > 0) return unit_rise_time(s.damping[axis]) / s.rise_time[axis];
  return 0;
}

class Prefilter {
 public:
  using Output = Eigen::Matrix<double, kOutputs, 1>;
  // Per axis state [r, r_dot], ZOH-exact at Ts: z(k+1) = Ad z(k) + Bd y_sp(k).
  struct State {
    Eigen::Matrix<double, 2, kOutputs> z = Eigen::Matrix<double, 2, kOutputs>::Zero();
  };

  void configure(const PrefilterSettings& s, double Ts) {
    for (int a = 0; a < kOutputs; ++a) {
      const double wn = natural_frequency(s, a);
      on_[a] = wn > 0;
      if (!on_[a]) continue;
      Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
      M(0, 1) = Ts;
      M(1, 0) = -wn * wn * Ts;
      M(1, 1) = -2 * s.damping[a] * wn * Ts;
      M(1, 2) = wn * wn * Ts;
      const Eigen::Matrix3d E = matrix_exponential<3>(M);
      Ad_[a] = E.topLeftCorner<2, 2>();
      Bd_[a] = E.topRightCorner<2, 1>();
    }
  }
  bool any() const { return on_[0] || on_[1]; }

  // At rest at y.
  static State at_rest(const Output& y) {
    State s;
    s.z.row(0) = y.transpose();
    return s;
  }
  // One sample: the state moves with y_sp held over it; returns the filtered set-point r
  // (y_sp itself on an axis that is not filtered).
  Output step(State& s, const Output& ysp) const {
    Output r;
    for (int a = 0; a < kOutputs; ++a) {
      if (!on_[a]) {
        r(a) = ysp(a);
        continue;
      }
      s.z.col(a) = (Ad_[a] * s.z.col(a) + Bd_[a] * ysp(a)).eval();
      r(a) = s.z(0, a);
    }
    return r;
  }

 private:
  bool on_[kOutputs] = {false, false};
  Eigen::Matrix2d Ad_[kOutputs];
  Eigen::Vector2d Bd_[kOutputs];
};

// r(k) from the schedule at sample k (consumed), and with preview r(k+1..k+p): the schedule's
// future set-points (known in advance, or sent by hand with a later stamp) through a copy of
// the filter, so that the previewed r(k+j) is what r will be at k+j.
class ReferenceTrajectory {
 public:
  using Output = Prefilter::Output;

  void configure(const PrefilterSettings& filter, double Ts, int p, bool preview) {
    filter_.configure(filter, Ts);
    Ts_ = Ts;
    preview_.assign(preview ? p : 0, Output::Zero());
  }
  // After a (re)start: the filter at rest at the output y, so the reference leaves from where
  // the rig is.
  void reset(const Output& y) { state_ = Prefilter::at_rest(y); }

  const Output& advance(SetpointSchedule& schedule, double t) {
    const SetpointSchedule::Entry& e = schedule.at(t);
    r_ = filter_.step(state_, Output(e.theta, e.psi));
    if (preview_.empty()) return r_;
    Prefilter::State ahead = state_;
    schedule.for_each_ahead(t, Ts_, int(preview_.size()), [&](int j, const SetpointSchedule::Entry& f) {
      preview_[j - 1] = filter_.step(ahead, Output(f.theta, f.psi));
    });
    return r_;
  }

  const Output& current() const { return r_; }
  bool previewing() const { return !preview_.empty(); }
  const Output* preview() const { return preview_.data(); }  // r(k+1..k+p)

 private:
  Prefilter filter_;
  Prefilter::State state_;
  double Ts_ = 0.05;
  Output r_ = Output::Zero();
  std::vector<Output> preview_;
};

}  // namespace heli
