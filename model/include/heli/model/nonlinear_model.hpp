// The nonlinear equations of motion (1)-(2) and a classical RK4 integrator of them: the
// independent reference the Bullet plant and the linear model are checked against.
#pragma once

#include <cmath>

#include "heli/model/parameters.hpp"

namespace heli {

// x = [theta, psi, theta_dot, psi_dot] in rad and rad/s.
struct RigState {
  double theta = 0, psi = 0, theta_dot = 0, psi_dot = 0;
};

// Time derivative of the state under eqs (1)-(2) for motor signals u (%).
inline RigState rig_derivative(const RigParameters& p, const RigState& x, const MotorSignals& u) {
  const TorqueGains k = torque_gains(p);
  const double s = std::sin(x.theta), c = std::cos(x.theta);
  const double ml2 = p.m_heli * p.l_cm * p.l_cm;
  const double theta_ddot =
      (k.kpp * u.pitch + k.kpy * u.yaw -
       (p.B_p * x.theta_dot + ml2 * x.psi_dot * x.psi_dot * s * c + p.m_heli * p.g * p.l_cm * c)) /
      (p.J_eq_p + ml2);  // eq (1)
  const double psi_ddot =
      (k.kyy * u.yaw + k.kyp * u.pitch + 2.0 * ml2 * s * c * x.psi_dot * x.theta_dot -
       p.B_y * x.psi_dot) /
      (p.J_eq_y + ml2 * c * c);  // eq (2)
  return {x.theta_dot, x.psi_dot, theta_ddot, psi_ddot};
}

inline RigState rig_axpy(const RigState& x, double h, const RigState& d) {
  return {x.theta + h * d.theta, x.psi + h * d.psi, x.theta_dot + h * d.theta_dot,
          x.psi_dot + h * d.psi_dot};
}

// One classical Runge-Kutta step of length h with u held constant (zero-order hold).
inline RigState rk4_step(const RigParameters& p, const RigState& x, const MotorSignals& u,
                         double h) {
  const RigState k1 = rig_derivative(p, x, u);
  const RigState k2 = rig_derivative(p, rig_axpy(x, h / 2, k1), u);
  const RigState k3 = rig_derivative(p, rig_axpy(x, h / 2, k2), u);
  const RigState k4 = rig_derivative(p, rig_axpy(x, h, k3), u);
  return {x.theta + h / 6 * (k1.theta + 2 * k2.theta + 2 * k3.theta + k4.theta),
          x.psi + h / 6 * (k1.psi + 2 * k2.psi + 2 * k3.psi + k4.psi),
          x.theta_dot + h / 6 * (k1.theta_dot + 2 * k2.theta_dot + 2 * k3.theta_dot + k4.theta_dot),
          x.psi_dot + h / 6 * (k1.psi_dot + 2 * k2.psi_dot + 2 * k3.psi_dot + k4.psi_dot)};
}

}  // namespace heli
