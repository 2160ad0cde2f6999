// The incremental MPC of section 3: the condensed QP against the shared file, the prediction
// (15)-(17) against a roll-out of the incremental model, and closed loops on the linear and the
// nonlinear plant (MODEL.md §7's reference figures, constraints, zero steady-state error).
#include <gtest/gtest.h>

#include <functional>
#include <random>

#include "heli/common/step_metrics.hpp"
#include "heli/controller/incremental_mpc.hpp"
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
  std::vector<double> t, theta, psi;
  double max_du = 0, min_u[2] = {1e9, 1e9}, max_u[2] = {-1e9, -1e9};
  int active_samples = 0;
};

// Closed loop with ideal state feedback: `advance` moves the plant one sample under u.
Trace fly(const MpcTuning& tuning, const std::vector<Setpoint>& schedule, double duration,
          const std::function<RigState(const RigState&, const Eigen::Vector2d&)>& advance) {
  IncrementalMpc<double> mpc;
  EXPECT_TRUE(mpc.configure(paper_model(tuning.Ts), tuning));
  const MotorSignals trim = trim_inputs(RigParameters{});
  Eigen::Vector2d u(trim.pitch, trim.yaw);
  RigState x, x_prev;
  Trace trace;
  const int samples = int(std::lround(duration / tuning.Ts));
  for (int k = 0; k <= samples; ++k) {
    const double t = k * tuning.Ts;
    Eigen::Vector2d ysp = Eigen::Vector2d::Zero();
    for (const auto& s : schedule)
      if (s.t <= t + 1e-9) ysp = {s.theta, s.psi};
    Eigen::Matrix<double, 6, 1> xi;
    xi << x.theta - x_prev.theta, x.psi - x_prev.psi, x.theta_dot - x_prev.theta_dot,
        x.psi_dot - x_prev.psi_dot, x.theta, x.psi;
    const auto& step = mpc.step(xi, ysp, u);
    EXPECT_EQ(step.status, QpStatus::optimal) << "t " << t;
    trace.t.push_back(t);
    trace.theta.push_back(x.theta);
    trace.psi.push_back(x.psi);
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

TEST(Mpc, ZeroSteadyStateErrorOnTheLinearPlant) {
  const LinearModel d = zoh_discretize(continuous_model(RigParameters{}), 0.05);
  const MotorSignals trim = trim_inputs(RigParameters{});
  const Trace tr = fly(MpcTuning{}, {{0, 0.1, -0.2}}, 30, [&](const RigState& x, const Eigen::Vector2d& u) {
    const Eigen::Vector4d s = d.A * Eigen::Vector4d(x.theta, x.psi, x.theta_dot, x.psi_dot) +
                              d.B * (u - Eigen::Vector2d(trim.pitch, trim.yaw));
    return RigState{s(0), s(1), s(2), s(3)};
  });
  EXPECT_LT(std::abs(tr.theta.back() - 0.1), 1e-8);
  EXPECT_LT(std::abs(tr.psi.back() + 0.2), 1e-8);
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
    if (limits.within_limits(w, u_prev)) ASSERT_EQ(u, w);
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
