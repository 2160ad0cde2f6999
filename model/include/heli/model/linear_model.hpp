// The linearised model (3)-(7), its zero-order-hold discretisation and the incremental model of
// section 3.1. Fixed-size Eigen types only: no heap, usable in the firmware.
#pragma once

#include <Eigen/Dense>

#include "heli/model/parameters.hpp"

namespace heli {

constexpr int kStates = 4;   // x = [theta, psi, theta_dot, psi_dot]
constexpr int kInputs = 2;   // u = [Vm_p, Vm_y]
constexpr int kOutputs = 2;  // y = [theta, psi]
constexpr int kIncrementalStates = kStates + kOutputs;  // x_i = [dx; y]

struct LinearModel {
  Eigen::Matrix<double, kStates, kStates> A;
  Eigen::Matrix<double, kStates, kInputs> B;
  Eigen::Matrix<double, kOutputs, kStates> C;
};

struct IncrementalModel {
  Eigen::Matrix<double, kIncrementalStates, kIncrementalStates> A;
  Eigen::Matrix<double, kIncrementalStates, kInputs> B;
  Eigen::Matrix<double, kOutputs, kIncrementalStates> C;
};

// Continuous-time model of eq (7), in deviations from the trim inputs.
inline LinearModel continuous_model(const RigParameters& p) {
  const TorqueGains k = torque_gains(p);
  const double Jp = pitch_inertia(p), Jy = yaw_inertia(p);
  LinearModel m;
  m.A.setZero();
  m.A(0, 2) = 1;
  m.A(1, 3) = 1;
  m.A(2, 2) = -p.B_p / Jp;
  m.A(3, 3) = -p.B_y / Jy;
  m.B << 0, 0, 0, 0, k.kpp / Jp, k.kpy / Jp, k.kyp / Jy, k.kyy / Jy;
  m.C.setZero();
  m.C(0, 0) = 1;
  m.C(1, 1) = 1;
  return m;
}

// exp(M) by scaling and squaring with a Taylor series; exact to double rounding for the small,
// well-conditioned matrices of this model (|M| <= a few after scaling).
template <int N>
Eigen::Matrix<double, N, N> matrix_exponential(const Eigen::Matrix<double, N, N>& M) {
  int squarings = 0;
  double norm = M.cwiseAbs().rowwise().sum().maxCoeff();
  while (norm > 0.5) {
    norm /= 2;
    ++squarings;
  }
  const Eigen::Matrix<double, N, N> S = M / double(1 << squarings);
  Eigen::Matrix<double, N, N> term = Eigen::Matrix<double, N, N>::Identity();
  Eigen::Matrix<double, N, N> sum = term;
  for (int k = 1; k <= 20; ++k) {
    term = (term * S / double(k)).eval();
    sum += term;
  }
  for (int i = 0; i < squarings; ++i) sum = (sum * sum).eval();
  return sum;
}

// Zero-order-hold discretisation with sample time Ts: exp([A B; 0 0] Ts) = [Ad Bd; 0 I].
inline LinearModel zoh_discretize(const LinearModel& c, double Ts) {
  constexpr int N = kStates + kInputs;
  Eigen::Matrix<double, N, N> M = Eigen::Matrix<double, N, N>::Zero();
  M.topLeftCorner<kStates, kStates>() = c.A * Ts;
  M.topRightCorner<kStates, kInputs>() = c.B * Ts;
  const Eigen::Matrix<double, N, N> E = matrix_exponential<N>(M);
  return {E.topLeftCorner<kStates, kStates>(), E.topRightCorner<kStates, kInputs>(), c.C};
}

// Section 3.1: A_i = [A 0; CA I], B_i = [B; CB], C_i = [0 I], from the discrete A, B.
inline IncrementalModel incremental_model(const LinearModel& d) {
  IncrementalModel m;
  m.A.setZero();
  m.A.topLeftCorner<kStates, kStates>() = d.A;
  m.A.bottomLeftCorner<kOutputs, kStates>() = d.C * d.A;
  m.A.bottomRightCorner<kOutputs, kOutputs>().setIdentity();
  m.B.topRows<kStates>() = d.B;
  m.B.bottomRows<kOutputs>() = d.C * d.B;
  m.C.setZero();
  m.C.rightCols<kOutputs>().setIdentity();
  return m;
}

}  // namespace heli
