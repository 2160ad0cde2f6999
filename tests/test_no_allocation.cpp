// The control loop's math allocates nothing after configuration: every global operator new is
// counted while MPC steps, QP solves and estimator updates run.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/reference.hpp"
#include "heli/estimator/estimators.hpp"
#include "qp_test_support.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace heli {
namespace {

TEST(NoAllocation, MpcStepsWithAndWithoutPreviewReferencesAndEstimatorUpdatesAllocateNothing) {
  const auto qps = read_qp_file(test::qp_file_path());  // allocates, before counting
  IncrementalMpc<double> mpc;
  ASSERT_TRUE(mpc.configure(incremental_model(zoh_discretize(continuous_model(RigParameters{}), 0.05)), MpcTuning{}));
  DerivativeFilter<double> derivative;
  KalmanFilter<double> kalman;
  ASSERT_TRUE(derivative.configure(DerivativeFilterSettings{}, 0.05));
  ASSERT_TRUE(kalman.configure(RigParameters{}, KalmanSettings{}, 0.05));
  std::vector<IncrementalMpc<double>::IncrementalState> xi;
  std::vector<Eigen::Vector2d> ysp, uprev;
  for (const QpRecord& qp : qps) {
    xi.push_back(qp.xi);
    ysp.push_back(qp.ysp);
    uprev.push_back(qp.uprev);
  }
  // The reference with pre-filter and preview over p = 50, on a schedule of the two-step test.
  ReferenceTrajectory reference;
  PrefilterSettings filter;
  filter.rise_time[0] = 3.0;
  filter.natural_frequency[1] = 1.2;
  reference.configure(filter, 0.05, MpcTuning{}.prediction_horizon, true);
  reference.reset(Eigen::Vector2d::Zero());
  SetpointSchedule schedule;
  const double steps[][3] = {{0, 0, 0}, {2, 0.2, 0}, {17, 0, 0}, {32, 0, 0.3}, {47, 0, 0}};
  for (const auto& e : steps) schedule.add({e[0], e[1], e[2]}, 0, 0);
  derivative.reset(Eigen::Vector2d::Zero());
  kalman.reset(Eigen::Vector4d::Zero());

  const long before = g_allocations;
  double sink = 0;
  int active = 0;
  for (std::size_t i = 0; i < xi.size(); ++i) {
    const auto& step = mpc.step(xi[i], ysp[i], uprev[i]);
    sink += step.u(0);
    active += step.active_lower != 0 || step.active_upper != 0;
    sink += derivative.update(xi[i].tail<2>()).x(2);
    sink += kalman.update(xi[i].tail<2>(), uprev[i]).x(3);
    sink += reference.advance(schedule, 0.05 * double(i))(0);
    sink += mpc.step(xi[i], reference.preview(), uprev[i]).u(1);
  }
  EXPECT_EQ(g_allocations - before, 0);
  EXPECT_GT(active, 100);  // the active-set paths ran too
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace heli
