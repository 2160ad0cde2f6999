// The derivative filter (paper sections 4-5) and the Kalman filter (beyond the paper) against the
// nonlinear plant of MODEL.md §3, integrated with RK4 at 1 ms inside each 50 ms sample, measured
// through a 4096-count encoder (angle rounded to q = 2 pi / 4096) plus Gaussian noise
// (std 2e-4 rad, fixed seed).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "heli/estimator/estimators.hpp"
#include "heli/model/nonlinear_model.hpp"

namespace heli {
namespace {

constexpr double kTs = 0.05;                          // s, MODEL.md §4
constexpr int kSubsteps = 50;                         // 1 ms RK4 steps per sample
constexpr double kPi = 3.14159265358979323846;
constexpr double kQuantum = 2.0 * kPi / 4096.0;      // rad, one encoder count
constexpr double kNoiseStd = 2e-4;                    // rad
constexpr double kSettle = 10.0;                      // s, errors are judged after this

// Box-Muller on mt19937 (whose output the standard fixes), so the run is the same with any
// standard library, unlike std::normal_distribution.
class Gaussian {
 public:
  explicit Gaussian(std::uint32_t seed) : gen_(seed) {}
  double operator()() {
    const double u1 = (gen_() + 0.5) / 4294967296.0, u2 = (gen_() + 0.5) / 4294967296.0;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
  }

