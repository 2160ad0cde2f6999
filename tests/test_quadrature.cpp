// The software x4 quadrature decoder of the pitch encoder: every valid transition in both
// directions, illegal transitions counted, and the exact count at the highest edge rate the pitch
// axis can produce, with the pin interrupt's latency modelled.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "heli/firmware/quadrature.hpp"
#include "heli/model/nonlinear_model.hpp"

namespace heli::fw {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kCountsPerRev = 4096;                       // FirmwareConfig::encoder_counts_per_rev
constexpr double kCountsPerRad = kCountsPerRev / (2 * kPi);
constexpr double kPitchStop = 0.6981317007977318;        // rad, the rig's stops (+-40 deg)

// Pin levels at count n with A leading B for +1: states 00, 10, 11, 01 (A, B).
struct Pins {
  bool a, b;
};
Pins pins_at(long n) {
  static constexpr Pins kCycle[4] = {{false, false}, {true, false}, {true, true}, {false, true}};
  return kCycle[((n % 4) + 4) % 4];
}

TEST(QuadratureDecoder, EveryValidTransitionCountsOneInItsDirection) {
  for (long start = 0; start < 4; ++start) {
    for (const int direction : {+1, -1}) {
      QuadratureDecoder d;
      d.reset(pins_at(start).a, pins_at(start).b);
      const Pins next = pins_at(start + direction);
      d.update(next.a, next.b);
      EXPECT_EQ(d.count(), direction) << "from state " << start;
      EXPECT_EQ(d.illegal_transitions(), 0u);
    }
  }
}

TEST(QuadratureDecoder, LongRunsInBothDirectionsCountExactly) {
  QuadratureDecoder d;
  d.reset(false, false);
  long n = 0;
  for (int i = 0; i < 1001; ++i) {
    const Pins p = pins_at(++n);
    d.update(p.a, p.b);
  }
  EXPECT_EQ(d.count(), 1001);
  for (int i = 0; i < 3000; ++i) {
    const Pins p = pins_at(--n);
    d.update(p.a, p.b);
  }
  EXPECT_EQ(d.count(), -1999);
  EXPECT_EQ(d.illegal_transitions(), 0u);
}

TEST(QuadratureDecoder, NoChangeIsNoStep) {
  QuadratureDecoder d;
  d.reset(true, false);
  for (int i = 0; i < 5; ++i) d.update(true, false);  // spurious interrupts, or a cancelled glitch
  EXPECT_EQ(d.count(), 0);
  EXPECT_EQ(d.illegal_transitions(), 0u);
}

TEST(QuadratureDecoder, BothPinsChangingIsCountedAsIllegalAndLeavesTheCount) {
  QuadratureDecoder d;
  d.reset(false, false);
  d.update(true, true);    // 00 -> 11
  d.update(false, false);  // 11 -> 00
  d.update(false, true);   // 00 -> 01: -1, valid
  d.update(true, false);   // 01 -> 10
  d.update(false, true);   // 10 -> 01
  EXPECT_EQ(d.count(), -1);
  EXPECT_EQ(d.illegal_transitions(), 4u);
  const Pins p = pins_at(-2);  // 01 -> 11 continues the -1 direction
  d.update(p.a, p.b);
  EXPECT_EQ(d.count(), -2);
}

// Edge times of an encoder following theta(t), from fine RK4 steps of the rig.
struct Trajectory {
  std::vector<double> t, counts;  // counts = theta * counts/rad, at each step
  double max_rate = 0;            // rad/s
};

// The fastest the pitch axis goes: full pitch thrust from the lower stop to the upper one, with
// Quanser's inertia (J_eq_p = 0.0384, ten times less than the paper's printed value: see MODEL.md).
Trajectory fastest_pitch_swing() {
  RigParameters p;
  p.J_eq_p = 0.0384;
  RigState x;
  x.theta = -kPitchStop;
  Trajectory tr;
  const double h = 2e-6;
  for (double t = 0; x.theta < kPitchStop && t < 5; t += h) {
    tr.t.push_back(t);
    tr.counts.push_back(x.theta * kCountsPerRad);
    tr.max_rate = std::max(tr.max_rate, std::abs(x.theta_dot));
    x = rk4_step(p, x, {100.0, 0.0}, h);
  }
  return tr;
}

struct Edge {
  double t;
  long n;  // count after the edge
};
std::vector<Edge> edges_of(const Trajectory& tr) {
  std::vector<Edge> out;
  long n = long(std::floor(tr.counts.front()));
  for (std::size_t i = 1; i < tr.t.size(); ++i) {
    const long m = long(std::floor(tr.counts[i]));
    while (m != n) {  // one edge per count crossed, interpolated within the step
      const int direction = m > n ? 1 : -1;
      n += direction;
      const double level = direction > 0 ? double(n) : double(n + 1);  // where floor() changes
      const double f = (level - tr.counts[i - 1]) / (tr.counts[i] - tr.counts[i - 1]);
      out.push_back({tr.t[i - 1] + f * (tr.t[i] - tr.t[i - 1]), n});
    }
  }
  return out;
}

// The pin interrupt: it starts at the first pending edge (or when the previous one ends), reads
// both pins `latency` s later, which also clears every edge flagged until then, and takes
// 2 x latency in all.
QuadratureDecoder decode_with_latency(const std::vector<Edge>& edges, long n0, double latency) {
  QuadratureDecoder d;
  d.reset(pins_at(n0).a, pins_at(n0).b);
  double busy_until = -1;
  std::size_t i = 0;
  while (i < edges.size()) {
    const double start = std::max(edges[i].t, busy_until);
    const double read = start + latency;
    while (i < edges.size() && edges[i].t <= read) ++i;
    const long n = edges[i - 1].n;
    d.update(pins_at(n).a, pins_at(n).b);
    busy_until = start + 2 * latency;
  }
  return d;
}

TEST(QuadratureDecoder, CountsExactlyAtTheHighestEdgeRateOfThePitchAxis) {
  const Trajectory tr = fastest_pitch_swing();
  const std::vector<Edge> edges = edges_of(tr);
  ASSERT_GT(edges.size(), 100u);
  double min_gap = 1;
  for (std::size_t i = 1; i < edges.size(); ++i) min_gap = std::min(min_gap, edges[i].t - edges[i - 1].t);
  const double edge_rate = tr.max_rate * kCountsPerRad;
  std::printf("pitch swing stop to stop at full thrust: %.2f rad/s peak, %.0f edges/s, closest edges %.1f us apart, "
              "%zu edges\n",
              tr.max_rate, edge_rate, min_gap * 1e6, edges.size());
  const long n0 = long(std::floor(tr.counts.front())), n1 = edges.back().n;
  // 2 us (240 cycles at 120 MHz) from an edge to the pin read is far above the interrupt's real
  // latency (12 cycles of entry plus a few instructions: it has the highest priority).
  const QuadratureDecoder d = decode_with_latency(edges, n0, 2e-6);
  EXPECT_EQ(d.count(), n1 - n0);
  EXPECT_EQ(d.illegal_transitions(), 0u);
  EXPECT_GT(min_gap, 4 * 2e-6) << "the pitch axis outruns the assumed interrupt latency";
}

TEST(QuadratureDecoder, EdgesFasterThanTheInterruptAreCountedAsIllegal) {
  // Constant speed, one edge every 10 us; an interrupt that reads 15 us after the edge sees two
  // steps at once now and then: those are counted, not silently lost.
  std::vector<Edge> edges;
  for (long n = 1; n <= 1000; ++n) edges.push_back({n * 10e-6, n});
  const QuadratureDecoder d = decode_with_latency(edges, 0, 15e-6);
  EXPECT_GT(d.illegal_transitions(), 0u);
  EXPECT_LT(d.count(), 1000);
  const QuadratureDecoder fast_enough = decode_with_latency(edges, 0, 4e-6);
  EXPECT_EQ(fast_enough.count(), 1000);
  EXPECT_EQ(fast_enough.illegal_transitions(), 0u);
}

}  // namespace
}  // namespace heli::fw
