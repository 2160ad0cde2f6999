// One physics step of the Bullet rig, clear of the pitch stops (the multibody stepped directly)
// and resting on a stop (through Bullet's world and its joint-limit constraint):
// `build/bench/bench_plant`. A lockstep sample is 50 such steps at the default 1 ms.
#include <benchmark/benchmark.h>

#include "heli/plant/bullet_rig.hpp"

namespace heli {
namespace {

void rig_step(benchmark::State& state, MotorSignals u) {
  const RigParameters p;
  BulletRig rig(p, RigOptions{}, RigState{});
  rig.advance(u, 2.0);  // at the stop by then, if u drives it there
  const long long world_before = rig.world_steps();
  long long steps = 0;
  for (auto _ : state) {
    rig.step(u);
    ++steps;
  }
  state.counters["world_share"] = double(rig.world_steps() - world_before) / double(steps);
}

// Trim with a little pitch below it: a slow swing towards theta = -0.1 rad, far from the stops.
void BM_BulletRigStep_ClearOfTheStops(benchmark::State& s) {
  const MotorSignals trim = trim_inputs(RigParameters{});
  rig_step(s, {trim.pitch - 0.1, trim.yaw + 1.0});
}
void BM_BulletRigStep_OnTheUpperStop(benchmark::State& s) { rig_step(s, {100.0, trim_inputs(RigParameters{}).yaw}); }
BENCHMARK(BM_BulletRigStep_ClearOfTheStops);
BENCHMARK(BM_BulletRigStep_OnTheUpperStop);

}  // namespace
}  // namespace heli

BENCHMARK_MAIN();
