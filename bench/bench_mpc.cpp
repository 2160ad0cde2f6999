// The whole MPC step (gradient + bounds + solve + control law) on the states of the shared QP
// file, and the QP solve alone per set: `build/bench/bench_mpc`.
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

// The QP solve alone, each solve timed on its own (steady_clock around solve(), its ~20 ns
// included), the set's QPs in file order, so each is warm-started from the one before it, as in a
// run. Counters: median, p99 and max over every solve, in us.
void qp_solve_distribution(benchmark::State& state, const std::string& name) {
  using Solver = DualActiveSetQp<double, kMaxDecisionVariables, kMaxDecisionVariables>;
  struct Problem {
    Solver::Vector f, lb, ub;
    Solver::RowVector lbA, ubA;
  };
  const auto set = qp_set(name);
  std::vector<Problem> problems;
  for (const QpRecord* qp : set) problems.push_back({qp->f, qp->lb, qp->ub, qp->lbA, qp->ubA});
  Solver solver;
  solver.configure(set[0]->H, set[0]->A);
  std::vector<double> us;
  us.reserve(1 << 20);
  std::size_t i = 0;
  for (auto _ : state) {
    const Problem& p = problems[i++ % problems.size()];
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(solver.solve(p.f, p.lb, p.ub, p.lbA, p.ubA));
    const auto t1 = std::chrono::steady_clock::now();
    if (us.size() < us.capacity()) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  std::sort(us.begin(), us.end());
  state.counters["median_us"] = us[us.size() / 2];
  state.counters["p99_us"] = us[std::size_t(0.99 * (us.size() - 1))];
  state.counters["max_us"] = us.back();
}
void BM_QpSolve_ClosedLoop(benchmark::State& s) { qp_solve_distribution(s, "closed_loop"); }
void BM_QpSolve_Random(benchmark::State& s) { qp_solve_distribution(s, "random"); }
BENCHMARK(BM_QpSolve_ClosedLoop);
BENCHMARK(BM_QpSolve_Random);

}  // namespace
}  // namespace heli

BENCHMARK_MAIN();
