// heli_qemu_horizons_m<M>.elf: how the cost of IncrementalMpc<float>::step grows with the horizons
// (issue 12). The MPC is sized for exactly m = HELI_HORIZON_M (every member; p is never stored),
// and for every sample time of HELI_HORIZON_TS_US and every p of HELI_HORIZON_P the image
//   - times configure() (double precision, once at start-up: O(p m^2)),
//   - flies the two-step test on the linear plant (eqs 3-4 discretized at Ts) with the set-point
//     held (the paper's, and the firmware's) and again with preview (O(p) per step),
//   - solves a fixed set of 500 states drawn in the operating range (the same for every point;
//     most make the rate and 0..100 % bounds bind),
// and prints one `point` line: instructions per step (median and worst) over the steps with no
// active constraint and over those with one, the stack high-water mark of configure() and of a
// step (the stack is painted before each), and QP iterations. Run under `-icount shift=0`: one
// SysTick tick = 40 instructions (resolution +-40). RESULT: PASS if every solve was optimal and
// configure() and the previewed step cost more at every larger p (both are O(p) by construction).
#include <algorithm>

#include "../common/format.hpp"
#include "../common/runtime.hpp"
#include "heli/controller/incremental_mpc.hpp"
#include "mps2.hpp"

#ifndef HELI_HORIZON_M
#error "HELI_HORIZON_M (the control horizon the image is sized for) must be defined"
#endif

