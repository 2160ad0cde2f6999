// The incremental MPC of section 3: the condensed QP against the shared file, the prediction
// (15)-(17) against a roll-out of the incremental model, and closed loops on the linear and the
// nonlinear plant (MODEL.md §7's reference figures, constraints, zero steady-state error).
#include <gtest/gtest.h>

#include <functional>
#include <random>

#include "heli/common/step_metrics.hpp"
#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/reference.hpp"
#include "heli/model/nonlinear_model.hpp"
#include "qp_test_support.hpp"

namespace heli {
namespace {
struct Setpoint { double t, theta, psi; };

IncrementalModel paper_model(double Ts = 0.05) {
  return incremental_model(zoh_discretize(continuous_model(RigParameters{}), Ts));
}

TEST(Mpc, RebuildsEveryQpOfTheSharedFileFromItsState) {
  IncrementalMpc<double> mpc;
  ASSERT_TRUE(mpc.configure(paper_model(), MpcTuning{}));
  const auto qps = read_qp_file(test::qp_file_path());
  EXPECT_LT((mpc.hessian() - qps[0].H).cwiseAbs().maxCoeff(), 1e-10 * qps[0].H.cwiseAbs().maxCoeff());
  for (const QpRecord& qp : qps) {
    mpc.form_qp(qp.xi, qp.ysp, qp.uprev);
    const double scale = 1 + qp.f.cwiseAbs().maxCoeff();
    EXPECT_LT((mpc.gradient() - qp.f).cwiseAbs().maxCoeff(), 1e-10 * scale) << "qp " << qp.index;
    EXPECT_LT((mpc.lower_row_bounds() - qp.lbA).cwiseAbs().maxCoeff(), 1e-12) << "qp " << qp.index;
    EXPECT_LT((mpc.upper_row_bounds() - qp.ubA).cwiseAbs().maxCoeff(), 1e-12) << "qp " << qp.index;
    EXPECT_EQ(mpc.lower_rate_bounds(), qp.lb);
    EXPECT_EQ(mpc.upper_rate_bounds(), qp.ub);
    const auto& step = mpc.step(qp.xi, qp.ysp, qp.uprev);
    ASSERT_EQ(step.status, QpStatus::optimal);
    EXPECT_LT((step.du - qp.x.head<2>()).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Mpc, PredictionEqualsARollOutOfTheIncrementalModel) {
  const IncrementalModel model = paper_model();
  const int p = 50, m = 5;
  Eigen::MatrixXd Psi(2 * p, 6), Theta(2 * p, 2 * m);
  for_each_prediction_row(model, p, m, [&](int j, const PredictionRow& psi, const ThetaRow& theta) {
    Psi.middleRows<2>(2 * (j - 1)) = psi;
    Theta.middleRows<2>(2 * (j - 1)) = theta;
  });
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.01, -0.02, 0.1, 0.05, 0.2, -0.1;
  Eigen::VectorXd du(2 * m);
  du << 1, -2, 0.5, 3, -4, 1, 2, 2, -1, 0.5;
  const Eigen::VectorXd predicted = Psi * xi + Theta * du;  // eq (15)
  Eigen::Matrix<double, 6, 1> x = xi;
  for (int j = 0; j < p; ++j) {
    const Eigen::Vector2d u_inc = j < m ? Eigen::Vector2d(du.segment<2>(2 * j)) : Eigen::Vector2d::Zero();  // eq (14)
    x = model.A * x + model.B * u_inc;
    EXPECT_LT((predicted.segment<2>(2 * j) - model.C * x).cwiseAbs().maxCoeff(), 1e-12) << "j " << j + 1;
  }
}

struct Trace {
  std::vector<double> t, theta, psi, sp_theta, sp_psi;
  double max_du = 0, min_u[2] = {1e9, 1e9}, max_u[2] = {-1e9, -1e9};
  int active_samples = 0;
};

// Closed loop with ideal state feedback: `advance` moves the plant one sample under u. The
// set-points go through the controller's reference (pre-filter, preview with tuning.preview).
Trace fly(const MpcTuning& tuning, const std::vector<Setpoint>& schedule, double duration,
          const std::function<RigState(const RigState&, const Eigen::Vector2d&)>& advance,
          const PrefilterSettings& filter = {}) {
  IncrementalMpc<double> mpc;
  EXPECT_TRUE(mpc.configure(paper_model(tuning.Ts), tuning));
  SetpointSchedule setpoints;
  for (const auto& s : schedule) setpoints.add({s.t, s.theta, s.psi}, 0, 0);
  ReferenceTrajectory reference;
  reference.configure(filter, tuning.Ts, tuning.prediction_horizon, tuning.preview);
  reference.reset(Eigen::Vector2d::Zero());
  const MotorSignals trim = trim_inputs(RigParameters{});
  Eigen::Vector2d u(trim.pitch, trim.yaw);
  RigState x, x_prev;
  Trace trace;
  const int samples = int(std::lround(duration / tuning.Ts));
  for (int k = 0; k <= samples; ++k) {
    const double t = k * tuning.Ts;
    const Eigen::Vector2d ysp = reference.advance(setpoints, t);
    Eigen::Matrix<double, 6, 1> xi;
    xi << x.theta - x_prev.theta, x.psi - x_prev.psi, x.theta_dot - x_prev.theta_dot,
        x.psi_dot - x_prev.psi_dot, x.theta, x.psi;
    const auto& step = tuning.preview ? mpc.step(xi, reference.preview(), u) : mpc.step(xi, ysp, u);
    EXPECT_EQ(step.status, QpStatus::optimal) << "t " << t;
    trace.t.push_back(t);
    trace.theta.push_back(x.theta);
    trace.psi.push_back(x.psi);
    double raw[2] = {0, 0};
    for (const auto& s : schedule)
      if (s.t <= t + 1e-9) raw[0] = s.theta, raw[1] = s.psi;
    trace.sp_theta.push_back(raw[0]);
    trace.sp_psi.push_back(raw[1]);
    trace.max_du = std::max(trace.max_du, step.du.cwiseAbs().maxCoeff());
    trace.active_samples += (step.active_lower | step.active_upper) != 0;
    u = step.u;
    for (int i = 0; i < 2; ++i) {
      trace.min_u[i] = std::min(trace.min_u[i], u(i));
      trace.max_u[i] = std::max(trace.max_u[i], u(i));
    }
    x_prev = x;
    x = advance(x, u);
  }
  return trace;
}

// Integrated squared error of both outputs against the schedule's set-points, rad^2 s.
double integrated_squared_error(const Trace& tr, double Ts) {
  double ise = 0;
  for (std::size_t i = 0; i < tr.t.size(); ++i)
    ise += (std::pow(tr.theta[i] - tr.sp_theta[i], 2) + std::pow(tr.psi[i] - tr.sp_psi[i], 2)) * Ts;
  return ise;
}

RigState nonlinear_sample(const RigState& x, const Eigen::Vector2d& u) {
  RigState next = x;
  for (int i = 0; i < 50; ++i) next = rk4_step(RigParameters{}, next, {u(0), u(1)}, 1e-3);
  return next;
}

const std::vector<Setpoint> kTwoStep = {{0, 0, 0}, {2, 0.2, 0}, {17, 0, 0}, {32, 0, 0.3}, {47, 0, 0}};

TEST(Mpc, ReproducesTheReferenceFiguresOnTheNonlinearPlant) {
  const Trace tr = fly(MpcTuning{}, kTwoStep, 60, nonlinear_sample);
  struct Reference { const char* output; double t0, t1, from, to, rise, overshoot, settling; };
  // MODEL.md §7, from an independent implementation of the same model and MPC.
  const Reference refs[] = {{"theta", 2, 17, 0, 0.2, 2.15, 10.8, 6.65}, {"theta", 17, 32, 0.2, 0, 2.10, 9.2, 6.40},
                            {"psi", 32, 47, 0, 0.3, 2.50, 0.0, 4.45}, {"psi", 47, 60, 0.3, 0, 2.50, 0.0, 4.45}};
  for (const Reference& r : refs) {
    const auto& y = std::string(r.output) == "theta" ? tr.theta : tr.psi;
    const StepMetrics m = step_metrics({r.output, r.t0, r.t1, r.from, r.to}, tr.t, y);
    SCOPED_TRACE(std::string(r.output) + " step at " + std::to_string(r.t0));
    EXPECT_NEAR(m.rise_time, r.rise, 0.051);  // one sample
    EXPECT_NEAR(m.overshoot, r.overshoot, 0.15);
    EXPECT_NEAR(m.settling_time, r.settling, 0.051);
    EXPECT_LT(m.steady_state_error, 1e-4);
  }
  EXPECT_NEAR(tr.max_du, 0.43, 0.01);
  EXPECT_GT(tr.min_u[0], 24.7);
  EXPECT_LT(tr.max_u[0], 29.1);
  EXPECT_EQ(tr.active_samples, 0);  // MODEL.md: no constraint is active in this run
}

RigState linear_sample(const RigState& x, const Eigen::Vector2d& u) {
  static const LinearModel d = zoh_discretize(continuous_model(RigParameters{}), 0.05);
  static const MotorSignals trim = trim_inputs(RigParameters{});
  const Eigen::Vector4d s = d.A * Eigen::Vector4d(x.theta, x.psi, x.theta_dot, x.psi_dot) +
                            d.B * (u - Eigen::Vector2d(trim.pitch, trim.yaw));
  return RigState{s(0), s(1), s(2), s(3)};
}

TEST(Mpc, ZeroSteadyStateErrorOnTheLinearPlant) {
  const Trace tr = fly(MpcTuning{}, {{0, 0.1, -0.2}}, 30, linear_sample);
  EXPECT_LT(std::abs(tr.theta.back() - 0.1), 1e-8);
  EXPECT_LT(std::abs(tr.psi.back() + 0.2), 1e-8);
}

// How far the output of the step at t0 has gone towards its new set-point at t0 (fraction of
// the step): without preview the first move on it comes at t0 and shows at t0 + Ts.
double moved_at_step(const Trace& tr, const Setpoint& from, const Setpoint& to) {
  const bool pitch = to.theta != from.theta;
  const auto& y = pitch ? tr.theta : tr.psi;
  const std::size_t k = std::size_t(std::lround(to.t / 0.05));
  return (y[k] - (pitch ? from.theta : from.psi)) / (pitch ? to.theta - from.theta : to.psi - from.psi);
}

// Set-point preview (y_sp(k+1..k+p) in f of eq 22): the rig moves before each step, and
// tracks the schedule with less integrated squared error than the paper's held y_sp.
void expect_preview_tracks_better(const std::function<RigState(const RigState&, const Eigen::Vector2d&)>& plant) {
  MpcTuning previewing;
  previewing.preview = true;
  const Trace held = fly(MpcTuning{}, kTwoStep, 60, plant), ahead = fly(previewing, kTwoStep, 60, plant);
  const double ise_held = integrated_squared_error(held, 0.05), ise_ahead = integrated_squared_error(ahead, 0.05);
  EXPECT_LT(ise_ahead, 0.8 * ise_held) << "ISE with preview " << ise_ahead << ", without " << ise_held;
  for (std::size_t i = 1; i < kTwoStep.size(); ++i) {
    SCOPED_TRACE("step at " + std::to_string(kTwoStep[i].t));
    EXPECT_GT(moved_at_step(ahead, kTwoStep[i - 1], kTwoStep[i]), 0.05);
    EXPECT_LT(std::abs(moved_at_step(held, kTwoStep[i - 1], kTwoStep[i])), 0.01);
  }
}

TEST(Mpc, PreviewMovesBeforeEachStepAndLowersTheTrackingErrorOnTheLinearPlant) {
  expect_preview_tracks_better(linear_sample);
}
TEST(Mpc, PreviewMovesBeforeEachStepAndLowersTheTrackingErrorOnTheNonlinearPlant) {
  expect_preview_tracks_better(nonlinear_sample);
}

// A constant preview is the paper's f: the recursion of form_qp equals F_sp y_sp (eq 22).
TEST(Mpc, AConstantPreviewFormsThePapersGradient) {
  IncrementalMpc<double> mpc;
  MpcTuning t;
  t.prediction_horizon = 200;
  t.control_horizon = 10;
  ASSERT_TRUE(mpc.configure(paper_model(), t));
  const auto qps = read_qp_file(test::qp_file_path());
  std::vector<Eigen::Vector2d> preview(200);
  for (std::size_t i = 0; i < qps.size(); i += 7) {
    mpc.form_qp(qps[i].xi, qps[i].ysp, qps[i].uprev);
    const Eigen::VectorXd held = mpc.gradient();
    std::fill(preview.begin(), preview.end(), qps[i].ysp);
    mpc.form_qp(qps[i].xi, preview.data(), qps[i].uprev);
    EXPECT_LT((mpc.gradient() - held).cwiseAbs().maxCoeff(), 1e-9 * (1 + held.cwiseAbs().maxCoeff())) << "qp " << i;
  }
}

// The pre-filter (the paper's suggestion): a unit-gain second-order filter per axis, designed
// from a rise time, whose step has that 10-90 % rise time and, critically damped, no overshoot.
TEST(Prefilter, DesignedFromARiseTimeHasThatRiseTimeAndNoOvershoot) {
  PrefilterSettings s;
  s.rise_time[0] = 2.0;
  s.natural_frequency[1] = 3.0;
  s.damping[1] = 0.5;
  Prefilter f;
  f.configure(s, 0.01);
  Prefilter::State z = Prefilter::at_rest(Eigen::Vector2d::Zero());
  std::vector<double> t, r0, r1;
  for (int k = 0; k < 3000; ++k) {
    const Eigen::Vector2d r = f.step(z, Eigen::Vector2d(1, 1));
    t.push_back((k + 1) * 0.01);
    r0.push_back(r(0));
    r1.push_back(r(1));
  }
  const StepMetrics m0 = step_metrics({"theta", 0, 30, 0, 1}, t, r0), m1 = step_metrics({"psi", 0, 30, 0, 1}, t, r1);
  EXPECT_NEAR(m0.rise_time, 2.0, 0.011);
  EXPECT_LT(m0.overshoot, 1e-9);
  EXPECT_NEAR(r0.back(), 1.0, 1e-9);
  // zeta 0.5: the textbook overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 16.3 %
  EXPECT_NEAR(m1.overshoot, 16.3, 0.1);
  EXPECT_NEAR(unit_rise_time(1.0), 3.3579, 1e-3);  // critically damped, wn = 1
}

TEST(Mpc, ThePrefilterTakesTheOvershootOfTheTwoStepTestBelow2PercentWithARiseUnder4s) {
  PrefilterSettings filter;
  filter.rise_time[0] = 3.2;
  filter.damping[0] = 1.3;
  const Trace tr = fly(MpcTuning{}, kTwoStep, 60, nonlinear_sample, filter);
  for (std::size_t i = 1; i < kTwoStep.size(); ++i) {
    const bool pitch = kTwoStep[i].theta != kTwoStep[i - 1].theta;
    const double end = i + 1 < kTwoStep.size() ? kTwoStep[i + 1].t : 60;
    const StepMetrics m = step_metrics({pitch ? "theta" : "psi", kTwoStep[i].t, end, pitch ? kTwoStep[i - 1].theta : kTwoStep[i - 1].psi,
                                        pitch ? kTwoStep[i].theta : kTwoStep[i].psi},
                                       tr.t, pitch ? tr.theta : tr.psi);
    SCOPED_TRACE("step at " + std::to_string(kTwoStep[i].t));
    EXPECT_LT(m.overshoot, 2.0);
    EXPECT_LT(m.rise_time, 4.0);
  }
}

TEST(Mpc, LargeStepsDriveTheConstraintsAndEveryCommandRespectsThem) {
  MpcTuning tuning;
  tuning.Q[0] = tuning.Q[1] = 500;  // aggressive: the rate limit and the 0 % bound become active
  const Trace tr = fly(tuning, {{0, 0, 0}, {1, 0.5, -1.0}, {15, -0.3, 1.0}}, 30, nonlinear_sample);
  EXPECT_GT(tr.active_samples, 10);
  EXPECT_LE(tr.max_du, 5);  // exactly: the control law projects onto the limits
  for (int i = 0; i < 2; ++i) {
    EXPECT_GE(tr.min_u[i], 0);
    EXPECT_LE(tr.max_u[i], 100);
  }
  EXPECT_LT(std::abs(tr.theta.back() + 0.3), 5e-3);
  EXPECT_LT(std::abs(tr.psi.back() - 1.0), 5e-3);
}

// The projection of the control law: whatever is wanted, the result meets both limits of
// eq (24) exactly in the arithmetic of the scalar type (|u - u_prev| <= du_max included, where
// u_prev +- du_max rounds), and a wanted u that meets them is left as it is.
template <typename Scalar>
void expect_rate_limit_exact() {
  ActuatorLimits<Scalar> limits;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> prev(0, 100), wanted(-50, 150), rate(1e-3, 20);
  using Input = typename ActuatorLimits<Scalar>::Input;
  for (int n = 0; n < 200000; ++n) {
    limits.du_max = Input::Constant(Scalar(n % 2 ? 5.0 : rate(rng)));
    const Input u_prev(Scalar(prev(rng)), Scalar(prev(rng))), w(Scalar(wanted(rng)), Scalar(wanted(rng)));
    const Input u = limits.rate_limit(w, u_prev);
    ASSERT_TRUE(limits.within_limits(u, u_prev)) << "u_prev " << u_prev.transpose() << " wanted " << w.transpose();
    if (limits.within_limits(w, u_prev)) {
      ASSERT_EQ(u, w);
    }
  }
}

TEST(ActuatorLimits, TheProjectionMeetsBothLimitsExactlyInDoubleAndInFloat) {
  expect_rate_limit_exact<double>();
  expect_rate_limit_exact<float>();
}

TEST(Mpc, ANonOptimalSolveHoldsThePreviousInputClippedToTheBounds) {
  IncrementalMpc<double> mpc;
  ASSERT_TRUE(mpc.configure(paper_model(), MpcTuning{}));
  const Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
  const auto& step = mpc.step(xi, Eigen::Vector2d(0.2, 0), Eigen::Vector2d(130, 50));  // infeasible
  EXPECT_EQ(step.status, QpStatus::infeasible);
  EXPECT_EQ(step.u, Eigen::Vector2d(100, 50));
}

TEST(Mpc, RejectsHorizonsOutOfRange) {
  IncrementalMpc<double> mpc;
  MpcTuning t;
  t.control_horizon = kMaxControlHorizon + 1;
  EXPECT_FALSE(mpc.configure(paper_model(), t));
  t.control_horizon = 5;
  t.prediction_horizon = 4;
  EXPECT_FALSE(mpc.configure(paper_model(), t));
  t.prediction_horizon = 50;
  t.R[0] = -1;
  t.Q[0] = t.Q[1] = 0;
  EXPECT_FALSE(mpc.configure(paper_model(), t));  // H indefinite
}

TEST(Mpc, SinglePrecisionAgreesWithDouble) {
  IncrementalMpc<double> mpc_d;
  IncrementalMpc<float> mpc_f;
  ASSERT_TRUE(mpc_d.configure(paper_model(), MpcTuning{}));
  MpcTuning tf;
  tf.qp.feasibility_tolerance = 1e-5;  // float rounding
  ASSERT_TRUE(mpc_f.configure(paper_model(), tf));
  const auto qps = read_qp_file(test::qp_file_path());
  double worst = 0;
  for (const QpRecord& qp : qps) {
    const auto& sd = mpc_d.step(qp.xi, qp.ysp, qp.uprev);
    const auto& sf = mpc_f.step(qp.xi.cast<float>(), qp.ysp.cast<float>(), qp.uprev.cast<float>());
    ASSERT_EQ(sf.status, QpStatus::optimal) << "qp " << qp.index;
    worst = std::max(worst, (sd.du - sf.du.cast<double>()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 2e-3);  // % of motor signal; float has ~7 digits on |f| up to 1e3
}

}  // namespace
}  // namespace heli
