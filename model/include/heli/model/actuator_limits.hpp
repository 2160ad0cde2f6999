// The hard limits of the motor signals, the bounds of eq (24) as an actuator enforces them:
// u_min <= u(k) <= u_max and |u(k) - u(k-1)| <= du_max. The controller projects every command
// onto them (the QP meets them only to its tolerance), and the plant, the virtual board and the
// firmware enforce them again, as a real actuator saturates and slews.
#pragma once

#include <Eigen/Dense>
#include <cmath>

#include "heli/model/linear_model.hpp"

namespace heli {

template <typename Scalar>
struct ActuatorLimits {
  using Input = Eigen::Matrix<Scalar, kInputs, 1>;
  Input u_min = Input::Zero();
  Input u_max = Input::Constant(Scalar(100));
  Input du_max = Input::Constant(Scalar(5));

  // The point of [u_min, u_max] within du_max of u_prev that is nearest to `wanted`. For u_prev
  // within [u_min, u_max] it meets every test of within_limits() exactly, in floating point:
  // where u_prev +- du_max rounds so that u - u_prev would exceed du_max by an ulp, u moves that
  // ulp towards u_prev.
  Input rate_limit(const Input& wanted, const Input& u_prev) const {
    const Input lo = (u_prev - du_max).cwiseMax(u_min), hi = (u_prev + du_max).cwiseMin(u_max);
    Input u = wanted.cwiseMax(lo).cwiseMin(hi);
    for (int i = 0; i < kInputs; ++i)
      while (std::abs(u(i) - u_prev(i)) > du_max(i)) u(i) = std::nextafter(u(i), u_prev(i));
    return u;
  }

  bool within_limits(const Input& u, const Input& u_prev) const {
    const Input du = u - u_prev;
    return (u.array() >= u_min.array()).all() && (u.array() <= u_max.array()).all() &&
           (u.array() >= (u_prev - du_max).array()).all() && (u.array() <= (u_prev + du_max).array()).all() &&
           (du.array().abs() <= du_max.array()).all();
  }
};

}  // namespace heli