namespace {

using Mpc = heli::IncrementalMpc<float, HELI_HORIZON_M>;
constexpr int kPs[] = {HELI_HORIZON_P};
constexpr int kTsUs[] = {HELI_HORIZON_TS_US};
constexpr int kMaxP = 1000;  // the config's limit of mpc.prediction_horizon
constexpr std::uint32_t kInstructionsPerTick = 1'000'000'000u / heli::mps2::kSysClockHz;  // 40
constexpr int kRandomStates = 500;
// The two-step test (heli's default scenario): (t, theta, psi) from t on, 60 s; at most its first
// kMaxSamples samples (at 2 ms: 6 s, the pitch step and 4 s after it), to bound the buffers.
constexpr double kSteps[][3] = {{0, 0, 0}, {2, 0.2, 0}, {17, 0, 0}, {32, 0, 0.3}, {47, 0, 0}};
constexpr double kDuration = 60;
constexpr int kMaxSamples = 3001;

// Instruction counts in ticks of 40 (a step stays far below 65535 ticks = 2.6 M instructions).
struct Samples {
  std::uint16_t ticks[kMaxSamples + kRandomStates];
  int n = 0;
  void add(std::uint32_t t) { ticks[n++] = std::uint16_t(t > 0xFFFF ? 0xFFFF : t); }
};
Samples g_free, g_bound;  // steps with no active constraint / with at least one
Mpc g_mpc;
Mpc::Output g_preview[kMaxP];
int g_not_optimal = 0, g_max_iterations = 0;
std::uint32_t g_overhead = 0;

void print(const char* s) { heli::mps2::uart_puts(s); }
void print_int(std::int64_t v) {
  char b[24];
  heli::rt::format_int(b, v);
  print(b);
}
void field(const char* name, std::int64_t v) {
  print(" ");
  print(name);
  print("=");
  print_int(v);
}

void sort(std::uint16_t* a, int n) {  // shell sort: n <= 3 501, a few times per point
  for (int gap = n / 2; gap > 0; gap /= 2)
    for (int i = gap; i < n; ++i)
      for (int j = i; j >= gap && a[j - gap] > a[j]; j -= gap) {
        const std::uint16_t t = a[j];
        a[j] = a[j - gap];
        a[j - gap] = t;
      }
}
// name_n, name_median, name_worst in instructions (median and worst 0 when n = 0); returns the
// median and empties the samples.
std::int64_t report(const char* name, Samples& s) {
  sort(s.ticks, s.n);
  char key[32];
  const auto put = [&](const char* suffix, std::int64_t v) {
    int k = 0;
    for (const char* c = name; *c;) key[k++] = *c++;
    for (const char* c = suffix; *c;) key[k++] = *c++;
    key[k] = 0;
    field(key, v);
  };
  const std::int64_t median = s.n ? std::int64_t(s.ticks[s.n / 2]) * kInstructionsPerTick : 0;
  put("_n", s.n);
  put("_median", median);
  put("_worst", s.n ? std::int64_t(s.ticks[s.n - 1]) * kInstructionsPerTick : 0);
  s.n = 0;
  return median;
}

std::uint32_t stack_used() { return heli::rt::stack_size_bytes() - heli::rt::stack_free_bytes(); }

// One timed step; `into` null: sorted into g_free or g_bound by its active set.
const Mpc::Step& timed_step(const Mpc::IncrementalState& xi, const Mpc::Output& ysp, const Mpc::Output* preview,
                            const Mpc::Input& u_prev, Samples* into) {
  __asm volatile("" ::: "memory");
  const std::uint32_t t0 = heli::mps2::systick_now();
  const Mpc::Step& s = preview ? g_mpc.step(xi, preview, u_prev) : g_mpc.step(xi, ysp, u_prev);
  const std::uint32_t t1 = heli::mps2::systick_now();
  __asm volatile("" ::: "memory");
  const std::uint32_t ticks = heli::mps2::systick_elapsed(t0, t1) - g_overhead;
  if (s.status != heli::QpStatus::optimal) ++g_not_optimal;
  if (s.iterations > g_max_iterations) g_max_iterations = s.iterations;
  if (!into) into = (s.active_lower | s.active_upper) ? &g_bound : &g_free;
  into->add(ticks);
  return s;
}

Mpc::Output setpoint(double t) {
  int i = 0;
  while (i + 1 < int(sizeof kSteps / sizeof kSteps[0]) && kSteps[i + 1][0] <= t) ++i;
  return Mpc::Output(float(kSteps[i][1]), float(kSteps[i][2]));
}

// The two-step test in closed loop on the linear plant x(k+1) = A x + B (u - trim) (double), the
// MPC seeing the exact incremental state [x(k) - x(k-1); y(k)].
void fly(const heli::LinearModel& plant, double Ts, int p, bool preview, Samples* into) {
  const heli::MotorSignals trim = heli::trim_inputs(heli::RigParameters{});
  const Eigen::Vector2d u_trim(trim.pitch, trim.yaw);
  Eigen::Vector2d u = u_trim;
  Eigen::Vector4d x = Eigen::Vector4d::Zero(), x_prev = x;
  const int samples = std::min(int(kDuration / Ts + 0.5) + 1, kMaxSamples);
  for (int k = 0; k < samples; ++k) {
    if (preview)
      for (int j = 1; j <= p; ++j) g_preview[j - 1] = setpoint((k + j) * Ts);
    Mpc::IncrementalState xi;
    for (int i = 0; i < heli::kStates; ++i) xi(i) = float(x(i) - x_prev(i));
    xi(4) = float(x(0));
    xi(5) = float(x(1));
    const Mpc::Step& s = timed_step(xi, setpoint(k * Ts), preview ? g_preview : nullptr, u.cast<float>(), into);
    u = s.u.cast<double>();
    x_prev = x;
    x = (plant.A * x + plant.B * (u - u_trim)).eval();
  }
}

// A fixed pseudo-random state in the ranges of the random set of tests/data/mpc_qps.txt: state
// increments, outputs, a set-point away from them and u(k-1) anywhere in 0..100 %.
struct Random {
  std::uint32_t s = 12345;
  float uniform(float lo, float hi) {
    s ^= s << 13;
    s ^= s >> 17;
    s ^= s << 5;
    return lo + (hi - lo) * float(s >> 8) * (1.0f / 16777216.0f);
  }
};
void solve_random_states(bool measure_stack, std::uint32_t* stack) {
  Random r;
  const float dx[4] = {0.05f, 0.1f, 0.1f, 0.25f}, y[2] = {0.5f, 1.0f};
  if (measure_stack) heli::rt::paint_stack();
  for (int k = 0; k < kRandomStates; ++k) {
    Mpc::IncrementalState xi;
    for (int i = 0; i < 4; ++i) xi(i) = r.uniform(-dx[i], dx[i]);
    for (int i = 0; i < 2; ++i) xi(4 + i) = r.uniform(-y[i], y[i]);
    const Mpc::Output ysp(xi(4) + r.uniform(-y[0], y[0]), xi(5) + r.uniform(-y[1], y[1]));
    const Mpc::Input u_prev(r.uniform(0, 100), r.uniform(0, 100));
    timed_step(xi, ysp, nullptr, u_prev, nullptr);
  }
  if (measure_stack) *stack = stack_used();
}

}  // namespace

