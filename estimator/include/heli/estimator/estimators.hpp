// State estimators: the paper's derivative filter (section 4; with the second-order low-pass
// before differentiation that section 5 recommends against quantization chattering) and a
// Kalman filter on the discrete model (beyond the paper). Fixed sizes, no heap, no exceptions:
// the firmware builds them too. Templated on Scalar (double on the host, float in the firmware);
// configure() always designs in double and stores the coefficients as Scalar.
#pragma once

#include <cmath>

#include <Eigen/Dense>

#include "heli/model/linear_model.hpp"
#include "heli/model/parameters.hpp"

namespace heli {

// The defaults sit at the optimum of a sweep on tests/test_estimators.cpp's run (1..5 Hz,
// damping 0.5..1): lower cutoffs lag, higher ones pass the quantization steps into the rate.
struct DerivativeFilterSettings {
  double cutoff_hz = 3.0;   // Hz, natural frequency of the low-pass before differentiation
  double damping = 0.7071;  // of that second-order low-pass
};

// Defaults tuned on tests/test_estimators.cpp (nonlinear plant, 4096-count encoder, 2e-4 rad
// noise): a small acceleration noise trusts the model between samples (what lets the filter beat
// differentiation of quantized angles), while the disturbance random walk is kept fast enough
// that a model mismatch is absorbed within a second or two instead of showing up as rate error.
struct KalmanSettings {
  double acceleration_noise = 0.05;  // rad/s^2, std of the white acceleration disturbance
  double disturbance_noise = 0.05;   // rad/s^2 per sqrt(s), random walk of the input disturbance
  double measurement_noise = 4.5e-4;  // rad, angle measurement std (4096 counts: q/sqrt(12)=4.4e-4)
};

template <typename Scalar>
struct Estimate {
  Eigen::Matrix<Scalar, kStates, 1> x;              // [theta, psi, theta_dot, psi_dot]
  Eigen::Matrix<Scalar, kOutputs, 1> innovation;    // measured minus predicted angles
};

// The paper's "derivative filter" (section 4) with the second-order filter "before estimating
// the output derivatives" that section 5 proposes against the quantization chattering: per angle
// the low-pass wn^2/(s^2 + 2 zeta wn s + wn^2), realised as z = [y_f, y_f'], so the rate is the
// exact derivative of the filtered angle and no separate differentiator is needed.
//
// Discretisation: the exact (matrix_exponential) solution of that state space over one sample
// with the measured angle interpolated linearly between samples (first-order / ramp-invariant
// hold). A plain ZOH (angle held as a staircase) gives the rate of a ramp a gain of
// 1 - (wn Ts)^2/12 + ... (the staircase is flat between steps): 0.927 at the default 3 Hz and
// 20 Hz, i.e. a 7 % rate error. With the linear hold a ramp is reproduced exactly: unit DC gain on
// the angle, and the rate of a ramp of slope s converges to s. It stays causal: the step from
// k-1 to k uses y(k-1) and y(k), both known when y(k) arrives.
template <typename Scalar>
class DerivativeFilter {
 public:
  using Output = Eigen::Matrix<Scalar, kOutputs, 1>;

  DerivativeFilter() {
    Phi_.setIdentity();
    gamma0_.setZero();
    gamma1_.setZero();
    z_.setZero();
    y_prev_.setZero();
    est_.x.setZero();
    est_.innovation.setZero();
  }

