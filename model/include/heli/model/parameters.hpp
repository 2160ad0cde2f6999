// Physical parameters of the 2-DOF helicopter (paper Table 1) and the motor map of MODEL.md §2.
// Plain data, no allocation: shared by the host nodes and the firmware.
#pragma once

namespace heli {

struct RigParameters {
  double m_heli = 1.317;    // kg, moving mass
  double l_cm = 0.038;      // m, pivot to centre of mass
  double l_p = 0.25;        // m, pitch propeller lever arm
  double l_y = 0.20;        // m, yaw propeller lever arm
  double K_pp = 9.013e-6;   // N/(rad/s)^2, pitch propeller thrust constant
  double K_yy = -5.668e-6;  // N/(rad/s)^2, yaw propeller thrust constant (sign = direction)
  double K_py = -1.663e-7;  // N.m/(rad/s)^2, yaw motor reaction torque on pitch
  double K_yp = 1.489e-7;   // N.m/(rad/s)^2, pitch motor reaction torque on yaw
  double B_p = 0.1;         // N.m.s/rad, viscous friction on pitch
  double B_y = 0.1;         // N.m.s/rad, viscous friction on yaw
  double J_eq_p = 0.384;    // kg.m^2 (printed value; Quanser's rig has 0.0384, see MODEL.md §7)
  double J_eq_y = 0.0432;   // kg.m^2
  double g = 9.81;          // m/s^2
  double motor_map_c = 8100.0;  // (rad/s)^2 per %: Omega^2 = c * Vm (MODEL.md §2)
};

// Torque per percent of motor signal: the gains eqs (1)-(4) multiply Vm with.
struct TorqueGains {
  double kpp, kpy, kyy, kyp;  // N.m per %
};

inline TorqueGains torque_gains(const RigParameters& p) {
  return {p.l_p * p.K_pp * p.motor_map_c, p.K_py * p.motor_map_c, p.l_y * p.K_yy * p.motor_map_c,
          p.K_yp * p.motor_map_c};
}

// Effective inertias of the denominators of eqs (1)-(4) at theta = 0.
inline double pitch_inertia(const RigParameters& p) { return p.J_eq_p + p.m_heli * p.l_cm * p.l_cm; }
inline double yaw_inertia(const RigParameters& p) { return p.J_eq_y + p.m_heli * p.l_cm * p.l_cm; }

struct MotorSignals {
  double pitch, yaw;  // %
};

// Inputs that hold theta = 0 against gravity with no yaw torque: the operating point of the
// linearisation (3)-(4). Solves [kpp kpy; kyp kyy] u = [m g l_cm; 0].
inline MotorSignals trim_inputs(const RigParameters& p) {
  const TorqueGains k = torque_gains(p);
  const double gravity_torque = p.m_heli * p.g * p.l_cm;
  const double det = k.kpp * k.kyy - k.kpy * k.kyp;
  return {k.kyy * gravity_torque / det, -k.kyp * gravity_torque / det};
}

}  // namespace heli
