// The dual active-set solver against certified optima, and its KKT conditions on random QPs of
// the MPC's shape, degenerate cases and infeasible problems.
#include <gtest/gtest.h>

#include <random>

#include "heli/controller/qp_solver.hpp"
#include "qp_test_support.hpp"

namespace heli {
namespace {

using Solver = DualActiveSetQp<double, 20, 20>;

// KKT residuals of the solver's last solution, computed independently of its internals:
// multipliers from its active set, slacks from the problem data.
test::KktReport kkt(const Solver& s, const Eigen::MatrixXd& H, const Eigen::MatrixXd& A,
                    const Eigen::VectorXd& f, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
                    const Eigen::VectorXd& lbA, const Eigen::VectorXd& ubA) {
  const int n = int(H.rows());
  const Eigen::VectorXd x = s.x();
  test::KktReport r;
  Eigen::VectorXd g = H * x + f;
  const Eigen::VectorXd Ax = A * x;
  for (int k = 0; k < s.active_count(); ++k) {
    const int c = s.active_constraint(k), i = c >> 1;
    const double sign = (c & 1) ? -1 : 1, lambda = s.multiplier(k);
    const double slack = i < n ? (c & 1 ? ub(i) - x(i) : x(i) - lb(i))
                               : (c & 1 ? ubA(i - n) - Ax(i - n) : Ax(i - n) - lbA(i - n));
    r.dual = std::max(r.dual, -lambda);
    r.complementarity = std::max(r.complementarity, std::abs(lambda * slack));
    if (i < n)
      g(i) -= lambda * sign;
    else
      g -= lambda * sign * A.row(i - n).transpose();
  }
  r.stationarity = g.cwiseAbs().maxCoeff();
  for (int i = 0; i < n; ++i) r.primal = std::max({r.primal, lb(i) - x(i), x(i) - ub(i)});
  for (int i = 0; i < A.rows(); ++i) r.primal = std::max({r.primal, lbA(i) - Ax(i), Ax(i) - ubA(i)});
  return r;
}

// The MPC's constraint shape: cumulative sums of each input over the control horizon.
Eigen::MatrixXd cumulative_rows(int m) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * m, 2 * m);
  for (int j = 0; j < m; ++j)
    for (int l = 0; l <= j; ++l)
      for (int i = 0; i < 2; ++i) A(2 * j + i, 2 * l + i) = 1;
  return A;
}

TEST(QpSolver, ReproducesEveryCertifiedOptimumOfTheSharedFile) {
  const auto qps = read_qp_file(test::qp_file_path());
  ASSERT_EQ(qps.size(), 801u);
  Solver solver;
  ASSERT_TRUE(solver.configure(qps[0].H, qps[0].A));
  int with_active = 0;
  for (const QpRecord& qp : qps) {
    ASSERT_EQ(solver.solve(qp.f, qp.lb, qp.ub, qp.lbA, qp.ubA), QpStatus::optimal) << "qp " << qp.index;
    EXPECT_LT((solver.x() - qp.x).cwiseAbs().maxCoeff(), 1e-9) << "qp " << qp.index;
    EXPECT_NEAR(solver.objective(), qp.obj, 1e-9 * std::max(1.0, std::abs(qp.obj))) << "qp " << qp.index;
    with_active += solver.active_count() > 0;
  }
  EXPECT_GT(with_active, 200);  // the random set does exercise the active set
}

TEST(QpSolver, WarmStartFromThePreviousActiveSetNeedsNoIteration) {
  const auto qps = read_qp_file(test::qp_file_path());
  Solver solver;
  ASSERT_TRUE(solver.configure(qps[0].H, qps[0].A));
  for (const QpRecord& qp : qps) {
    if ((qp.active.array() != 0).count() < 2) continue;
    ASSERT_EQ(solver.solve(qp.f, qp.lb, qp.ub, qp.lbA, qp.ubA), QpStatus::optimal);
    const int cold = solver.iterations();
    ASSERT_EQ(solver.solve(qp.f, qp.lb, qp.ub, qp.lbA, qp.ubA), QpStatus::optimal);
    EXPECT_GE(cold, 2);
    EXPECT_EQ(solver.iterations(), 0);
    EXPECT_LT((solver.x() - qp.x).cwiseAbs().maxCoeff(), 1e-9);
    return;
  }
  FAIL() << "no QP with two active constraints in the file";
}