 private:
  std::mt19937 gen_;
};

struct RigRun {
  std::vector<RigState> x;          // true state at sample k
  std::vector<MotorSignals> u;      // applied over [k, k+1)
  std::vector<Eigen::Vector2d> y;   // encoder angles at sample k
};

using InputAt = MotorSignals (*)(const RigParameters& model, double t);

RigRun simulate(const RigParameters& plant, const RigParameters& model, InputAt input, int samples,
                bool quantize = true) {
  RigRun r;
  Gaussian noise(20240607u);
  RigState x;  // at rest at theta = psi = 0
  for (int k = 0; k < samples; ++k) {
    const MotorSignals u = input(model, k * kTs);
    Eigen::Vector2d y(x.theta, x.psi);
    if (quantize) y = (y / kQuantum).array().round().matrix() * kQuantum;
    y(0) += kNoiseStd * noise();
    y(1) += kNoiseStd * noise();
    r.x.push_back(x);
    r.u.push_back(u);
    r.y.push_back(y);
    for (int i = 0; i < kSubsteps; ++i) x = rk4_step(plant, x, u, kTs / kSubsteps);
  }
  return r;
}

double square_wave(double f, double t) { return std::sin(2.0 * kPi * f * t) >= 0 ? 1.0 : -1.0; }

// Trim plus steps and sinusoids. Open loop the pitch is a pendulum below theta = 0 and diverges
// above it (more thrust than the gravity torque can hold), so the pitch input stays at or below
// the trim: Vm_p - trim in [-3, 0] % keeps theta in about [-0.5, 0] rad. The yaw input cancels
// the pitch motor's reaction torque and adds its own sinusoid and steps.
MotorSignals moving_input(const RigParameters& model, double t) {
  const MotorSignals trim = trim_inputs(model);
  const TorqueGains k = torque_gains(model);
  const double dp = -1.5 - 1.0 * std::sin(2.0 * kPi * 0.15 * t) + 0.5 * square_wave(0.05, t);
  const double dy = -(k.kyp / k.kyy) * dp + 1.5 * std::sin(2.0 * kPi * 0.2 * t) +
                    0.5 * square_wave(0.07, t);
  return {trim.pitch + dp, trim.yaw + dy};
}

struct Errors {
  double rate_rms[2] = {0, 0};
  double angle_rms[2] = {0, 0};
  double angle_max[2] = {0, 0};
};

// Runs either estimator (in Scalar) over the run; errors after kSettle. estimates[k] = x(k|k).
template <typename Scalar, typename Filter, typename Step>
Errors evaluate(const RigRun& r, Filter& f, Step step,
                std::vector<Eigen::Vector4d>* estimates = nullptr) {
  Errors e;
  int n = 0;
  for (std::size_t k = 0; k < r.y.size(); ++k) {
    const Estimate<Scalar>& est = step(f, k);
    const Eigen::Vector4d xe = est.x.template cast<double>();
    if (estimates) estimates->push_back(xe);
    if (k * kTs < kSettle) continue;
    const double truth[4] = {r.x[k].theta, r.x[k].psi, r.x[k].theta_dot, r.x[k].psi_dot};
    for (int i = 0; i < 2; ++i) {
      const double ea = xe(i) - truth[i], er = xe(2 + i) - truth[2 + i];
      e.angle_rms[i] += ea * ea;
      e.angle_max[i] = std::max(e.angle_max[i], std::abs(ea));
      e.rate_rms[i] += er * er;
    }
    ++n;
  }
  for (int i = 0; i < 2; ++i) {
    e.angle_rms[i] = std::sqrt(e.angle_rms[i] / n);
    e.rate_rms[i] = std::sqrt(e.rate_rms[i] / n);
  }
  return e;
}

template <typename Scalar>
Errors run_derivative_filter(const RigRun& r, const DerivativeFilterSettings& s,
                             std::vector<Eigen::Vector4d>* estimates = nullptr) {
  DerivativeFilter<Scalar> f;
  EXPECT_TRUE(f.configure(s, kTs));
  f.reset(r.y[0].cast<Scalar>());
  return evaluate<Scalar>(
      r, f,
      [&](DerivativeFilter<Scalar>& df, std::size_t k) -> const Estimate<Scalar>& {
        return df.update(r.y[k].cast<Scalar>());
      },
      estimates);
}

template <typename Scalar>
Errors run_kalman(const RigRun& r, const RigParameters& model, const KalmanSettings& s,
                  std::vector<Eigen::Vector4d>* estimates = nullptr) {
  KalmanFilter<Scalar> f;
  EXPECT_TRUE(f.configure(model, s, kTs));
  Eigen::Matrix<Scalar, kStates, 1> x0;
  x0 << Scalar(r.y[0](0)), Scalar(r.y[0](1)), Scalar(0), Scalar(0);
  f.reset(x0);
  const MotorSignals trim = trim_inputs(model);
  return evaluate<Scalar>(
      r, f,
      [&](KalmanFilter<Scalar>& kf, std::size_t k) -> const Estimate<Scalar>& {
        const MotorSignals u = k > 0 ? r.u[k - 1] : trim;  // at rest at the trim before k = 0
        Eigen::Matrix<Scalar, kInputs, 1> u_prev(Scalar(u.pitch), Scalar(u.yaw));
        return kf.update(r.y[k].cast<Scalar>(), u_prev);
      },
      estimates);
}

double combined(const double v[2]) { return std::sqrt(0.5 * (v[0] * v[0] + v[1] * v[1])); }

// ---------------------------------------------------------------------------------------------
// Derivative filter

TEST(DerivativeFilter, RejectsBadSettings) {
  DerivativeFilter<double> f;
  EXPECT_FALSE(f.configure({0.0, 0.7071}, kTs));
  EXPECT_FALSE(f.configure({-1.0, 0.7071}, kTs));
  EXPECT_FALSE(f.configure({10.0, 0.7071}, kTs));  // the Nyquist frequency at 20 Hz
  EXPECT_FALSE(f.configure({12.0, 0.7071}, kTs));
  EXPECT_FALSE(f.configure({3.0, 0.0}, kTs));
  EXPECT_FALSE(f.configure({3.0, -0.5}, kTs));
  EXPECT_FALSE(f.configure({3.0, 0.7071}, 0.0));
  EXPECT_FALSE(f.configure({3.0, 0.7071}, -0.05));
  EXPECT_FALSE(f.configure({std::numeric_limits<double>::quiet_NaN(), 0.7071}, kTs));
  EXPECT_FALSE(f.configure({3.0, std::numeric_limits<double>::quiet_NaN()}, kTs));
  EXPECT_FALSE(f.configured());
  EXPECT_TRUE(f.configure({9.9, 0.7071}, kTs));
  EXPECT_TRUE(f.configure(DerivativeFilterSettings{}, kTs));
  EXPECT_TRUE(f.configured());
}

TEST(DerivativeFilter, AtRestStaysAtRest) {
  DerivativeFilter<double> f;
  ASSERT_TRUE(f.configure(DerivativeFilterSettings{}, kTs));
  const Eigen::Vector2d y(0.2, -1.3);
  f.reset(y);
  for (int k = 0; k < 50; ++k) {
    const Estimate<double>& e = f.update(y);
    EXPECT_EQ(e.x(0), 0.2);  // the measured angle itself
    EXPECT_EQ(e.x(1), -1.3);
    // Rates and innovation stay at the rounding level of the designed coefficients.
    EXPECT_NEAR(e.x(2), 0.0, 1e-12);
    EXPECT_NEAR(e.x(3), 0.0, 1e-12);
    EXPECT_NEAR(e.innovation.norm(), 0.0, 1e-12);
  }
}

// Unit DC gain: after a step the filtered angle settles on it (innovation -> 0), the rate -> 0.
TEST(DerivativeFilter, StepSettlesWithUnitDcGain) {
  DerivativeFilter<double> f;
  ASSERT_TRUE(f.configure(DerivativeFilterSettings{}, kTs));
  f.reset(Eigen::Vector2d::Zero());
  const Eigen::Vector2d y(0.3, -0.2);
  Estimate<double> e{};
  for (int k = 0; k < 200; ++k) e = f.update(y);  // 10 s, >> 1/(zeta wn) = 75 ms
  EXPECT_NEAR(e.innovation(0), 0.0, 1e-12);
  EXPECT_NEAR(e.innovation(1), 0.0, 1e-12);
  EXPECT_NEAR(e.x(2), 0.0, 1e-12);
  EXPECT_NEAR(e.x(3), 0.0, 1e-12);
}

// The rate of a ramp of slope s converges to s, and the filtered angle lags the ramp by the
// low-pass's 2 zeta / wn (the continuous filter's ramp lag: the linear-hold discretisation is
// exact for ramps; a staircase ZOH would give the rate a gain of about 0.927 here).
TEST(DerivativeFilter, RampRateConvergesToSlope) {
  for (const DerivativeFilterSettings s :
       {DerivativeFilterSettings{}, DerivativeFilterSettings{1.0, 1.0},
        DerivativeFilterSettings{8.0, 0.4}}) {
    DerivativeFilter<double> f;
    ASSERT_TRUE(f.configure(s, kTs));
    const Eigen::Vector2d slope(0.4, -0.7);  // rad/s
    f.reset(Eigen::Vector2d::Zero());
    Estimate<double> e{};
    for (int k = 1; k <= 400; ++k) e = f.update(slope * (k * kTs));
    const double lag = 2.0 * s.damping / (2.0 * kPi * s.cutoff_hz);  // s
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(e.x(2 + i), slope(i), 1e-9) << "cutoff " << s.cutoff_hz;
      EXPECT_NEAR(e.innovation(i), slope(i) * lag, 1e-9) << "cutoff " << s.cutoff_hz;
    }
  }
}

// Lost measurements (a lossy link): the filter steps through the missing samples on angles
// interpolated over the gap, so a ramp's rate stays exact, as if nothing had been lost. Taking
// the next measurement as one sample later instead (the gap ignored) makes the rate jump by the
// gap's length.
TEST(DerivativeFilter, RampRateStaysExactThroughLostMeasurements) {
  DerivativeFilter<double> bridged, ignored;
  ASSERT_TRUE(bridged.configure(DerivativeFilterSettings{}, kTs));
  ASSERT_TRUE(ignored.configure(DerivativeFilterSettings{}, kTs));
  const Eigen::Vector2d slope(0.4, -0.7);  // rad/s
  bridged.reset(Eigen::Vector2d::Zero());
  ignored.reset(Eigen::Vector2d::Zero());
  double worst_bridged = 0, worst_ignored = 0;
  for (int k = 1; k <= 400; ++k) {
    const bool lost = k % 20 >= 17;  // 3 in every 20 lost in a row
    if (lost) continue;
    const int missed = k % 20 == 0 ? 3 : 0;
    const Estimate<double> b = bridged.update(slope * (k * kTs), missed);
    const Estimate<double> i = ignored.update(slope * (k * kTs));
    if (k < 200) continue;  // settled
    worst_bridged = std::max(worst_bridged, (b.x.tail<2>() - slope).cwiseAbs().maxCoeff());
    worst_ignored = std::max(worst_ignored, (i.x.tail<2>() - slope).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst_bridged, 1e-9);
  EXPECT_GT(worst_ignored, 0.1);  // what the bridge avoids
}

// ---------------------------------------------------------------------------------------------
// Kalman filter

TEST(KalmanFilter, RejectsBadSettings) {
  const RigParameters p;
  const KalmanSettings good;
  KalmanFilter<double> f;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(f.configure(p, good, 0.0));
  EXPECT_FALSE(f.configure(p, good, -kTs));
  EXPECT_FALSE(f.configure(p, good, nan));
  for (int field = 0; field < 3; ++field) {
    for (const double bad : {0.0, -1.0, nan}) {
      KalmanSettings s = good;
      (field == 0 ? s.acceleration_noise : field == 1 ? s.disturbance_noise : s.measurement_noise) =
          bad;
      EXPECT_FALSE(f.configure(p, s, kTs)) << "field " << field << " = " << bad;
    }
  }
  RigParameters singular = p;  // zero pitch inertia: A and B are not finite
  singular.J_eq_p = -p.m_heli * p.l_cm * p.l_cm;
  EXPECT_FALSE(f.configure(singular, good, kTs));
  EXPECT_FALSE(f.configured());
  EXPECT_TRUE(f.configure(p, good, kTs));
  EXPECT_TRUE(f.configured());
}

// The Riccati recursion converges well inside its cap and yields stable error dynamics
// (I - K C) A: every estimation error mode decays.
TEST(KalmanFilter, SteadyStateGainIsStabilising) {
  KalmanFilter<double> f;
  ASSERT_TRUE(f.configure(RigParameters{}, KalmanSettings{}, kTs));
  EXPECT_GT(f.riccati_iterations(), 1);
  EXPECT_LT(f.riccati_iterations(), KalmanFilter<double>::kMaxRiccatiIterations / 10);
  ASSERT_TRUE(f.gain().allFinite());

  // Stability of the error dynamics, checked through the interface: on an exact, noise-free
  // trajectory of the linear model, started from a wrong state, every error must decay to zero
  // (including the disturbance estimate, since this plant has none).
  const RigParameters p;
  const LinearModel d = zoh_discretize(continuous_model(p), kTs);
  const MotorSignals trim = trim_inputs(p);
  Eigen::Vector4d x = Eigen::Vector4d::Zero();
  Eigen::Vector4d x0_wrong;
  x0_wrong << 0.05, -0.05, 0.3, -0.3;
  f.reset(x0_wrong);
  double err = 0;
  for (int k = 0; k < 400; ++k) {
    const Eigen::Vector2d du(-1.0 * std::sin(0.3 * k), 0.5 * std::cos(0.2 * k));
    x = d.A * x + d.B * du;
    const Estimate<double>& e = f.update(x.head<2>(), Eigen::Vector2d(trim.pitch, trim.yaw) + du);
    err = (e.x - x).cwiseAbs().maxCoeff();
  }
  EXPECT_LT(err, 1e-9);
  EXPECT_LT(f.disturbance().cwiseAbs().maxCoeff(), 1e-8);
}

TEST(KalmanFilter, AtRestAtTrimStaysAtRest) {
  const RigParameters p;
  KalmanFilter<double> f;
  ASSERT_TRUE(f.configure(p, KalmanSettings{}, kTs));
  Eigen::Vector4d x0;
  x0 << 0.0, 0.7, 0.0, 0.0;
  f.reset(x0);
  const MotorSignals trim = trim_inputs(p);
  for (int k = 0; k < 100; ++k) {
    const Estimate<double>& e = f.update(x0.head<2>(), Eigen::Vector2d(trim.pitch, trim.yaw));
    EXPECT_LT((e.x - x0).cwiseAbs().maxCoeff(), 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------
// Both estimators on the same run of the nonlinear plant

class EstimatorsOnRig : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    run_ = new RigRun(simulate(RigParameters{}, RigParameters{}, moving_input, 1200));  // 60 s
  }
  static void TearDownTestSuite() {
    delete run_;
    run_ = nullptr;
  }
  static RigRun* run_;
};
RigRun* EstimatorsOnRig::run_ = nullptr;

TEST_F(EstimatorsOnRig, InputMovesBothAxesWithinRange) {
  double th_min = 0, th_max = 0, psi_min = 0, psi_max = 0, rate_max[2] = {0, 0};
  for (const RigState& x : run_->x) {
    th_min = std::min(th_min, x.theta);
    th_max = std::max(th_max, x.theta);
    psi_min = std::min(psi_min, x.psi);
    psi_max = std::max(psi_max, x.psi);
    rate_max[0] = std::max(rate_max[0], std::abs(x.theta_dot));
    rate_max[1] = std::max(rate_max[1], std::abs(x.psi_dot));
  }
  EXPECT_GT(th_min, -0.55);
  EXPECT_LT(th_max, 0.05);
  EXPECT_LT(th_min, -0.3);           // the pitch really moves
  EXPECT_GT(psi_max - psi_min, 0.3);  // and so does the yaw
  EXPECT_GT(rate_max[0], 0.1);
  EXPECT_GT(rate_max[1], 0.1);
}

// Bounds: the derivative filter's rate error has a noise floor of about
// sigma * sqrt(Ts wn^3 / (4 zeta)) = 4.9e-4 * 10.9 = 5.3e-3 rad/s for white measurement error
// (sigma^2 = q^2/12 + 2e-4^2; at rest the quantization error is constant, so the run's floor is
// lower) plus the 2 zeta/wn = 75 ms lag times the angular acceleration. Measured (defaults):
// 5.0e-3 (pitch) and 8.8e-3 (yaw, the faster axis) rad/s; bound 1.2e-2. Its angles are the
// measurements: error <= q/2 + 4 sigma_noise = 1.6e-3 rad.
TEST_F(EstimatorsOnRig, DerivativeFilterConverges) {
  const Errors e = run_derivative_filter<double>(*run_, DerivativeFilterSettings{});
  RecordProperty("df_rate_rms_pitch", std::to_string(e.rate_rms[0]));
  RecordProperty("df_rate_rms_yaw", std::to_string(e.rate_rms[1]));
  std::printf("derivative filter: rate RMS %.4g %.4g rad/s, angle RMS %.3g %.3g max %.3g %.3g\n",
              e.rate_rms[0], e.rate_rms[1], e.angle_rms[0], e.angle_rms[1], e.angle_max[0],
              e.angle_max[1]);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(e.rate_rms[i], 1.2e-2) << "axis " << i;
    EXPECT_LT(e.angle_max[i], kQuantum / 2 + 4 * kNoiseStd) << "axis " << i;
  }
}

// The model carries the rates between samples, so the Kalman filter averages the encoder's error
// instead of differentiating it. Measured (defaults): rate RMS 3.3e-3 / 2.7e-3 rad/s, angle RMS
// 3.7e-4 / 3.5e-4 rad, below the measurement's own 4.9e-4 rad; bounds 6e-3 rad/s and 4.5e-4 rad.
TEST_F(EstimatorsOnRig, KalmanFilterConverges) {
  const Errors e = run_kalman<double>(*run_, RigParameters{}, KalmanSettings{});
  RecordProperty("kf_rate_rms_pitch", std::to_string(e.rate_rms[0]));
  RecordProperty("kf_rate_rms_yaw", std::to_string(e.rate_rms[1]));
  std::printf("Kalman filter:     rate RMS %.4g %.4g rad/s, angle RMS %.3g %.3g max %.3g %.3g\n",
              e.rate_rms[0], e.rate_rms[1], e.angle_rms[0], e.angle_rms[1], e.angle_max[0],
              e.angle_max[1]);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(e.rate_rms[i], 6e-3) << "axis " << i;
    EXPECT_LT(e.angle_rms[i], 4.5e-4) << "axis " << i;
    EXPECT_LT(e.angle_max[i], kQuantum / 2 + 4 * kNoiseStd) << "axis " << i;
  }
}

// Same run, same measurements: the Kalman filter's rates are clearly better on each axis (measured
// ratio 0.66 pitch, 0.31 yaw) and overall (0.42).
TEST_F(EstimatorsOnRig, KalmanBeatsDerivativeFilterOnRates) {
  const Errors df = run_derivative_filter<double>(*run_, DerivativeFilterSettings{});
  const Errors kf = run_kalman<double>(*run_, RigParameters{}, KalmanSettings{});
  for (int i = 0; i < 2; ++i) EXPECT_LT(kf.rate_rms[i], 0.8 * df.rate_rms[i]) << "axis " << i;
  EXPECT_LT(combined(kf.rate_rms), 0.6 * combined(df.rate_rms));
}

// Measurements lost in bursts (k % 10 in {3, 4}: 20 %): the Kalman filter predicts through each
// gap with the model and the last applied input, and its errors after a gap stay near those of
// the full run (measured: rate RMS within 1.1x; bound 1.5x, angles within q/2 + 4 sigma). Fed the
// gap as if it were one sample, its rate error is several times larger.
TEST_F(EstimatorsOnRig, KalmanPredictsThroughLostMeasurements) {
  const RigParameters model;
  const Errors full = run_kalman<double>(*run_, model, KalmanSettings{});
  const MotorSignals trim = trim_inputs(model);
  const auto lossy = [&](bool predict) {
    KalmanFilter<double> f;
    EXPECT_TRUE(f.configure(model, KalmanSettings{}, kTs));
    f.reset(Eigen::Vector4d(run_->y[0](0), run_->y[0](1), 0, 0));
    Errors e;
    int n = 0, missed = 0;
    for (std::size_t k = 0; k < run_->y.size(); ++k) {
      if (k % 10 == 3 || k % 10 == 4) {
        ++missed;
        continue;
      }
      const MotorSignals u = k > 0 ? run_->u[k - 1] : trim;
      const Estimate<double>& est = f.update(run_->y[k], Eigen::Vector2d(u.pitch, u.yaw), predict ? missed : 0);
      missed = 0;
      if (k * kTs < kSettle) continue;
      const double truth[4] = {run_->x[k].theta, run_->x[k].psi, run_->x[k].theta_dot, run_->x[k].psi_dot};
      for (int i = 0; i < 2; ++i) {
        e.rate_rms[i] += std::pow(est.x(2 + i) - truth[2 + i], 2);
        e.angle_max[i] = std::max(e.angle_max[i], std::abs(est.x(i) - truth[i]));
      }
      ++n;
    }
    for (double& r : e.rate_rms) r = std::sqrt(r / n);
    return e;
  };
  const Errors predicted = lossy(true), ignored = lossy(false);
  std::printf("Kalman filter, 20 %% of measurements lost: rate RMS %.4g %.4g rad/s predicted through the gaps, "
              "%.4g %.4g with the gaps ignored, %.4g %.4g with none lost\n",
              predicted.rate_rms[0], predicted.rate_rms[1], ignored.rate_rms[0], ignored.rate_rms[1],
              full.rate_rms[0], full.rate_rms[1]);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(predicted.rate_rms[i], 1.5 * full.rate_rms[i]) << "axis " << i;
    EXPECT_LT(predicted.angle_max[i], kQuantum / 2 + 4 * kNoiseStd) << "axis " << i;
    EXPECT_GT(ignored.rate_rms[i], 2 * predicted.rate_rms[i]) << "axis " << i;
  }
}