int main() {
  heli::mps2::uart_init(false);
  heli::mps2::systick_free_running();
  {
    const std::uint32_t t0 = heli::mps2::systick_now();
    g_overhead = heli::mps2::systick_elapsed(t0, heli::mps2::systick_now());
  }
  print("heli_qemu_horizons: IncrementalMpc<float, ");
  print_int(HELI_HORIZON_M);
  print(">");
  field("mpc_bytes", sizeof(Mpc));
  field("bench_buffer_bytes", sizeof g_free + sizeof g_bound + sizeof g_preview);
  field("stack_bytes", heli::rt::stack_size_bytes());
  print("\r\n");

  bool grows = true;
  int not_optimal = 0;
  for (const int ts_us : kTsUs) {
    const double Ts = ts_us * 1e-6;
    const heli::LinearModel plant = heli::zoh_discretize(heli::continuous_model(heli::RigParameters{}), Ts);
    const heli::IncrementalModel model = heli::incremental_model(plant);
    std::int64_t last_configure = -1, last_preview = -1;
    for (const int p : kPs) {
      heli::MpcTuning tuning;  // the defaults (Q 1.2, R 1, 0..100 %, |du| <= 5 % per sample) but Ts, p, m
      tuning.Ts = Ts;
      tuning.prediction_horizon = p;
      tuning.control_horizon = HELI_HORIZON_M;
      heli::rt::paint_stack();
      const std::uint32_t t0 = heli::mps2::systick_now();
      const bool configured = g_mpc.configure(model, tuning);
      const std::int64_t configure =
          std::int64_t(heli::mps2::systick_elapsed(t0, heli::mps2::systick_now())) * kInstructionsPerTick;
      const std::uint32_t stack_configure = stack_used();
      if (!configured || p > kMaxP) {
        print("configure failed or p > 1000\r\n");
        return 2;
      }
      print("point");
      field("ts_us", ts_us);
      field("p", p);
      field("m", HELI_HORIZON_M);
      field("configure", configure);
      field("stack_configure", stack_configure);
      std::uint32_t stack_step = 0;
      solve_random_states(true, &stack_step);
      field("stack_step", stack_step);
      fly(plant, Ts, p, false, nullptr);
      report("free", g_free);
      report("bound", g_bound);
      fly(plant, Ts, p, true, &g_free);
      const std::int64_t preview = report("preview", g_free);
      field("max_iterations", g_max_iterations);
      field("not_optimal", g_not_optimal);
      print("\r\n");
      grows = grows && configure > last_configure && preview > last_preview;
      last_configure = configure;
      last_preview = preview;
      not_optimal += g_not_optimal;
      g_not_optimal = g_max_iterations = 0;
    }
  }
  const bool pass = not_optimal == 0 && grows;
  if (!grows) print("configure() or the previewed step did not cost more at a larger p\r\n");
  print(pass ? "RESULT: PASS\r\n" : "RESULT: FAIL\r\n");
  return pass ? 0 : 1;
}