TEST(QpSolver, KktConditionsHoldOnThousandsOfRandomQpsWithManyActiveConstraints) {
  std::mt19937 rng(42);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-1, 1);
  Solver solver;
  int total_active = 0, most_active = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const int m = 1 + trial % 10, n = 2 * m;
    const Eigen::MatrixXd T = Eigen::MatrixXd::NullaryExpr(3 * n, n, [&] { return normal(rng); });
    const Eigen::MatrixXd H = T.transpose() * T + 0.1 * Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd A = cumulative_rows(m);
    ASSERT_TRUE(solver.configure(H, A));
    const Eigen::VectorXd f = Eigen::VectorXd::NullaryExpr(n, [&] { return 200 * normal(rng); });
    const double du = 1 + 4 * (uniform(rng) + 1);
    const Eigen::VectorXd lb = Eigen::VectorXd::Constant(n, -du), ub = Eigen::VectorXd::Constant(n, du);
    const Eigen::VectorXd uprev = Eigen::VectorXd::NullaryExpr(n, [&] { return 50 + 50 * uniform(rng); });
    const Eigen::VectorXd lbA = -uprev, ubA = Eigen::VectorXd::Constant(n, 100) - uprev;
    ASSERT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::optimal) << "trial " << trial;
    const test::KktReport r = kkt(solver, H, A, f, lb, ub, lbA, ubA);
    const double scale = 1 + f.cwiseAbs().maxCoeff();
    EXPECT_LT(r.stationarity, 1e-10 * scale) << "trial " << trial;
    EXPECT_LT(r.primal, 1e-9 * 100) << "trial " << trial;
    EXPECT_LE(r.dual, 0.0) << "trial " << trial;
    EXPECT_LT(r.complementarity, 1e-9 * scale) << "trial " << trial;
    total_active += solver.active_count();
    most_active = std::max(most_active, solver.active_count());
  }
  EXPECT_GT(total_active, 4000 * 3);  // on average several active constraints per QP
  EXPECT_GE(most_active, 15);
}

class DegenerateQp : public ::testing::Test {
 protected:
  void SetUp() override {
    H = Eigen::MatrixXd::Identity(10, 10) + 0.2 * Eigen::MatrixXd::Ones(10, 10);
    A = cumulative_rows(5);
    lb = Eigen::VectorXd::Constant(10, -5);
    ub = Eigen::VectorXd::Constant(10, 5);
    ASSERT_TRUE(solver.configure(H, A));
  }
  void set_uprev(double pitch, double yaw) {
    lbA.resize(10);
    ubA.resize(10);
    for (int j = 0; j < 5; ++j) {
      lbA(2 * j) = -pitch, lbA(2 * j + 1) = -yaw;
      ubA(2 * j) = 100 - pitch, ubA(2 * j + 1) = 100 - yaw;
    }
  }
  void expect_kkt(const Eigen::VectorXd& f) {
    const test::KktReport r = kkt(solver, H, A, f, lb, ub, lbA, ubA);
    const double scale = 1 + f.cwiseAbs().maxCoeff();  // rounding grows with the gradient
    EXPECT_LT(r.stationarity, 1e-12 * scale);
    EXPECT_LT(r.primal, 1e-9);
    EXPECT_LE(r.dual, 0.0);
    EXPECT_LT(r.complementarity, 1e-9 * scale);
  }
  Solver solver;
  Eigen::MatrixXd H, A;
  Eigen::VectorXd lb, ub, lbA, ubA;
};

