// The model of MODEL.md §2-5: torque gains and trim, the linearisation against the Jacobian of
// eqs (1)-(2), and the zero-order-hold discretisation against a fine integration.
#include <gtest/gtest.h>

#include <random>

#include "heli/model/linear_model.hpp"
#include "heli/model/nonlinear_model.hpp"

namespace heli {
namespace {

TEST(Model, TorqueGainsTrimAndMatricesMatchModelMd) {
  const RigParameters p;
  const TorqueGains k = torque_gains(p);
  EXPECT_NEAR(k.kpp, 0.018251, 1e-6);
  EXPECT_NEAR(k.kpy, -0.0013470, 1e-7);
  EXPECT_NEAR(k.kyy, -0.0091822, 1e-7);
  EXPECT_NEAR(k.kyp, 0.0012061, 1e-7);
  const MotorSignals trim = trim_inputs(p);
  EXPECT_NEAR(trim.pitch, 27.16, 0.005);
  EXPECT_NEAR(trim.yaw, 3.57, 0.005);
  const LinearModel c = continuous_model(p);
  EXPECT_NEAR(c.A(2, 2), -0.259133, 1e-6);
  EXPECT_NEAR(c.A(3, 3), -2.217209, 1e-6);
  EXPECT_NEAR(c.B(2, 0), 0.0472953, 1e-7);
  EXPECT_NEAR(c.B(2, 1), -0.0034906, 1e-7);
  EXPECT_NEAR(c.B(3, 0), 0.0267415, 1e-7);
  EXPECT_NEAR(c.B(3, 1), -0.2035877, 1e-7);
}

TEST(Model, TrimHoldsTheNonlinearPlantStill) {
  const RigParameters p;
  RigState x;
  for (int i = 0; i < 10000; ++i) x = rk4_step(p, x, trim_inputs(p), 1e-3);
  EXPECT_LT(std::abs(x.theta), 1e-12);
  EXPECT_LT(std::abs(x.psi), 1e-12);
}

TEST(Model, LinearModelIsTheJacobianOfEqs1And2AtTheTrim) {
  const RigParameters p;
  const MotorSignals trim = trim_inputs(p);
  const LinearModel c = continuous_model(p);
  auto f = [&](const Eigen::Vector4d& x, const Eigen::Vector2d& u) {
    const RigState d = rig_derivative(p, {x(0), x(1), x(2), x(3)}, {u(0), u(1)});
    return Eigen::Vector4d(d.theta, d.psi, d.theta_dot, d.psi_dot);
  };
  const Eigen::Vector2d u0(trim.pitch, trim.yaw);
  const double h = 1e-6;
  for (int j = 0; j < 4; ++j) {
    const Eigen::Vector4d e = Eigen::Vector4d::Unit(j) * h;
    const Eigen::Vector4d column = (f(e, u0) - f(-e, u0)) / (2 * h);
    // Gravity's -m g l_cm sin(theta) term is zero at theta = 0; the rest must match exactly.
    EXPECT_LT((column - c.A.col(j)).cwiseAbs().maxCoeff(), 1e-8) << "A column " << j;
  }
  for (int j = 0; j < 2; ++j) {
    const Eigen::Vector2d e = Eigen::Vector2d::Unit(j) * h;
    const Eigen::Vector4d column = (f(Eigen::Vector4d::Zero(), u0 + e) - f(Eigen::Vector4d::Zero(), u0 - e)) / (2 * h);
    EXPECT_LT((column - c.B.col(j)).cwiseAbs().maxCoeff(), 1e-8) << "B column " << j;
  }
}

TEST(Model, ZeroOrderHoldMatchesAFineIntegration) {
  const RigParameters p;
  const LinearModel c = continuous_model(p);
  for (double Ts : {0.002, 0.05, 0.2}) {
    const LinearModel d = zoh_discretize(c, Ts);
    std::mt19937 rng(3);
    std::normal_distribution<double> n;
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector4d x0 = Eigen::Vector4d::NullaryExpr([&] { return n(rng); });
      const Eigen::Vector2d u = Eigen::Vector2d::NullaryExpr([&] { return 10 * n(rng); });
      Eigen::Vector4d x = x0;
      const int steps = 2000;
      const double h = Ts / steps;
      auto rate = [&](const Eigen::Vector4d& s) -> Eigen::Vector4d { return c.A * s + c.B * u; };
      for (int i = 0; i < steps; ++i) {
        const Eigen::Vector4d k1 = rate(x), k2 = rate(x + h / 2 * k1), k3 = rate(x + h / 2 * k2),
                              k4 = rate(x + h * k3);
        x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      }
      EXPECT_LT((d.A * x0 + d.B * u - x).cwiseAbs().maxCoeff(), 1e-12 * (1 + x.norm())) << "Ts " << Ts;
    }
  }
}

TEST(Model, IncrementalModelPropagatesDifferencesAndOutputs) {
  const LinearModel d = zoh_discretize(continuous_model(RigParameters{}), 0.05);
  const IncrementalModel inc = incremental_model(d);
  // Drive the absolute model and the incremental one with the same input increments.
  Eigen::Vector4d x_prev(0.1, -0.2, 0.3, 0.05), x = d.A * x_prev + d.B * Eigen::Vector2d(1, -2);
  Eigen::Vector2d u(1, -2);
  Eigen::Matrix<double, 6, 1> xi;
  xi << x - x_prev, d.C * x;
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector2d du(std::sin(k), std::cos(2 * k));
    u += du;
    const Eigen::Vector4d x_next = d.A * x + d.B * u;
    xi = inc.A * xi + inc.B * du;
    x_prev = x;
    x = x_next;
    EXPECT_LT((inc.C * xi - d.C * x).cwiseAbs().maxCoeff(), 1e-10);
  }
}

}  // namespace
}  // namespace heli