  // Returns false (and keeps the previous design) for cutoff <= 0, cutoff not below the Nyquist
  // frequency 1/(2 Ts), damping <= 0, Ts <= 0, or non-finite values.
  bool configure(const DerivativeFilterSettings& s, double Ts) {
    if (!(Ts > 0) || !std::isfinite(Ts) || !(s.cutoff_hz > 0) || !(s.cutoff_hz < 0.5 / Ts) ||
        !(s.damping > 0) || !std::isfinite(s.damping))
      return false;
    const double wn = 2.0 * 3.14159265358979323846 * s.cutoff_hz;
    // Augmented, in time sig = t/Ts normalised by Ts:
    //   d/dsig [z; u; w] = [A Ts, B Ts, 0; 0 0 1; 0 0 0] [z; u; w]
    // with u the angle at the start of the sample and w = y(k) - y(k-1) its increment.
    Eigen::Matrix<double, 4, 4> M = Eigen::Matrix<double, 4, 4>::Zero();
    M(0, 1) = Ts;
    M(1, 0) = -wn * wn * Ts;
    M(1, 1) = -2.0 * s.damping * wn * Ts;
    M(1, 2) = wn * wn * Ts;
    M(2, 3) = 1.0;
    const Eigen::Matrix<double, 4, 4> E = matrix_exponential<4>(M);
    // z(k) = Phi z(k-1) + G1 y(k-1) + G2 (y(k) - y(k-1)) = Phi z(k-1) + (G1 - G2) y(k-1) + G2 y(k)
    Phi_ = E.template topLeftCorner<2, 2>().template cast<Scalar>();
    gamma0_ = (E.template block<2, 1>(0, 2) - E.template block<2, 1>(0, 3)).template cast<Scalar>();
    gamma1_ = E.template block<2, 1>(0, 3).template cast<Scalar>();
    configured_ = true;
    return true;
  }

  bool configured() const { return configured_; }

  // At rest at y: filtered angles equal y, rates zero.
  void reset(const Output& y) {
    for (int i = 0; i < kOutputs; ++i) {
      z_(0, i) = y(i);
      z_(1, i) = Scalar(0);
    }
    y_prev_ = y;
    est_.x.template head<kOutputs>() = y;
    est_.x.template tail<kOutputs>().setZero();
    est_.innovation.setZero();
  }

  // Angles as measured (the low-pass would only delay them), rates from the filter;
  // innovation = y - filtered angle. After `missed` lost measurements the filter steps through
  // the missing samples on angles interpolated linearly between the last one received and y (the
  // first-order hold it assumes within a sample, stretched over the gap): a ramp's rate stays exact.
  const Estimate<Scalar>& update(const Output& y, int missed = 0) {
    const Output from = y_prev_;
    for (int j = 1; j <= missed; ++j) step(from + (y - from) * (Scalar(j) / Scalar(missed + 1)));
    step(y);
    return est_;
  }

  const Estimate<Scalar>& estimate() const { return est_; }

 private:
  void step(const Output& y) {
    for (int i = 0; i < kOutputs; ++i)
      z_.col(i) = (Phi_ * z_.col(i) + gamma0_ * y_prev_(i) + gamma1_ * y(i)).eval();
    y_prev_ = y;
    est_.x.template head<kOutputs>() = y;
    est_.x.template tail<kOutputs>() = z_.row(1).transpose();
    est_.innovation = y - z_.row(0).transpose();
  }

  Eigen::Matrix<Scalar, 2, 2> Phi_;
  Eigen::Matrix<Scalar, 2, 1> gamma0_, gamma1_;
  Eigen::Matrix<Scalar, 2, kOutputs> z_;  // column i = [y_f, y_f'] of angle i
  Output y_prev_;
  Estimate<Scalar> est_;
  bool configured_ = false;
};

// Steady-state Kalman filter on the ZOH-discretised model (3)-(7) (MODEL.md §4), augmented with
// an input disturbance d per axis: theta'' = ... + d_theta, psi'' = ... + d_psi, d a random walk.
// The paper (section 5) notes the mismatch between the theoretical and the real model; the
// disturbance state absorbs it (wrong B_p, thrust constants, the trim error, gravity away from
// theta = 0) as a slowly varying acceleration bias, so the angle estimates stay unbiased
// (offset-free estimation) instead of the filter trading angle error against the model.
template <typename Scalar>
class KalmanFilter {
 public:
  static constexpr int kAug = kStates + kOutputs;  // [theta, psi, theta', psi', d_theta, d_psi]
  static constexpr int kMaxRiccatiIterations = 20000;
  static constexpr double kRiccatiTolerance = 1e-11;  // relative, see configure()