TEST_F(DegenerateQp, WeaklyActiveBoundsAtTheUnconstrainedMinimum) {
  set_uprev(50, 50);
  const Eigen::VectorXd target = Eigen::VectorXd::Constant(10, 5);  // exactly on every upper bound
  const Eigen::VectorXd f = -H * target;                            // zero multipliers
  ASSERT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::optimal);
  EXPECT_LT((solver.x() - target).cwiseAbs().maxCoeff(), 1e-9);
  expect_kkt(f);
}

TEST_F(DegenerateQp, EveryBoundActive) {
  set_uprev(50, 40);
  const Eigen::VectorXd f = Eigen::VectorXd::Constant(10, -1e4);
  ASSERT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::optimal);
  EXPECT_EQ(solver.active_count(), 10);
  EXPECT_LT((solver.x() - ub).cwiseAbs().maxCoeff(), 1e-9);
  expect_kkt(f);
}

TEST_F(DegenerateQp, RowsAndBoundsActiveTogether) {
  set_uprev(90, 2);  // pitch runs into 100 % after two steps, yaw into 0 % at once
  Eigen::VectorXd f(10);
  for (int j = 0; j < 5; ++j) f(2 * j) = -1e3, f(2 * j + 1) = 1e3;
  ASSERT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::optimal);
  const Eigen::VectorXd u = A * solver.x();
  EXPECT_NEAR(u(8), 10, 1e-9);  // u_pitch(k+4) = 100 %
  EXPECT_NEAR(u(9), -2, 1e-9);  // u_yaw(k+4) = 0 %
  expect_kkt(f);
}

TEST_F(DegenerateQp, PreviousInputOutsideTheBoundsButRecoverable) {
  set_uprev(103, -4);  // one rate-limited step brings both back inside
  const Eigen::VectorXd f = Eigen::VectorXd::Zero(10);
  ASSERT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::optimal);
  EXPECT_LE(103 + solver.x()(0), 100 + 1e-9);
  EXPECT_GE(-4 + solver.x()(1), -1e-9);
  expect_kkt(f);
}

TEST_F(DegenerateQp, InfeasibleProblemsAreReported) {
  set_uprev(120, 3);  // 120 % cannot come down to 100 % with |du| <= 5
  const Eigen::VectorXd f = Eigen::VectorXd::Zero(10);
  EXPECT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::infeasible);
  set_uprev(50, 50);
  Eigen::VectorXd crossed = lb;
  crossed(3) = 6;  // lb > ub
  EXPECT_EQ(solver.solve(f, crossed, ub, lbA, ubA), QpStatus::infeasible);
  EXPECT_EQ(solver.solve(f, lb, ub, lbA, ubA), QpStatus::optimal);  // and it recovers
}

TEST_F(DegenerateQp, IterationLimitIsAStatusNotASolution) {
  set_uprev(50, 40);
  Solver capped;
  QpSettings settings;
  settings.max_iterations = 3;
  ASSERT_TRUE(capped.configure(H, A, settings));
  EXPECT_EQ(capped.solve(Eigen::VectorXd::Constant(10, -1e4), lb, ub, lbA, ubA), QpStatus::iteration_limit);
}

TEST(QpSolver, RejectsAnIndefiniteHessianAndWrongSizes) {
  Solver solver;
  Eigen::MatrixXd H = Eigen::MatrixXd::Identity(4, 4);
  H(2, 2) = -1;
  EXPECT_FALSE(solver.configure(H, Eigen::MatrixXd::Zero(4, 4)));
  EXPECT_FALSE(solver.configure(Eigen::MatrixXd::Identity(4, 4), Eigen::MatrixXd::Zero(4, 3)));
  const Eigen::VectorXd v = Eigen::VectorXd::Zero(4);
  EXPECT_EQ(solver.solve(v, v, v, v, v), QpStatus::not_configured);
}

}  // namespace
}  // namespace heli