// The same filters in float (the firmware) track the double ones. The coefficients are designed
// in double and rounded once; the state then carries float rounding of ~6e-8 relative per step,
// which the stable filters do not accumulate. Measured max differences over the run: derivative
// filter 2.8e-8 rad / 1.1e-6 rad/s, Kalman 6e-8 rad / 6.1e-7 rad/s; bounds 1e-6 rad (a thousandth
// of an encoder count) and 1e-5 rad/s (under 0.5 % of either estimator's own rate error).
TEST_F(EstimatorsOnRig, FloatAgreesWithDouble) {
  std::vector<Eigen::Vector4d> df_d, df_f, kf_d, kf_f;
  run_derivative_filter<double>(*run_, DerivativeFilterSettings{}, &df_d);
  run_derivative_filter<float>(*run_, DerivativeFilterSettings{}, &df_f);
  run_kalman<double>(*run_, RigParameters{}, KalmanSettings{}, &kf_d);
  run_kalman<float>(*run_, RigParameters{}, KalmanSettings{}, &kf_f);
  double df_max[2] = {0, 0}, kf_max[2] = {0, 0};  // [angles, rates]
  for (std::size_t k = 0; k < df_d.size(); ++k) {
    const Eigen::Vector4d a = (df_d[k] - df_f[k]).cwiseAbs(), b = (kf_d[k] - kf_f[k]).cwiseAbs();
    df_max[0] = std::max(df_max[0], a.head<2>().maxCoeff());
    df_max[1] = std::max(df_max[1], a.tail<2>().maxCoeff());
    kf_max[0] = std::max(kf_max[0], b.head<2>().maxCoeff());
    kf_max[1] = std::max(kf_max[1], b.tail<2>().maxCoeff());
  }
  std::printf("float vs double: deriv. filter %.2g rad %.2g rad/s, Kalman %.2g rad %.2g rad/s\n",
              df_max[0], df_max[1], kf_max[0], kf_max[1]);
  EXPECT_LT(df_max[0], 1e-6);
  EXPECT_LT(df_max[1], 1e-5);
  EXPECT_LT(kf_max[0], 1e-6);
  EXPECT_LT(kf_max[1], 1e-5);
}

