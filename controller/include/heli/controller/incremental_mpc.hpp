// The incremental finite-horizon MPC of section 3.2. With the incremental model (section 3.1),
// the predicted outputs are  y_bar = Psi x_i + Theta du  (eq 15-17), and the cost (10) becomes
// the condensed QP (20)-(24) in du = [du(k|k); ...; du(k+m-1|k)] (pitch first at each step):
//
//     minimize 0.5 du'H du + f'du      (eq 20 halved, constant dropped)
//     H = Theta' Qbar Theta + Rbar                        (eq 21, constant: factored once)
//     f = Theta' Qbar (Psi x_i - ysp_bar) = F_x x_i + F_sp ysp                          (eq 22)
//       (with set-point preview, ysp_bar = [y_sp(k+1); ...; y_sp(k+p)] is not one ysp repeated:
//        f = F_x x_i - sum_j Theta_j' Q y_sp(k+j), formed by a backward recursion over j)
//     -du_max <= du(k+j|k) <= du_max,   u_min <= u(k-1) + sum_{l<=j} du(k+l|k) <= u_max  (eq 24)
//
// Per sample only f and the cumulative-sum bounds are formed; the control law is
// u(k) = u(k-1) + du(k|k) (step 5 of the paper's algorithm), projected onto the actuator limits so
// that the command meets eq (24) exactly rather than to the QP's tolerance. A solve that is not
// optimal never becomes a command: the step holds u(k-1), clipped to [u_min, u_max], and says so.
//
// p only enters at configuration, through one pass over the prediction rows, so no p-sized
// matrix is ever stored: the firmware builds this with fixed sizes and no heap.
#pragma once

#include <Eigen/Dense>
#include <cstdint>

#include "heli/controller/qp_solver.hpp"
#include "heli/model/actuator_limits.hpp"
#include "heli/model/linear_model.hpp"

namespace heli {

constexpr int kMaxControlHorizon = 10;
constexpr int kMaxDecisionVariables = kInputs * kMaxControlHorizon;

struct MpcTuning {
  double Ts = 0.05;                   // s, sample time
  int prediction_horizon = 50;        // p
  int control_horizon = 5;            // m <= p, m <= kMaxControlHorizon
  double Q[kOutputs] = {1.2, 1.2};    // output weights (diagonal of Q)
  double R[kInputs] = {1.0, 1.0};     // input-increment weights (diagonal of R)
  double u_min[kInputs] = {0, 0};     // %
  double u_max[kInputs] = {100, 100}; // %
  double du_max[kInputs] = {5, 5};    // % per sample (the rate limit)
  bool preview = false;               // track y_sp(k+1..k+p) of the schedule, not y_sp(k) held
  QpSettings qp;
};

// Row block j (1..p) of the prediction (17): Psi_j = C_i A_i^j and
// Theta_j = [C_i A_i^{j-1} B_i, ..., C_i A_i^{j-m} B_i] (blocks with a negative power are 0).
using PredictionRow = Eigen::Matrix<double, kOutputs, kIncrementalStates>;
using ThetaRow = Eigen::Matrix<double, kOutputs, Eigen::Dynamic, 0, kOutputs, kMaxDecisionVariables>;

// The bounds of the tuning as the actuator limits they are.
template <typename Scalar>
ActuatorLimits<Scalar> actuator_limits(const MpcTuning& tuning) {
  ActuatorLimits<Scalar> limits;
  for (int i = 0; i < kInputs; ++i) {
    limits.u_min(i) = Scalar(tuning.u_min[i]);
    limits.u_max(i) = Scalar(tuning.u_max[i]);
    limits.du_max(i) = Scalar(tuning.du_max[i]);
  }
  return limits;
}

template <typename Visitor>
void for_each_prediction_row(const IncrementalModel& model, int p, int m, Visitor&& visit) {
  PredictionRow CA_j = model.C;  // C_i A_i^{j-1}, before the update of row j
  ThetaRow theta = ThetaRow::Zero(kOutputs, kInputs * m);
  for (int j = 1; j <= p; ++j) {
    // Shift the previous row right by one input block and prepend C_i A_i^{j-1} B_i.
    for (int l = m - 1; l > 0; --l)
      theta.middleCols<kInputs>(kInputs * l) = theta.middleCols<kInputs>(kInputs * (l - 1));
    theta.leftCols<kInputs>() = CA_j * model.B;
    CA_j = (CA_j * model.A).eval();
    visit(j, static_cast<const PredictionRow&>(CA_j), static_cast<const ThetaRow&>(theta));
  }
}

// MaxControlHorizon sizes every member (p is never stored): the firmware's horizon bench builds
// one image per m with exactly the memory that m needs.
template <typename Scalar, int MaxControlHorizon = kMaxControlHorizon>
class IncrementalMpc {
  static_assert(MaxControlHorizon >= 1 && MaxControlHorizon <= kMaxControlHorizon, "m in [1, 10]");
  static constexpr int kMaxVars = kInputs * MaxControlHorizon;