  using Output = Eigen::Matrix<Scalar, kOutputs, 1>;
  using Input = Eigen::Matrix<Scalar, kInputs, 1>;
  using State = Eigen::Matrix<Scalar, kStates, 1>;

  KalmanFilter() {
    Ad_.setIdentity();
    Bd_.setZero();
    K_.setZero();
    trim_.setZero();
    xa_.setZero();
    est_.x.setZero();
    est_.innovation.setZero();
  }

  // Designs the filter for the model of params at sample time Ts. Returns false (keeping the
  // previous design) for Ts <= 0, noise levels <= 0 or non-finite, a non-finite model, or a
  // Riccati recursion that does not converge within kMaxRiccatiIterations.
  //
  // Noise model: the acceleration disturbance is white and piecewise constant over a sample
  // (std acceleration_noise, entering like an input: covariance G sa^2 G'); the disturbance
  // random walk adds disturbance_noise^2 * Ts per sample to d (its effect on the other states
  // within the sample is second order in Ts and neglected).
  // Convergence: the a-priori covariance recursion P <- A (P - P C' (C P C' + R)^-1 C P) A' + Q,
  // from P = Q, has converged when max|P_new - P| <= kRiccatiTolerance * max|P_new|.
  bool configure(const RigParameters& params, const KalmanSettings& s, double Ts) {
    const auto positive = [](double v) { return v > 0 && std::isfinite(v); };
    if (!positive(Ts) || !positive(s.acceleration_noise) || !positive(s.disturbance_noise) ||
        !positive(s.measurement_noise))
      return false;
    const LinearModel c = continuous_model(params);
    // Checked before matrix_exponential, whose scaling loop would not end on an infinite norm.
    if (!c.A.allFinite() || !c.B.allFinite()) return false;
    // exp([Aa Ba Ea; 0 0 0; 0 0 0] Ts) with Aa = [A E; 0 0], Ba = [B; 0], E = [0; I]: the last
    // block column is the ZOH input matrix G of a piecewise-constant acceleration.
    constexpr int N = kAug + kInputs + kOutputs;
    Eigen::Matrix<double, N, N> M = Eigen::Matrix<double, N, N>::Zero();
    M.template topLeftCorner<kStates, kStates>() = c.A * Ts;
    M.template block<kOutputs, kOutputs>(kOutputs, kStates).setIdentity();
    M.template block<kOutputs, kOutputs>(kOutputs, kStates) *= Ts;
    M.template block<kStates, kInputs>(0, kAug) = c.B * Ts;
    M.template block<kOutputs, kOutputs>(kOutputs, kAug + kInputs).setIdentity();
    M.template block<kOutputs, kOutputs>(kOutputs, kAug + kInputs) *= Ts;
    const Eigen::Matrix<double, N, N> E = matrix_exponential<N>(M);
    const Eigen::Matrix<double, kAug, kAug> A = E.template topLeftCorner<kAug, kAug>();
    const Eigen::Matrix<double, kAug, kInputs> B = E.template block<kAug, kInputs>(0, kAug);
    const Eigen::Matrix<double, kAug, kOutputs> G =
        E.template block<kAug, kOutputs>(0, kAug + kInputs);
    if (!A.allFinite() || !B.allFinite() || !G.allFinite()) return false;

    Eigen::Matrix<double, kOutputs, kAug> C = Eigen::Matrix<double, kOutputs, kAug>::Zero();
    C.template leftCols<kOutputs>().setIdentity();
    Eigen::Matrix<double, kAug, kAug> Q =
        G * G.transpose() * (s.acceleration_noise * s.acceleration_noise);
    Q.template bottomRightCorner<kOutputs, kOutputs>().diagonal().array() +=
        s.disturbance_noise * s.disturbance_noise * Ts;
    const Eigen::Matrix<double, kOutputs, kOutputs> R =
        Eigen::Matrix<double, kOutputs, kOutputs>::Identity() *
        (s.measurement_noise * s.measurement_noise);

    Eigen::Matrix<double, kAug, kAug> P = Q;
    Eigen::Matrix<double, kAug, kOutputs> K = Eigen::Matrix<double, kAug, kOutputs>::Zero();
    bool converged = false;
    int iterations = 0;
    while (!converged && iterations < kMaxRiccatiIterations) {
      ++iterations;
      const Eigen::Matrix<double, kOutputs, kOutputs> S = C * P * C.transpose() + R;
      K = P * C.transpose() * S.inverse();
      const Eigen::Matrix<double, kAug, kAug> IKC =
          Eigen::Matrix<double, kAug, kAug>::Identity() - K * C;
      // Joseph form keeps the a-posteriori covariance symmetric positive definite.
      const Eigen::Matrix<double, kAug, kAug> Ppost =
          IKC * P * IKC.transpose() + K * R * K.transpose();
      Eigen::Matrix<double, kAug, kAug> Pnext = A * Ppost * A.transpose() + Q;
      Pnext = (0.5 * (Pnext + Pnext.transpose())).eval();
      if (!Pnext.allFinite()) return false;
      converged = (Pnext - P).cwiseAbs().maxCoeff() <=
                  kRiccatiTolerance * Pnext.cwiseAbs().maxCoeff();
      P = Pnext;
    }
    if (!converged) return false;
    // Gain of the converged a-priori covariance (correct step x+ = x- + K (y - C x-)).
    K = P * C.transpose() * (C * P * C.transpose() + R).inverse();

    Ad_ = A.template cast<Scalar>();
    Bd_ = B.template cast<Scalar>();
    K_ = K.template cast<Scalar>();
    const MotorSignals trim = trim_inputs(params);
    trim_ << Scalar(trim.pitch), Scalar(trim.yaw);
    riccati_iterations_ = iterations;
    configured_ = true;
    return true;
  }

