// heli_qemu_bench.elf: one IncrementalMpc<float>::step per state of the shared QP file
// (tests/data/mpc_qps.txt), timed with SysTick. Run under `-icount shift=0`: one instruction per
// ns of virtual time and SysTick at 25 MHz, so 1 tick = 40 instructions (resolution +-40).
// Prints median and worst case per set and overall; exits 0, or 1 if any step was not optimal.
#include <cmath>

#include "../common/format.hpp"
#include "../common/runtime.hpp"
#include "heli/controller/incremental_mpc.hpp"
#include "mpc_qp_cases.hpp"
#include "mps2.hpp"

namespace {

using Mpc = heli::IncrementalMpc<float>;
constexpr std::uint32_t kInstructionsPerTick = 1'000'000'000u / heli::mps2::kSysClockHz;  // 40

Mpc g_mpc;
std::uint32_t g_ticks[2][heli::bench::kQpCaseCount];
int g_count[2] = {0, 0};

void print(const char* s) { heli::mps2::uart_puts(s); }
void print_int(std::int64_t v) {
  char b[24];
  heli::rt::format_int(b, v);
  print(b);
}
void print_fixed(double v, int decimals) {
  char b[40];
  heli::rt::format_fixed(b, v, decimals);
  print(b);
}

void sort(std::uint32_t* a, int n) {  // insertion sort: n <= 801, once
  for (int i = 1; i < n; ++i)
    for (int j = i; j > 0 && a[j - 1] > a[j]; --j) {
      const std::uint32_t t = a[j];
      a[j] = a[j - 1];
      a[j - 1] = t;
    }
}

void report(const char* name, std::uint32_t* ticks, int n) {
  sort(ticks, n);
  print(name);
  print(": n=");
  print_int(n);
  if (n > 0) {
    print(" median=");
    print_int(std::int64_t(ticks[n / 2]) * kInstructionsPerTick);
    print(" worst=");
    print_int(std::int64_t(ticks[n - 1]) * kInstructionsPerTick);
    print(" best=");
    print_int(std::int64_t(ticks[0]) * kInstructionsPerTick);
  }
  print(" instructions\r\n");
}

}  // namespace

int main() {
  heli::mps2::uart_init(false);
  heli::mps2::systick_free_running();
  print("heli_qemu_bench: IncrementalMpc<float>::step on ");
  print_int(heli::bench::kQpCaseCount);
  print(" states of mpc_qps.txt\r\n");

  const heli::RigParameters params;
  const heli::MpcTuning tuning;  // Ts 0.05, p 50, m 5, Q 1.2, R 1, 0..100 %, |du| <= 5: the file's
  std::uint32_t t0 = heli::mps2::systick_now();
  const bool configured =
      g_mpc.configure(heli::incremental_model(heli::zoh_discretize(heli::continuous_model(params), tuning.Ts)), tuning);
  const std::uint32_t configure_ticks = heli::mps2::systick_elapsed(t0, heli::mps2::systick_now());
  if (!configured) {
    print("configure failed\r\n");
    return 2;
  }
  print("configure: ");
  print_int(std::int64_t(configure_ticks) * kInstructionsPerTick);
  print(" instructions (double precision, once at start-up)\r\n");

  int not_optimal = 0, max_iterations = 0;
  double max_du_error = 0, max_cost_error = 0;
  std::uint32_t overhead = 0;
  {
    t0 = heli::mps2::systick_now();
    overhead = heli::mps2::systick_elapsed(t0, heli::mps2::systick_now());
  }
  for (int k = 0; k < heli::bench::kQpCaseCount; ++k) {
    const heli::bench::QpCase& c = heli::bench::kQpCases[k];
    Mpc::IncrementalState xi;
    for (int i = 0; i < heli::kIncrementalStates; ++i) xi(i) = c.xi[i];
    const Mpc::Output ysp(c.ysp[0], c.ysp[1]);
    const Mpc::Input uprev(c.uprev[0], c.uprev[1]);
    __asm volatile("" ::: "memory");
    t0 = heli::mps2::systick_now();
    const Mpc::Step& s = g_mpc.step(xi, ysp, uprev);
    const std::uint32_t t1 = heli::mps2::systick_now();
    __asm volatile("" ::: "memory");
    const std::uint32_t ticks = heli::mps2::systick_elapsed(t0, t1) - overhead;
    g_ticks[c.set][g_count[c.set]++] = ticks;
    if (s.status != heli::QpStatus::optimal) {
      ++not_optimal;
      print("not optimal: qp ");
      print_int(k);
      print(" status ");
      print(heli::to_string(s.status));
      print("\r\n");
      continue;
    }
    if (s.iterations > max_iterations) max_iterations = s.iterations;
    for (int i = 0; i < 2; ++i) {
      const double e = std::fabs(double(s.du(i)) - double(c.x0[i]));
      if (e > max_du_error) max_du_error = e;
    }
    const double ce = std::fabs(double(s.cost) - double(c.obj)) / (1.0 + std::fabs(double(c.obj)));
    if (ce > max_cost_error) max_cost_error = ce;
  }

  static std::uint32_t all[heli::bench::kQpCaseCount];
  int n = 0;
  for (int set = 0; set < 2; ++set)
    for (int i = 0; i < g_count[set]; ++i) all[n++] = g_ticks[set][i];
  report("closed_loop", g_ticks[0], g_count[0]);
  report("random", g_ticks[1], g_count[1]);
  report("all", all, n);
  print("max QP iterations: ");
  print_int(max_iterations);
  print("\r\nmax |du(k) - reference| (%): ");
  print_fixed(max_du_error, 6);
  print("\r\nmax relative cost error: ");
  print_fixed(max_cost_error, 6);
  print("\r\nnot optimal: ");
  print_int(not_optimal);
  print("\r\nstack used: ");
  print_int(heli::rt::stack_size_bytes() - heli::rt::stack_free_bytes());
  print(" of ");
  print_int(heli::rt::stack_size_bytes());
  print(" bytes\r\n");
  print(not_optimal == 0 ? "RESULT: PASS\r\n" : "RESULT: FAIL\r\n");
  return not_optimal == 0 ? 0 : 1;
}