 public:
  using Qp = DualActiveSetQp<Scalar, kMaxVars, kMaxVars>;
  using Vector = typename Qp::Vector;
  using IncrementalState = Eigen::Matrix<Scalar, kIncrementalStates, 1>;
  using Output = Eigen::Matrix<Scalar, kOutputs, 1>;
  using Input = Eigen::Matrix<Scalar, kInputs, 1>;

  struct Step {
    Input u;            // command u(k): within [u_min, u_max] and du_max of u(k-1), exactly
    Input du;           // u(k) - u(k-1)
    QpStatus status;    // of the QP; anything but optimal means u(k) held u(k-1)
    int iterations;
    Scalar cost;        // 0.5 du'H du + f'du at the solution
    std::uint64_t active_lower;  // bit i: constraint i at its lower bound (bounds first, then rows)
    std::uint64_t active_upper;
  };

  // Builds H, F_x, F_sp and the constraint rows; false if the tuning is out of range or H is not
  // positive definite (callers validate tuning first and report which value is wrong).
  bool configure(const IncrementalModel& model, const MpcTuning& tuning) {
    const int p = tuning.prediction_horizon, m = tuning.control_horizon;
    configured_ = false;
    if (m < 1 || m > MaxControlHorizon || p < m) return false;
    const int nv = kInputs * m;
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxVars, kMaxVars> H =
        Eigen::MatrixXd::Zero(nv, nv);
    Eigen::Matrix<double, Eigen::Dynamic, kIncrementalStates, 0, kMaxVars, kIncrementalStates> Fx =
        Eigen::MatrixXd::Zero(nv, kIncrementalStates);
    Eigen::Matrix<double, Eigen::Dynamic, kOutputs, 0, kMaxVars, kOutputs> Fsp =
        Eigen::MatrixXd::Zero(nv, kOutputs);
    const Eigen::Matrix<double, kOutputs, 1> q(tuning.Q[0], tuning.Q[1]);
    for_each_prediction_row(model, p, m, [&](int, const PredictionRow& psi, const ThetaRow& theta) {
      const Eigen::Matrix<double, Eigen::Dynamic, kOutputs, 0, kMaxVars, kOutputs>
          thetaQ = theta.transpose() * q.asDiagonal();
      H.noalias() += thetaQ.lazyProduct(theta);
      Fx.noalias() += thetaQ.lazyProduct(psi);
      Fsp -= thetaQ;
    });
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < kInputs; ++i) H(kInputs * j + i, kInputs * j + i) += tuning.R[i];
    typename Qp::RowMatrix A = Qp::RowMatrix::Zero(nv, nv);  // rows 2j+i: u(k+j) of input i
    for (int j = 0; j < m; ++j)
      for (int l = 0; l <= j; ++l)
        for (int i = 0; i < kInputs; ++i) A(kInputs * j + i, kInputs * l + i) = 1;
    At_ = model.A.transpose().template cast<Scalar>();
    Bt_ = model.B.transpose().template cast<Scalar>();
    CtQ_ = (model.C.transpose() * q.asDiagonal()).template cast<Scalar>();
    H_ = H.template cast<Scalar>();
    Fx_ = Fx.template cast<Scalar>();
    Fsp_ = Fsp.template cast<Scalar>();
    if (!qp_.configure(H_, A, tuning.qp)) return false;
    tuning_ = tuning;
    limits_ = actuator_limits<Scalar>(tuning);
    f_.resize(nv);
    lb_.resize(nv);
    ub_.resize(nv);
    lbA_.resize(nv);
    ubA_.resize(nv);
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < kInputs; ++i) {
        lb_(kInputs * j + i) = Scalar(-tuning.du_max[i]);
        ub_(kInputs * j + i) = Scalar(tuning.du_max[i]);
      }
    configured_ = true;
    return true;
  }

  // Forms the QP for x_i(k), the set-point and u(k-1), solves it and applies the control law.
  // u(k-1) must lie within [u_min, u_max] (a command or an applied signal always does).
  const Step& step(const IncrementalState& xi, const Output& ysp, const Input& u_prev) {
    form_qp(xi, ysp, u_prev);
    return solve(u_prev);
  }
  // The same with set-point preview: ysp_bar points to the p set-points y_sp(k+1..k+p).
  const Step& step(const IncrementalState& xi, const Output* ysp_bar, const Input& u_prev) {
    form_qp(xi, ysp_bar, u_prev);
    return solve(u_prev);
  }

  // The QP of the last step, exposed for tests and the QP tool (rebuilt, never copied per step).
  void form_qp(const IncrementalState& xi, const Output& ysp, const Input& u_prev) {
    f_.noalias() = Fx_.lazyProduct(xi);
    f_.noalias() += Fsp_.lazyProduct(ysp);
    form_row_bounds(u_prev);
  }
  // f block l = -sum_{j>l} B_i' (A_i')^(j-1-l) C_i' Q y_sp(k+j) = -B_i' s_(l+1), where
  // s_j = C_i' Q y_sp(k+j) + A_i' s_(j+1), s_(p+1) = 0: O(p) work and no p-sized matrix.
  void form_qp(const IncrementalState& xi, const Output* ysp_bar, const Input& u_prev) {
    const int p = tuning_.prediction_horizon, m = tuning_.control_horizon;
    f_.noalias() = Fx_.lazyProduct(xi);
    IncrementalState s = IncrementalState::Zero();
    for (int j = p; j >= 1; --j) {
      s = (At_.lazyProduct(s) + CtQ_.lazyProduct(ysp_bar[j - 1])).eval();
      if (j <= m) f_.template segment<kInputs>(kInputs * (j - 1)).noalias() -= Bt_.lazyProduct(s);
    }
    form_row_bounds(u_prev);
  }

  bool configured() const { return configured_; }
  const MpcTuning& tuning() const { return tuning_; }
  const ActuatorLimits<Scalar>& limits() const { return limits_; }
  const Qp& qp() const { return qp_; }
  const typename Qp::Matrix& hessian() const { return H_; }
  const Vector& gradient() const { return f_; }
  const Vector& lower_rate_bounds() const { return lb_; }
  const Vector& upper_rate_bounds() const { return ub_; }
  const typename Qp::RowVector& lower_row_bounds() const { return lbA_; }
  const typename Qp::RowVector& upper_row_bounds() const { return ubA_; }

 private:
  void form_row_bounds(const Input& u_prev) {
    for (int j = 0; j < tuning_.control_horizon; ++j)
      for (int i = 0; i < kInputs; ++i) {
        lbA_(kInputs * j + i) = limits_.u_min(i) - u_prev(i);
        ubA_(kInputs * j + i) = limits_.u_max(i) - u_prev(i);
      }
  }

  const Step& solve(const Input& u_prev) {
    const QpStatus status = configured_ ? qp_.solve(f_, lb_, ub_, lbA_, ubA_) : QpStatus::not_configured;
    step_.status = status;
    step_.iterations = qp_.iterations();
    step_.active_lower = step_.active_upper = 0;
    if (status == QpStatus::optimal) {
      step_.u = limits_.rate_limit(u_prev + qp_.x().template head<kInputs>(), u_prev);
      step_.du = step_.u - u_prev;
      step_.cost = qp_.objective();
      for (int k = 0; k < qp_.active_count(); ++k) {
        const int c = qp_.active_constraint(k);
        (c & 1 ? step_.active_upper : step_.active_lower) |= std::uint64_t(1) << (c >> 1);
      }
      return step_;
    }
    step_.u = u_prev.cwiseMax(limits_.u_min).cwiseMin(limits_.u_max);
    step_.du = step_.u - u_prev;
    step_.cost = Scalar(0);
    return step_;
  }

  bool configured_ = false;
  MpcTuning tuning_;
  Qp qp_;
  typename Qp::Matrix H_;
  Eigen::Matrix<Scalar, Eigen::Dynamic, kIncrementalStates, 0, kMaxVars, kIncrementalStates> Fx_;
  Eigen::Matrix<Scalar, Eigen::Dynamic, kOutputs, 0, kMaxVars, kOutputs> Fsp_;
  Eigen::Matrix<Scalar, kIncrementalStates, kIncrementalStates> At_;  // for the preview recursion
  Eigen::Matrix<Scalar, kInputs, kIncrementalStates> Bt_;
  Eigen::Matrix<Scalar, kIncrementalStates, kOutputs> CtQ_;
  Vector f_, lb_, ub_;
  typename Qp::RowVector lbA_, ubA_;
  ActuatorLimits<Scalar> limits_;
  Step step_{};
};

}  // namespace heli
