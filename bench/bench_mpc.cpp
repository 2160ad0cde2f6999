// The whole MPC step (gradient + bounds + solve + control law) on the states of the shared QP
// file, and the QP solve alone: `build/bench/bench_mpc`.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>

#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/qp_file.hpp"

namespace heli {
namespace {

const std::vector<QpRecord>& qps() {
  static const std::vector<QpRecord> all = read_qp_file(HELI_BENCH_QP_FILE);
  return all;
}

std::vector<const QpRecord*> qp_set(const std::string& set) {
  std::vector<const QpRecord*> out;
  for (const QpRecord& qp : qps())
    if (set == "all" || qp.set == set) out.push_back(&qp);
  return out;
}

template <typename Scalar>
void mpc_step(benchmark::State& state, const std::string& set) {
  IncrementalMpc<Scalar> mpc;
  MpcTuning tuning;
  if (sizeof(Scalar) == 4) tuning.qp.feasibility_tolerance = 1e-5;
  mpc.configure(incremental_model(zoh_discretize(continuous_model(RigParameters{}), 0.05)), tuning);
  struct Input {
    typename IncrementalMpc<Scalar>::IncrementalState xi;
    typename IncrementalMpc<Scalar>::Output ysp;
    typename IncrementalMpc<Scalar>::Input u_prev;
  };
  std::vector<Input> inputs;
  for (const QpRecord* qp : qp_set(set))
    inputs.push_back({qp->xi.cast<Scalar>(), qp->ysp.cast<Scalar>(), qp->uprev.cast<Scalar>()});
  std::size_t i = 0;
  for (auto _ : state) {
    const Input& in = inputs[i++ % inputs.size()];
    benchmark::DoNotOptimize(mpc.step(in.xi, in.ysp, in.u_prev).u);
  }
}

void BM_MpcStep_ClosedLoop(benchmark::State& s) { mpc_step<double>(s, "closed_loop"); }
void BM_MpcStep_Random(benchmark::State& s) { mpc_step<double>(s, "random"); }
void BM_MpcStepFloat_Random(benchmark::State& s) { mpc_step<float>(s, "random"); }
BENCHMARK(BM_MpcStep_ClosedLoop);
BENCHMARK(BM_MpcStep_Random);
BENCHMARK(BM_MpcStepFloat_Random);

// Each step timed on its own over every state of the file, in file order (the closed-loop run,
// then the random states), so the counters are the distribution of single steps.
void BM_MpcStepDistribution(benchmark::State& state) {
  IncrementalMpc<double> mpc;
  mpc.configure(incremental_model(zoh_discretize(continuous_model(RigParameters{}), 0.05)), MpcTuning{});
  const auto set = qp_set("all");
  std::vector<double> ns;
  ns.reserve(1 << 20);
  std::size_t i = 0;
  for (auto _ : state) {
    const QpRecord& qp = *set[i++ % set.size()];
    const typename IncrementalMpc<double>::IncrementalState xi = qp.xi;
    const typename IncrementalMpc<double>::Output ysp = qp.ysp;
    const typename IncrementalMpc<double>::Input u_prev = qp.uprev;
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(mpc.step(xi, ysp, u_prev).u);
    const auto t1 = std::chrono::steady_clock::now();
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
  }
  std::sort(ns.begin(), ns.end());
  state.counters["median_ns"] = ns[ns.size() / 2];
  state.counters["p99_ns"] = ns[std::size_t(0.99 * (ns.size() - 1))];
  state.counters["max_ns"] = ns.back();
}
BENCHMARK(BM_MpcStepDistribution);

}  // namespace
}  // namespace heli

BENCHMARK_MAIN();