// ---------------------------------------------------------------------------------------------
// Offset-free estimation under a model mismatch

// A constant input 2 % above the model's trim on pitch, the yaw motor cancelling the pitch
// motor's reaction torque: the plant (B_p * 1.3, K_pp * 0.9) swings down and settles near
// theta = -0.26 rad, while the model predicts a constant upward acceleration B(u - trim).
MotorSignals constant_input(const RigParameters& model, double) {
  const MotorSignals trim = trim_inputs(model);
  const TorqueGains k = torque_gains(model);
  const double pitch = trim.pitch + 2.0;
  return {pitch, -k.kyp * pitch / k.kyy};
}

// Run once with the encoder of the brief (quantized plus noise) and once with the noise alone. A
// still angle's quantization error is constant and unobservable, so with the encoder the estimate
// can only match the measurements' mean, i.e. the truth to within q/2 = 7.7e-4 rad: the
// steady-state error must stay below 1e-3 rad. Without quantization it must match the truth.
TEST(KalmanFilter, UnbiasedUnderModelMismatch) {
  const RigParameters model;
  RigParameters plant = model;
  plant.B_p *= 1.3;
  plant.K_pp *= 0.9;
  const MotorSignals u = constant_input(model, 0), trim = trim_inputs(model);
  const LinearModel c = continuous_model(model);
  // At rest the disturbance must cancel the model's predicted acceleration: d = -B (u - trim)
  // (B of MODEL.md §4, continuous): the disturbance state holds what the model gets wrong.
  const Eigen::Vector2d d_expected =
      -(c.B.bottomRows<2>() * Eigen::Vector2d(u.pitch - trim.pitch, u.yaw - trim.yaw));

  for (const bool quantize : {true, false}) {
    SCOPED_TRACE(quantize ? "quantized + noise" : "noise only");
    const RigRun r = simulate(plant, model, constant_input, 1200, quantize);  // 60 s
    KalmanFilter<double> f;
    ASSERT_TRUE(f.configure(model, KalmanSettings{}, kTs));
    f.reset(Eigen::Vector4d::Zero());
    constexpr int kWindow = 200;  // the last 10 s
    Eigen::Vector2d mean_err = Eigen::Vector2d::Zero(), mean_vs_meas = Eigen::Vector2d::Zero(),
                    mean_d = Eigen::Vector2d::Zero(), max_err = Eigen::Vector2d::Zero();
    double max_rate = 0;
    for (std::size_t k = 0; k < r.y.size(); ++k) {
      const Eigen::Vector2d u_prev =
          k > 0 ? Eigen::Vector2d(u.pitch, u.yaw) : Eigen::Vector2d(trim.pitch, trim.yaw);
      const Estimate<double>& e = f.update(r.y[k], u_prev);
      if (k + kWindow < r.y.size()) continue;
      const Eigen::Vector2d err = e.x.head<2>() - Eigen::Vector2d(r.x[k].theta, r.x[k].psi);
      mean_err += err / kWindow;
      mean_vs_meas += (e.x.head<2>() - r.y[k]) / kWindow;
      mean_d += f.disturbance() / kWindow;
      max_err = max_err.cwiseMax(err.cwiseAbs());
      max_rate = std::max(max_rate, e.x.tail<2>().cwiseAbs().maxCoeff());
    }
    std::printf("mismatch (%s): theta = %.4f rad, mean error %.2g %.2g rad (vs measured %.2g %.2g),"
                " max %.2g %.2g; d %.4f %.4f rad/s^2 (expected %.4f %.4f)\n",
                quantize ? "encoder" : "noise only", r.x.back().theta, mean_err(0), mean_err(1),
                mean_vs_meas(0), mean_vs_meas(1), max_err(0), max_err(1), mean_d(0), mean_d(1),
                d_expected(0), d_expected(1));
    EXPECT_NEAR(r.x.back().theta, -0.26, 0.02);  // the plant did move and settle
    EXPECT_LT(std::abs(r.x.back().theta_dot), 1e-3);
    for (int i = 0; i < 2; ++i) {
      EXPECT_LT(std::abs(mean_vs_meas(i)), 5e-5) << "axis " << i;  // no bias of its own
      if (quantize) {
        EXPECT_LT(std::abs(mean_err(i)), std::min(1e-3, kQuantum / 2 + 5e-5)) << "axis " << i;
        EXPECT_LT(max_err(i), kQuantum / 2 + 4 * kNoiseStd) << "axis " << i;
      } else {
        EXPECT_LT(std::abs(mean_err(i)), 1e-4) << "axis " << i;
        EXPECT_LT(max_err(i), 4 * kNoiseStd) << "axis " << i;
      }
      EXPECT_NEAR(mean_d(i), d_expected(i), 1e-3) << "axis " << i;
    }
    EXPECT_LT(max_rate, 5e-3);
  }
}

}  // namespace
}  // namespace heli
