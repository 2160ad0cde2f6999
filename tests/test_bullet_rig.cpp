// The Bullet rig against the independent reference: RK4 of eqs (1)-(2) (MODEL.md §3), plus the
// rig's own behaviour (trim, pitch stops, option checks).
#include "heli/plant/bullet_rig.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace heli {
namespace {

constexpr double kRk4Step = 1e-4;   // s: 4th order, so its error is orders below Bullet's
constexpr double kCompare = 1e-3;   // s: inputs change and states are compared on this grid
constexpr double kDuration = 10.0;  // s

// Input schedule: u as a function of the compare-grid index (held for kCompare seconds).
using Schedule = std::function<MotorSignals(int)>;

struct Errors {
  double theta = 0, psi = 0;              // max |Bullet - RK4| over the run, rad
  double theta_range = 0, psi_range = 0;  // max |angle| of the reference, rad
  long long world_steps = 0;              // steps through Bullet's world (near a pitch stop)
};

Errors compare(const RigParameters& p, const RigOptions& opt, const Schedule& u) {
  BulletRig rig(p, opt, RigState{});
  RigState ref{};
  Errors e;
  const int n = static_cast<int>(std::lround(kDuration / kCompare));
  const int sub = static_cast<int>(std::lround(kCompare / kRk4Step));
  for (int i = 0; i < n; ++i) {
    const MotorSignals ui = u(i);
    rig.advance(ui, kCompare);
    for (int j = 0; j < sub; ++j) ref = rk4_step(p, ref, ui, kRk4Step);
    const RigState s = rig.state();
    e.theta = std::max(e.theta, std::abs(s.theta - ref.theta));
    e.psi = std::max(e.psi, std::abs(s.psi - ref.psi));
    e.theta_range = std::max(e.theta_range, std::abs(ref.theta));
    e.psi_range = std::max(e.psi_range, std::abs(ref.psi));
  }
  e.world_steps = rig.world_steps();
  std::printf("  dt=%g s: max |theta err| = %.3e rad, max |psi err| = %.3e rad "
              "(reference reaches |theta| %.3f, |psi| %.3f rad)\n",
              opt.physics_step, e.theta, e.psi, e.theta_range, e.psi_range);
  return e;
}

// (a) Trim, a -3 % pitch step at 1 s, a +2 % yaw step at 4 s.
// The pitch step is downwards on purpose: theta = 0 is where gravity's torque m g l_cm cos(theta)
// peaks, so any extra thrust (+3 %) is never balanced and the rig rotates over the top (16 rad in
// 10 s). With -3 % it settles where cos(theta) = 1 - 3 kpp / (m g l_cm), theta = -0.478 rad, a
// stable equilibrium inside the stops.
MotorSignals steps_schedule(const RigParameters& p, int i) {
  const MotorSignals trim = trim_inputs(p);
  const double t = i * kCompare;
  return {trim.pitch + (t >= 1.0 ? -3.0 : 0.0), trim.yaw + (t >= 4.0 ? 2.0 : 0.0)};
}

// (b) Piecewise-constant inputs, a new value every 0.5 s from a fixed LCG (not
// std::uniform_*_distribution, whose output is implementation-defined): pitch in trim-4..trim %,
// so that it swings between the stable equilibria theta = 0..-0.55 rad (above trim it would go
// over the top, see (a)), yaw in trim-3..trim+3 %.
std::vector<MotorSignals> random_sequence(const RigParameters& p) {
  const MotorSignals trim = trim_inputs(p);
  std::uint64_t s = 12345;
  auto next = [&s]() {  // uniform in [-1, 1)
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(s >> 11) / 4503599627370496.0 - 1.0;
  };
  std::vector<MotorSignals> seq;
  for (int k = 0; k < 20; ++k) seq.push_back({trim.pitch - 2.0 + 2.0 * next(), trim.yaw + 3.0 * next()});
  return seq;
}

// Tolerances at the 1 ms step. Bullet's semi-implicit Euler is first order: measured max errors
// over 10 s are 1.5e-4 rad (pitch) / 2.2e-4 rad (yaw) for (a) and 1.0e-4 / 1.6e-4 for (b), and
// exactly 10x less at 0.1 ms (TOOLCHAIN.md saw 1.7e-4 / 2.4e-3 on a larger yaw motion). The
// bounds are 2-2.5x the worst measured error: tight enough that a 1 % error in any one of
// J_eq_p, J_eq_y, B_p, B_y, l_cm, K_yp fails (RK4 vs RK4, that gives 1.2e-3..5.6e-2 rad on the
// affected axis, 5.9e-4 rad at least for J_eq_y), loose enough for rounding and platform
// differences. At 0.1 ms the error must drop at least 5x.
constexpr double kThetaTol = 3e-4;  // rad
constexpr double kPsiTol = 5e-4;    // rad
constexpr double kMinReduction = 5.0;

RigOptions comparison_options(double dt) {
  RigOptions o;
  o.physics_step = dt;
  o.pitch_stops = false;  // the reference has no stops
  return o;
}

TEST(BulletRig, MatchesRk4OnSteps) {
  const RigParameters p;
  const Schedule u = [&p](int i) { return steps_schedule(p, i); };
  const Errors coarse = compare(p, comparison_options(1e-3), u);
  const Errors fine = compare(p, comparison_options(1e-4), u);
  EXPECT_LT(coarse.theta, kThetaTol);
  EXPECT_LT(coarse.psi, kPsiTol);
  EXPECT_LT(fine.theta * kMinReduction, coarse.theta);
  EXPECT_LT(fine.psi * kMinReduction, coarse.psi);
}

TEST(BulletRig, MatchesRk4OnVaryingInputs) {
  const RigParameters p;
  const std::vector<MotorSignals> seq = random_sequence(p);
  const int per_value = static_cast<int>(std::lround(0.5 / kCompare));
  const Schedule u = [&seq, per_value](int i) { return seq[i / per_value]; };
  // Stops stay enabled here: the sequence keeps the reference inside them (checked below), so
  // the constraint must stay inactive and not disturb the free motion.
  RigOptions coarse_opt, fine_opt;
  fine_opt.physics_step = 1e-4;
  const Errors coarse = compare(p, coarse_opt, u);
  const Errors fine = compare(p, fine_opt, u);
  ASSERT_LT(coarse.theta_range, 0.9 * coarse_opt.pitch_stop) << "sequence hits the stops";
  // Clear of the stops, every step is the multibody's own: this comparison checks that path.
  EXPECT_EQ(coarse.world_steps, 0);
  EXPECT_EQ(fine.world_steps, 0);
  EXPECT_GT(coarse.theta_range, 0.1);  // both axes really swing
  EXPECT_GT(coarse.psi_range, 0.1);
  EXPECT_LT(coarse.theta, kThetaTol);
  EXPECT_LT(coarse.psi, kPsiTol);
  EXPECT_LT(fine.theta * kMinReduction, coarse.theta);
  EXPECT_LT(fine.psi * kMinReduction, coarse.psi);
}

TEST(BulletRig, TrimHoldsStill) {
  const RigParameters p;
  BulletRig rig(p, RigOptions{}, RigState{});
  rig.advance(trim_inputs(p), 5.0);
  EXPECT_NEAR(rig.time(), 5.0, 1e-12);
  const RigState s = rig.state();
  EXPECT_LT(std::abs(s.theta), 1e-6);
  EXPECT_LT(std::abs(s.psi), 1e-6);
}

// Max and min theta over a run with constant inputs, and the steps that went through the world.
struct Extremes {
  double lo = 0, hi = 0;
  long long world_steps = 0;
};

Extremes theta_extremes(const RigOptions& opt, const MotorSignals& u, double duration) {
  BulletRig rig(RigParameters{}, opt, RigState{});
  Extremes e;
  const long long n = std::llround(duration / opt.physics_step);
  for (long long i = 0; i < n; ++i) {
    rig.step(u);
    e.lo = std::min(e.lo, rig.state().theta);
    e.hi = std::max(e.hi, rig.state().theta);
  }
  e.world_steps = rig.world_steps();
  return e;
}

// Bullet's joint limit is a soft (Baumgarte-corrected) constraint: the link penetrates slightly
// only once it is violated, so the link overshoots by about one step of its impact speed
// (2.1 rad/s * 1 ms = 2.1 mrad measured at 100 %) and is pushed back over a few steps. 5 mrad
// (0.3 deg) covers that with margin; a missing or ignored limit overshoots by radians.
constexpr double kStopTol = 5e-3;  // rad

// The stops are Bullet's joint-limit constraint, solved in Bullet's world: the steps near a stop
// go through it, the swing towards the stop does not.
TEST(BulletRig, PitchStopsHold) {
  const RigOptions opt;
  const double yaw = trim_inputs(RigParameters{}).yaw;
  const long long steps = std::llround(5.0 / opt.physics_step);
  const Extremes up = theta_extremes(opt, {100.0, yaw}, 5.0);
  std::printf("  100 %%: max theta - stop = %.3e rad, %lld of %lld steps through the world\n",
              up.hi - opt.pitch_stop, up.world_steps, steps);
  EXPECT_LE(up.hi, opt.pitch_stop + kStopTol);
  EXPECT_GT(up.hi, opt.pitch_stop - kStopTol);  // it did reach the stop
  EXPECT_GT(up.world_steps, 0);
  EXPECT_LT(up.world_steps, steps);
  const Extremes down = theta_extremes(opt, {0.0, 0.0}, 5.0);
  std::printf("  0 %%: -stop - min theta = %.3e rad, %lld of %lld steps through the world\n",
              -opt.pitch_stop - down.lo, down.world_steps, steps);
  EXPECT_GE(down.lo, -opt.pitch_stop - kStopTol);
  EXPECT_LT(down.lo, -opt.pitch_stop + kStopTol);
  EXPECT_GT(down.world_steps, 0);
  EXPECT_LT(down.world_steps, steps);

  RigOptions free = opt;
  free.pitch_stops = false;
  EXPECT_GT(theta_extremes(free, {100.0, yaw}, 5.0).hi, opt.pitch_stop + 0.1);
  EXPECT_LT(theta_extremes(free, {0.0, 0.0}, 5.0).lo, -opt.pitch_stop - 0.1);
}

TEST(BulletRig, InvalidOptionsThrow) {
  const RigParameters p;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (double dt : {0.0, -1e-3, nan}) {
    RigOptions o;
    o.physics_step = dt;
    EXPECT_THROW(BulletRig(p, o, RigState{}), std::invalid_argument) << dt;
  }
  for (double stop : {0.0, -0.5, nan}) {
    RigOptions o;
    o.pitch_stop = stop;
    EXPECT_THROW(BulletRig(p, o, RigState{}), std::invalid_argument) << stop;
  }
  try {
    RigOptions o;
    o.physics_step = -2.0;
    BulletRig rig(p, o, RigState{});
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("physics_step"), std::string::npos) << e.what();
  }
  RigState outside;
  outside.theta = 1.0;
  EXPECT_THROW(BulletRig(p, RigOptions{}, outside), std::invalid_argument);
  BulletRig rig(p, RigOptions{}, RigState{});
  EXPECT_THROW(rig.advance(trim_inputs(p), -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace heli