  bool configured() const { return configured_; }

  // Starts at x0 with no disturbance estimate.
  void reset(const State& x0) {
    xa_.template head<kStates>() = x0;
    xa_.template tail<kOutputs>().setZero();
    est_.x = x0;
    est_.innovation.setZero();
  }

  // u_prev = the motor signals (%) applied over the last sample; y = measured angles of this
  // sample. Predict with the model (inputs as deviations from the trim, eq (7)), then correct.
  // After `missed` lost measurements, the prediction step alone first carries the state (and the
  // disturbance estimate) over each missing sample, with the input the plant last applied.
  const Estimate<Scalar>& update(const Output& y, const Input& u_prev, int missed = 0) {
    for (int j = 0; j <= missed; ++j) xa_ = (Ad_ * xa_ + Bd_ * (u_prev - trim_)).eval();
    est_.innovation = y - xa_.template head<kOutputs>();
    xa_ += K_ * est_.innovation;
    est_.x = xa_.template head<kStates>();
    return est_;
  }

  const Estimate<Scalar>& estimate() const { return est_; }

  // Disturbance estimates (rad/s^2) for monitoring: [d_theta, d_psi].
  Output disturbance() const { return xa_.template tail<kOutputs>(); }

  // Steady-state gain and the Riccati iterations it took (for inspection and tests).
  const Eigen::Matrix<Scalar, kAug, kOutputs>& gain() const { return K_; }
  int riccati_iterations() const { return riccati_iterations_; }

 private:
  Eigen::Matrix<Scalar, kAug, kAug> Ad_;
  Eigen::Matrix<Scalar, kAug, kInputs> Bd_;
  Eigen::Matrix<Scalar, kAug, kOutputs> K_;
  Input trim_;
  Eigen::Matrix<Scalar, kAug, 1> xa_;
  Estimate<Scalar> est_;
  int riccati_iterations_ = 0;
  bool configured_ = false;
};

}  // namespace heli
