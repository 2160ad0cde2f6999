// The run configuration: MODEL.md's defaults, YAML overrides, every class of error (each message
// must name the key and the value), describe_config()'s round trip, and the scenario.
#include "heli/config/config.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <string>
#include <unistd.h>

namespace heli {
namespace {

// The message of the ConfigError `f` throws, or "" (and a failure) if it throws none.
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no ConfigError thrown";
  return "";
}

std::string config_error(const std::string& yaml) {
  return error_of([&] { parse_config(yaml, "config.yaml"); });
}

std::string scenario_error(const std::string& yaml, const Config& config = default_config()) {
  return error_of([&] { parse_scenario(yaml, "scenario.yaml", config); });
}

// Written out field by field on purpose: it checks that the parameter table covers every field.
void expect_same_params(const RigParameters& a, const RigParameters& b) {
  EXPECT_EQ(a.m_heli, b.m_heli);
  EXPECT_EQ(a.l_cm, b.l_cm);
  EXPECT_EQ(a.l_p, b.l_p);
  EXPECT_EQ(a.l_y, b.l_y);
  EXPECT_EQ(a.K_pp, b.K_pp);
  EXPECT_EQ(a.K_yy, b.K_yy);
  EXPECT_EQ(a.K_py, b.K_py);
  EXPECT_EQ(a.K_yp, b.K_yp);
  EXPECT_EQ(a.B_p, b.B_p);
  EXPECT_EQ(a.B_y, b.B_y);
  EXPECT_EQ(a.J_eq_p, b.J_eq_p);
  EXPECT_EQ(a.J_eq_y, b.J_eq_y);
  EXPECT_EQ(a.g, b.g);
  EXPECT_EQ(a.motor_map_c, b.motor_map_c);
}

void expect_same(const Config& a, const Config& b) {
  expect_same_params(a.model, b.model);
  expect_same_params(a.plant.params, b.plant.params);
  EXPECT_EQ(a.plant.rig.physics_step, b.plant.rig.physics_step);
  EXPECT_EQ(a.plant.rig.pitch_stops, b.plant.rig.pitch_stops);
  EXPECT_EQ(a.plant.rig.pitch_stop, b.plant.rig.pitch_stop);
  EXPECT_EQ(a.plant.encoder_counts, b.plant.encoder_counts);
  EXPECT_EQ(a.plant.noise_std, b.plant.noise_std);
  EXPECT_EQ(a.plant.motor_lag, b.plant.motor_lag);
  EXPECT_EQ(a.plant.seed, b.plant.seed);
  EXPECT_EQ(a.plant.initial.theta, b.plant.initial.theta);
  EXPECT_EQ(a.plant.initial.psi, b.plant.initial.psi);
  EXPECT_EQ(a.plant.initial.theta_dot, b.plant.initial.theta_dot);
  EXPECT_EQ(a.plant.initial.psi_dot, b.plant.initial.psi_dot);
  EXPECT_EQ(a.mpc.Ts, b.mpc.Ts);
  EXPECT_EQ(a.mpc.prediction_horizon, b.mpc.prediction_horizon);
  EXPECT_EQ(a.mpc.control_horizon, b.mpc.control_horizon);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(a.mpc.Q[i], b.mpc.Q[i]);
    EXPECT_EQ(a.mpc.R[i], b.mpc.R[i]);
    EXPECT_EQ(a.mpc.u_min[i], b.mpc.u_min[i]);
    EXPECT_EQ(a.mpc.u_max[i], b.mpc.u_max[i]);
    EXPECT_EQ(a.mpc.du_max[i], b.mpc.du_max[i]);
  }
  EXPECT_EQ(a.mpc.qp.feasibility_tolerance, b.mpc.qp.feasibility_tolerance);
  EXPECT_EQ(a.mpc.qp.max_iterations, b.mpc.qp.max_iterations);
  EXPECT_EQ(a.estimator.kind, b.estimator.kind);
  EXPECT_EQ(a.estimator.derivative_filter.cutoff_hz, b.estimator.derivative_filter.cutoff_hz);
  EXPECT_EQ(a.estimator.derivative_filter.damping, b.estimator.derivative_filter.damping);
  EXPECT_EQ(a.estimator.kalman.acceleration_noise, b.estimator.kalman.acceleration_noise);
  EXPECT_EQ(a.estimator.kalman.disturbance_noise, b.estimator.kalman.disturbance_noise);
  EXPECT_EQ(a.estimator.kalman.measurement_noise, b.estimator.kalman.measurement_noise);
  EXPECT_EQ(a.setpoints.theta_min, b.setpoints.theta_min);
  EXPECT_EQ(a.setpoints.theta_max, b.setpoints.theta_max);
  EXPECT_EQ(a.setpoints.psi_min, b.setpoints.psi_min);
  EXPECT_EQ(a.setpoints.psi_max, b.setpoints.psi_max);
  EXPECT_EQ(a.command_timeout, b.command_timeout);
  EXPECT_EQ(a.estimate_timeout, b.estimate_timeout);
  EXPECT_EQ(a.duration, b.duration);
  EXPECT_EQ(a.dds.domain, b.dds.domain);
  EXPECT_EQ(a.dds.transport, b.dds.transport);
  EXPECT_EQ(a.dds.interfaces, b.dds.interfaces);
  EXPECT_EQ(a.dds.initial_peers, b.dds.initial_peers);
  EXPECT_EQ(a.dds.discovery_server, b.dds.discovery_server);
}

#define EXPECT_CONTAINS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

// --- defaults -------------------------------------------------------------------------------

TEST(Config, DefaultsAreModelMd) {
  const Config c = default_config();
  // §1 Table 1 and §2's motor map.
  EXPECT_EQ(c.model.m_heli, 1.317);
  EXPECT_EQ(c.model.l_cm, 0.038);
  EXPECT_EQ(c.model.l_p, 0.25);
  EXPECT_EQ(c.model.l_y, 0.20);
  EXPECT_EQ(c.model.K_pp, 9.013e-6);
  EXPECT_EQ(c.model.K_yy, -5.668e-6);
  EXPECT_EQ(c.model.K_py, -1.663e-7);
  EXPECT_EQ(c.model.K_yp, 1.489e-7);
  EXPECT_EQ(c.model.B_p, 0.1);
  EXPECT_EQ(c.model.B_y, 0.1);
  EXPECT_EQ(c.model.J_eq_p, 0.384);
  EXPECT_EQ(c.model.J_eq_y, 0.0432);
  EXPECT_EQ(c.model.g, 9.81);
  EXPECT_EQ(c.model.motor_map_c, 8100.0);
  // §2's trim follows from them.
  const MotorSignals trim = trim_inputs(c.model);
  EXPECT_NEAR(trim.pitch, 27.16, 0.005);
  EXPECT_NEAR(trim.yaw, 3.57, 0.005);
  // §3: no mismatch, 4096 counts, no noise, no lag, +-40 deg stops.
  expect_same_params(c.plant.params, c.model);
  EXPECT_EQ(c.plant.encoder_counts, 4096);
  EXPECT_EQ(c.plant.noise_std, 0.0);
  EXPECT_EQ(c.plant.motor_lag, 0.0);
  EXPECT_TRUE(c.plant.rig.pitch_stops);
  EXPECT_NEAR(c.plant.rig.pitch_stop, 40.0 * M_PI / 180.0, 1e-15);
  // §5: Ts = 0.05, p = 50, m = 5, Q = 1.2 I, R = I, 0..100 %, |du| <= 5.
  EXPECT_EQ(c.mpc.Ts, 0.05);
  EXPECT_EQ(c.mpc.prediction_horizon, 50);
  EXPECT_EQ(c.mpc.control_horizon, 5);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(c.mpc.Q[i], 1.2);
    EXPECT_EQ(c.mpc.R[i], 1.0);
    EXPECT_EQ(c.mpc.u_min[i], 0.0);
    EXPECT_EQ(c.mpc.u_max[i], 100.0);
    EXPECT_EQ(c.mpc.du_max[i], 5.0);
  }
  // §6: the paper's derivative filter.
  EXPECT_EQ(c.estimator.kind, EstimatorKind::derivative_filter);
  EXPECT_EQ(c.duration, 60.0);
  EXPECT_EQ(c.dds.domain, 0);
  EXPECT_NO_THROW(validate(c));
}

TEST(Config, EmptyDocumentGivesDefaults) {
  expect_same(parse_config("", "empty.yaml"), default_config());
  expect_same(parse_config("# only a comment\n", "empty.yaml"), default_config());
  expect_same(parse_config("mpc:\nplant:\n  mismatch:\n", "empty.yaml"), default_config());
}

// --- overrides ------------------------------------------------------------------------------

TEST(Config, PartialOverrideChangesOnlyWhatItNames) {
  const Config c = parse_config(
      "mpc:\n"
      "  prediction_horizon: 30\n"
      "  Q: [2, 3.5]\n"
      "estimator:\n"
      "  kind: kalman\n"
      "dds: {domain: 7}\n",
      "partial.yaml");
  Config expected = default_config();
  expected.mpc.prediction_horizon = 30;
  expected.mpc.Q[0] = 2;
  expected.mpc.Q[1] = 3.5;
  expected.estimator.kind = EstimatorKind::kalman;
  expected.dds.domain = 7;
  expect_same(c, expected);
}

TEST(Config, ModelOverrideAlsoMovesThePlantWithoutMismatch) {
  const Config c = parse_config("model: {J_eq_p: 0.0384}\n", "m.yaml");
  EXPECT_EQ(c.model.J_eq_p, 0.0384);
  EXPECT_EQ(c.plant.params.J_eq_p, 0.0384);  // plant.params = model, then mismatch
}

TEST(Config, MismatchAppliesToThePlantOnly) {
  // The mismatch is applied after model.*, whatever the order of the sections in the file.
  const Config c = parse_config(
      "plant:\n"
      "  mismatch: {J_eq_p: 0.0384, B_y: 0.12}\n"
      "model:\n"
      "  m_heli: 1.4\n",
      "mismatch.yaml");
  EXPECT_EQ(c.model.J_eq_p, 0.384);
  EXPECT_EQ(c.model.B_y, 0.1);
  EXPECT_EQ(c.model.m_heli, 1.4);
  EXPECT_EQ(c.plant.params.J_eq_p, 0.0384);
  EXPECT_EQ(c.plant.params.B_y, 0.12);
  EXPECT_EQ(c.plant.params.m_heli, 1.4);  // follows the model
  RigParameters expected = c.model;
  expected.J_eq_p = 0.0384;
  expected.B_y = 0.12;
  expect_same_params(c.plant.params, expected);
}

TEST(Config, LoadConfigFromAFile) {
  char path[] = "/tmp/heli_test_config_XXXXXX.yaml";
  const int fd = mkstemps(path, 5);
  ASSERT_GE(fd, 0);
  close(fd);
  {
    std::ofstream out(path);
    out << "mpc:\n  control_horizon: 3\nplant:\n  noise_std: 0.001\n";
  }
  const Config c = load_config(path);
  EXPECT_EQ(c.mpc.control_horizon, 3);
  EXPECT_EQ(c.plant.noise_std, 0.001);
  {
    std::ofstream out(path);
    out << "mpc:\n  control_horizon: 0\n";
  }
  const std::string e = error_of([&] { load_config(path); });
  EXPECT_EQ(e.rfind(path, 0), 0u) << e;  // starts with the file name
  EXPECT_CONTAINS(e, "mpc.control_horizon = 0");
  std::remove(path);
}

TEST(Config, MissingFile) {
  const std::string e = error_of([] { load_config("/nonexistent/heli.yaml"); });
  EXPECT_EQ(e.rfind("/nonexistent/heli.yaml: ", 0), 0u) << e;
  EXPECT_CONTAINS(e, "cannot read");
}

// --- errors: parsing ------------------------------------------------------------------------

TEST(ConfigErrors, MessagesStartWithTheOrigin) {
  const std::string e = error_of([] { parse_config("mpc: {Ts: -1}", "my_run.yaml"); });
  EXPECT_EQ(e.rfind("my_run.yaml: mpc.Ts = -1: ", 0), 0u) << e;
}

TEST(ConfigErrors, UnknownKeys) {
  EXPECT_CONTAINS(config_error("mpc: {Qq: [1, 1]}"), "config.yaml: unknown key 'mpc.Qq'");
  EXPECT_CONTAINS(config_error("mpc: {Qq: [1, 1]}"), "did you mean 'mpc.Q'");
  EXPECT_CONTAINS(config_error("mpcc: {Ts: 0.05}"), "unknown key 'mpcc'");
  EXPECT_CONTAINS(config_error("Ts: 0.05"), "did you mean 'mpc.Ts'");  // right key, wrong section
  EXPECT_CONTAINS(config_error("plant: {initial: {phi: 0}}"), "unknown key 'plant.initial.phi'");
  EXPECT_CONTAINS(config_error("plant: {mismatch: {Ts: 0.1}}"), "unknown key 'plant.mismatch.Ts'");
}

TEST(ConfigErrors, WrongShapes) {
  EXPECT_CONTAINS(config_error("mpc: 5"), "mpc = 5: must be a section");
  EXPECT_CONTAINS(config_error("[1, 2]"), "must be a map of sections");
  EXPECT_CONTAINS(config_error("mpc:\n  Ts: 0.05\n  Ts: 0.1\n"), "duplicate key 'mpc.Ts'");
}

TEST(ConfigErrors, NotANumber) {
  EXPECT_CONTAINS(config_error("mpc: {Ts: fast}"), "config.yaml: mpc.Ts = 'fast': not a number");
  EXPECT_CONTAINS(config_error("mpc: {Ts: [0.05]}"), "mpc.Ts = [0.05]: not a number");
  EXPECT_CONTAINS(config_error("mpc: {Ts: }"), "mpc.Ts = (empty): not a number");
}

TEST(ConfigErrors, NonFiniteNumbers) {
  EXPECT_CONTAINS(config_error("mpc: {Ts: .nan}"), "mpc.Ts = .nan: not a finite number");
  EXPECT_CONTAINS(config_error("model: {g: .inf}"), "model.g = .inf: not a finite number");
  EXPECT_CONTAINS(config_error("model: {K_py: -.inf}"), "model.K_py = -.inf: not a finite number");
  EXPECT_CONTAINS(config_error("model: {K_py: nan}"), "model.K_py = nan: not a finite number");
  EXPECT_CONTAINS(config_error("model: {K_py: 1e999}"), "model.K_py = 1e999: not a finite number");
  EXPECT_CONTAINS(config_error("mpc: {Q: [1, .nan]}"), "mpc.Q = [1, .nan]: q_psi is not a finite number");
}

TEST(ConfigErrors, Integers) {
  EXPECT_CONTAINS(config_error("mpc: {prediction_horizon: 50.5}"), "mpc.prediction_horizon = 50.5: not an integer");
  EXPECT_CONTAINS(config_error("mpc: {control_horizon: 2.5}"), "mpc.control_horizon = 2.5: not an integer");
  EXPECT_CONTAINS(config_error("plant: {seed: -1}"), "plant.seed = -1: not a valid integer");
  EXPECT_CONTAINS(config_error("dds: {domain: 1e10}"), "dds.domain = 1e10: not a valid integer");
  EXPECT_EQ(parse_config("mpc: {prediction_horizon: 4e1}", "c.yaml").mpc.prediction_horizon, 40);
}

TEST(ConfigErrors, PairsNeedExactlyTwoNumbers) {
  EXPECT_CONTAINS(config_error("mpc: {Q: [1.2]}"), "config.yaml: mpc.Q = [1.2]: needs exactly 2 numbers");
  EXPECT_CONTAINS(config_error("mpc: {R: [1, 1, 1]}"), "mpc.R = [1, 1, 1]: needs exactly 2 numbers");
  EXPECT_CONTAINS(config_error("mpc: {u_max: 100}"), "mpc.u_max = 100: needs exactly 2 numbers");
  EXPECT_CONTAINS(config_error("mpc: {du_max: [5, x]}"), "mpc.du_max = [5, 'x']: yaw is not a number");
}

// A value is quoted with its control and non-ASCII bytes escaped, and at most 200 of them.
TEST(ConfigErrors, AValueIsQuotedWithItsControlBytesEscaped) {
  const std::string e = config_error("estimator: {kind: \"\\e[2Jred\"}");
  EXPECT_CONTAINS(e, "estimator.kind = '\\x1b[2Jred': must be one of");
  EXPECT_EQ(e.find('\x1b'), std::string::npos) << e;
  EXPECT_CONTAINS(config_error("estimator: {kind: " + std::string(300, 'k') + "}"), "k'... (300 bytes): must be one of");
  // Also where a text of a list is named on its own.
  const std::string listed = config_error("dds: {interfaces: [10.0.0.2, \"\\e[2J10.0.0.1\"]}");
  EXPECT_CONTAINS(listed, "'\\x1b[2J10.0.0.1' is not an IPv4 address");
  EXPECT_EQ(listed.find('\x1b'), std::string::npos) << listed;
}

TEST(ConfigErrors, BoolsAndChoices) {
  EXPECT_CONTAINS(config_error("plant: {pitch_stops: 1}"), "plant.pitch_stops = 1: not a bool");
  EXPECT_CONTAINS(config_error("estimator: {kind: kf}"), "estimator.kind = 'kf': must be one of derivative_filter, kalman");
  EXPECT_FALSE(parse_config("plant: {pitch_stops: false}", "c.yaml").plant.rig.pitch_stops);
}

TEST(ConfigErrors, YamlSyntaxErrorsGiveTheLine) {
  const std::string e = config_error("mpc:\n  Ts: 0.05\n  Q: [1, 2\nplant: {}\n");
  EXPECT_CONTAINS(e, "config.yaml: line ");
  EXPECT_CONTAINS(e, "YAML syntax error");
  const std::string tab = config_error("mpc:\n  Ts: 0.05\n\tQ: [1, 2]\n");
  EXPECT_CONTAINS(tab, "line 3");
}

// A tree without end: showing the value in a message (or any walk of it) recursed until the stack
// overflowed (a crash). A shared anchor that is not its own container is fine; aliases that
// expand the document beyond reason are refused too.
TEST(ConfigErrors, AnAliasInsideItsOwnAnchorIsRefusedWithItsLine) {
  EXPECT_CONTAINS(config_error("&a [*a]"), "config.yaml: line 1: an alias refers to a node that contains it");
  EXPECT_CONTAINS(config_error("mpc: {Ts: 0.05}\nplant: &p\n  initial: {theta: *p}\n"), "line 2: an alias refers to a node");
  EXPECT_CONTAINS(scenario_error("duration: 5\nsetpoints: &s [*s]\n"), "scenario.yaml: line 2: an alias refers to a node that contains it");
  EXPECT_EQ(parse_config("mpc: {Q: &w [2, 3], R: *w}", "c.yaml").mpc.R[1], 3.0);
  // Aliases of aliases: 10^9 nodes from 9 lines, which every walk of it would visit.
  std::string laughs = "a: &a [x, x, x, x, x, x, x, x, x, x]\n";
  for (char c = 'b'; c <= 'i'; ++c) {
    laughs += std::string(1, c) + ": &" + c + " [";
    for (int i = 0; i < 10; ++i) laughs += std::string(i ? ", *" : "*") + char(c - 1);
    laughs += "]\n";
  }
  EXPECT_CONTAINS(config_error(laughs), "its aliases expand it to more than 100000 nodes");
}

// --- errors: ranges (one per rule class) ----------------------------------------------------

struct RangeCase {
  const char* yaml;
  const char* expected;  // key = value: rule
};

void PrintTo(const RangeCase& c, std::ostream* os) { *os << c.yaml; }

class ConfigRange : public ::testing::TestWithParam<RangeCase> {};

TEST_P(ConfigRange, NamesKeyValueAndRule) {
  const std::string e = config_error(GetParam().yaml);
  EXPECT_CONTAINS(e, std::string("config.yaml: ") + GetParam().expected);
}

INSTANTIATE_TEST_SUITE_P(
    Ranges, ConfigRange,
    ::testing::Values(
        RangeCase{"model: {m_heli: 0}", "model.m_heli = 0: must be > 0 kg"},
        RangeCase{"model: {l_cm: -0.01}", "model.l_cm = -0.01: must be > 0 m"},
        RangeCase{"model: {l_p: 0}", "model.l_p = 0: must be > 0"},
        RangeCase{"model: {J_eq_y: 0}", "model.J_eq_y = 0: must be > 0 kg.m^2"},
        RangeCase{"model: {B_p: -0.1}", "model.B_p = -0.1: must be >= 0"},
        RangeCase{"model: {g: 0}", "model.g = 0: must be > 0"},
        RangeCase{"model: {motor_map_c: -8100}", "model.motor_map_c = -8100: must be > 0"},
        RangeCase{"model: {K_pp: 0}", "model.K_pp = 0: must be > 0"},
        RangeCase{"model: {K_yy: 0}", "model.K_yy = 0: must be != 0"},
        RangeCase{"plant: {mismatch: {J_eq_p: -1}}", "plant.mismatch.J_eq_p = -1: must be > 0"},
        RangeCase{"mpc: {Ts: 0}", "mpc.Ts = 0: must be > 0 s"},
        RangeCase{"mpc: {control_horizon: 0}", "mpc.control_horizon = 0: must be in [1, 10]"},
        RangeCase{"mpc: {control_horizon: 11}", "mpc.control_horizon = 11: must be in [1, 10]"},
        RangeCase{"mpc: {prediction_horizon: 1001}", "mpc.prediction_horizon = 1001: must be in [1, 1000]"},
        RangeCase{"mpc: {prediction_horizon: 8, control_horizon: 9}",
                  "mpc.control_horizon = 9: must be <= mpc.prediction_horizon (8)"},
        RangeCase{"mpc: {Q: [1.2, 0]}", "mpc.Q = [1.2, 0]: q_psi must be > 0"},
        RangeCase{"mpc: {R: [-1, 1]}", "mpc.R = [-1, 1]: r_pitch must be > 0"},
        RangeCase{"mpc: {du_max: [5, 0]}", "mpc.du_max = [5, 0]: yaw must be in (0, 100]"},
        RangeCase{"mpc: {u_max: [100, 120]}", "mpc.u_max = [100, 120]: yaw must be in [0, 100] %"},
        RangeCase{"mpc: {u_min: [50, 0], u_max: [40, 100]}", "mpc.u_min = [50, 0]: pitch must be < mpc.u_max (40)"},
        RangeCase{"mpc: {u_max: [20, 100]}", "mpc.u_max = [20, 100]: the pitch trim input 27.16 %"},
        RangeCase{"mpc: {u_min: [0, 4]}", "mpc.u_min = [0, 4]: the yaw trim input 3.568 %"},
        RangeCase{"model: {K_yp: 0}", "mpc.u_min = [0, 0]: the yaw trim input 0 %"},
        RangeCase{"mpc: {qp: {feasibility_tolerance: 0.01}}",
                  "mpc.qp.feasibility_tolerance = 0.01: must be in (0, 0.001]"},
        RangeCase{"mpc: {qp: {feasibility_tolerance: 0}}", "mpc.qp.feasibility_tolerance = 0: must be in (0, 0.001]"},
        RangeCase{"mpc: {qp: {max_iterations: 0}}", "mpc.qp.max_iterations = 0: must be >= 1"},
        RangeCase{"mpc: {preview: 2}", "mpc.preview = 2: not a bool"},
        RangeCase{"prefilter: {natural_frequency: [-1, 0]}", "prefilter.natural_frequency = [-1, 0]: theta must be >= 0 rad/s"},
        RangeCase{"prefilter: {damping: [1, 0]}", "prefilter.damping = [1, 0]: psi must be in (0, 10]"},
        RangeCase{"prefilter: {rise_time: [3]}", "prefilter.rise_time = [3]: needs exactly 2 numbers [theta, psi]"},
        RangeCase{"prefilter: {rise_time: [2, 0], natural_frequency: [1, 0]}",
                  "prefilter.rise_time = [2, 0]: theta must be 0 when prefilter.natural_frequency is set"},
        RangeCase{"prefilter: {rise_time: [0, 0.05]}", "prefilter.rise_time = [0, 0.05]: psi must be 0 or >= 2 mpc.Ts (0.1 s)"},
        RangeCase{"prefilter: {natural_frequency: [70, 0]}",
                  "prefilter.natural_frequency = [70, 0]: theta gives wn = 70 rad/s, must be below the Nyquist frequency"},
        RangeCase{"plant: {physics_step: 0}", "plant.physics_step = 0: must be >= 1e-05 s"},
        RangeCase{"plant: {physics_step: 1e-7}", "plant.physics_step = 1e-07: must be >= 1e-05 s"},
        RangeCase{"plant: {physics_step: 0.1}", "plant.physics_step = 0.1: must be <= mpc.Ts (0.05)"},
        RangeCase{"plant: {physics_step: 0.003}",
                  "mpc.Ts = 0.05: must be an integer multiple of plant.physics_step (0.003)"},
        RangeCase{"plant: {pitch_stop: 0}", "plant.pitch_stop = 0: must be in (0, 1.57"},
        RangeCase{"plant: {pitch_stop: 1.6}", "plant.pitch_stop = 1.6: must be in (0, 1.57"},
        RangeCase{"plant: {encoder_counts: 8}", "plant.encoder_counts = 8: must be 0 or >= 16"},
        RangeCase{"plant: {encoder_counts: -4096}", "plant.encoder_counts = -4096: must be 0 or >= 16"},
        RangeCase{"plant: {noise_std: -0.001}", "plant.noise_std = -0.001: must be >= 0 rad"},
        RangeCase{"plant: {motor_lag: -1}", "plant.motor_lag = -1: must be >= 0 s"},
        RangeCase{"plant: {initial: {theta: 0.8}}", "plant.initial.theta = 0.8: must be within +-plant.pitch_stop"},
        RangeCase{"setpoints: {theta_min: 0.3, theta_max: 0.2}",
                  "setpoints.theta_min = 0.3: must be < setpoints.theta_max (0.2)"},
        RangeCase{"setpoints: {psi_min: 1, psi_max: 1}", "setpoints.psi_min = 1: must be < setpoints.psi_max (1)"},
        RangeCase{"setpoints: {theta_max: 0.7}", "setpoints.theta_max = 0.7: must be < plant.pitch_stop (0.698"},
        RangeCase{"setpoints: {theta_min: -0.7}", "setpoints.theta_min = -0.7: must be > -plant.pitch_stop (-0.698"},
        RangeCase{"estimator: {derivative_filter: {cutoff_hz: 0}}",
                  "estimator.derivative_filter.cutoff_hz = 0: must be > 0 Hz"},
        RangeCase{"estimator: {derivative_filter: {cutoff_hz: 10}}",
                  "estimator.derivative_filter.cutoff_hz = 10: must be below the Nyquist frequency 1/(2 mpc.Ts) (10 Hz)"},
        RangeCase{"estimator: {derivative_filter: {damping: 0}}", "estimator.derivative_filter.damping = 0: must be > 0"},
        RangeCase{"estimator: {kalman: {acceleration_noise: 0}}", "estimator.kalman.acceleration_noise = 0: must be > 0"},
        RangeCase{"estimator: {kalman: {disturbance_noise: -1}}", "estimator.kalman.disturbance_noise = -1: must be > 0"},
        RangeCase{"estimator: {kalman: {measurement_noise: 0}}", "estimator.kalman.measurement_noise = 0: must be > 0"},
        RangeCase{"timeouts: {command: 0}", "timeouts.command = 0: must be in (0, 5] s"},
        RangeCase{"timeouts: {command: 1e9}", "timeouts.command = 1000000000: must be in (0, 5] s"},
        RangeCase{"timeouts: {estimate: 5.5}", "timeouts.estimate = 5.5: must be in (0, 5] s"},
        RangeCase{"timeouts: {estimate: 0.05}", "timeouts.estimate = 0.05: must be > mpc.Ts (0.05)"},
        RangeCase{"run: {duration: 0}", "run.duration = 0: must be in (0, 86400] s"},
        RangeCase{"run: {duration: 1e5}", "run.duration = 100000: must be in (0, 86400] s"},
        RangeCase{"run: {duration: 0.2}", "run.duration = 0.2: must be in [0.5, 86400] s (10 samples of mpc.Ts = 0.05 s"},
        RangeCase{"dds: {domain: 233}", "dds.domain = 233: must be in [0, 232]"},
        RangeCase{"dds: {domain: -1}", "dds.domain = -1: must be in [0, 232]"},
        RangeCase{"dds: {transport: tcp}", "dds.transport = 'tcp': must be one of auto, udp, shm"},
        RangeCase{"dds: {interfaces: eth0}", "dds.interfaces = 'eth0': must be a list [...] of an IPv4 address"},
        RangeCase{"dds: {interfaces: [10.0.0.300]}", "dds.interfaces = ['10.0.0.300']: '10.0.0.300' is not an IPv4 address"},
        RangeCase{"dds: {initial_peers: ['10.0.0.1:70000']}",
                  "dds.initial_peers = ['10.0.0.1:70000']: '10.0.0.1:70000' is not an IPv4 address, with an optional :PORT"},
        RangeCase{"dds: {initial_peers: [[10.0.0.1]]}", "dds.initial_peers = [['10.0.0.1']]: must be a list [...] of"},
        RangeCase{"dds: {discovery_server: 'host:'}", "dds.discovery_server = 'host:': 'host:' is not '' or an IPv4 address"},
        RangeCase{"dds: {discovery_server: [10.0.0.1]}", "dds.discovery_server = ['10.0.0.1']: must be '' or an IPv4"}));

TEST(ConfigErrors, BoundaryValuesAreAccepted) {
  EXPECT_NO_THROW(parse_config("mpc: {prediction_horizon: 10, control_horizon: 10}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("mpc: {prediction_horizon: 1000}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("mpc: {prediction_horizon: 1, control_horizon: 1}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("plant: {encoder_counts: 0}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("plant: {encoder_counts: 16}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("dds: {domain: 232}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("plant: {physics_step: 1e-5}\ntimeouts: {command: 5, estimate: 5}\nrun: {duration: 86400}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("run: {duration: 0.5}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("mpc: {qp: {feasibility_tolerance: 1e-3}}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("model: {B_p: 0, K_py: 0}", "c.yaml"));
  // (K_yp = 0 would put the yaw trim at 0 %, on u_min: rejected by the trim rule, see Ranges.)
  // physics_step = Ts, and a step whose quotient is only integer up to rounding.
  EXPECT_NO_THROW(parse_config("plant: {physics_step: 0.05}", "c.yaml"));
  EXPECT_NO_THROW(parse_config("mpc: {Ts: 0.03}\nplant: {physics_step: 0.01}\n", "c.yaml"));
  // Without the stops, theta limits beyond them are fine.
  EXPECT_NO_THROW(parse_config("plant: {pitch_stops: false}\nsetpoints: {theta_max: 1.0}\n", "c.yaml"));
}

TEST(ConfigErrors, ValidateChecksAConfigBuiltInCode) {
  Config c = default_config();
  c.mpc.control_horizon = 12;
  EXPECT_CONTAINS(error_of([&] { validate(c); }), "mpc.control_horizon = 12: must be in [1, 10]");
  c = default_config();
  c.plant.params.g = std::nan("");
  EXPECT_CONTAINS(error_of([&] { validate(c); }), "plant.mismatch.g = .nan: must be finite");
  c = default_config();
  c.estimator.kind = static_cast<EstimatorKind>(7);
  EXPECT_CONTAINS(error_of([&] { validate(c); }), "estimator.kind = 7: must be one of");
}

// --- describe_config ------------------------------------------------------------------------

TEST(Config, DescribeListsEveryKeyWithUnitRangeAndDescription) {
  const std::string d = describe_config(default_config());
  for (const char* line : {"  m_heli: 1.317", "  motor_map_c: 8100", "  Ts: 0.05", "  prediction_horizon: 50",
                           "  control_horizon: 5", "  Q: [1.2, 1.2]", "  u_max: [100, 100]", "  kind: derivative_filter",
                           "  encoder_counts: 4096", "  pitch_stops: true", "  domain: 0", "  command: 0.2",
                           "  estimate: 0.2", "  duration: 60", "  feasibility_tolerance: 1e-09", "  cutoff_hz: 3",
                           "    theta_dot: 0", "    # J_eq_p: 0.384"})
    EXPECT_CONTAINS(d, line);
  EXPECT_CONTAINS(d, "# s, > 0, sample time");
  EXPECT_CONTAINS(d, "# samples, integer [1, 10], m <= p");
  EXPECT_CONTAINS(d, "mpc.control_horizon <= mpc.prediction_horizon");
}

TEST(Config, DescribeRoundTripsDefaults) {
  const Config c = default_config();
  const Config back = parse_config(describe_config(c), "described.yaml");
  expect_same(back, c);
  EXPECT_EQ(describe_config(back), describe_config(c));
}

TEST(Config, DescribeRoundTripsAnEditedConfig) {
  Config c = parse_config(
      "model: {J_eq_p: 0.0384, K_py: 0}\n"
      "plant:\n"
      "  pitch_stops: false\n"
      "  encoder_counts: 0\n"
      "  noise_std: 0.00030000000000000003\n"  // needs 17 digits
      "  seed: 4294967295\n"
      "  initial: {theta: -0.1, psi_dot: 0.25}\n"
      "  mismatch: {J_eq_p: 0.384, B_y: 0.1234567890123}\n"
      "mpc:\n"
      "  Ts: 0.02\n"
      "  prediction_horizon: 100\n"
      "  control_horizon: 10\n"
      "  Q: [3, 0.7]\n"
      "  u_min: [1, 0.5]\n"
      "  u_max: [95, 60]\n"
      "  qp: {feasibility_tolerance: 1e-7, max_iterations: 1000}\n"
      "estimator: {kind: kalman, kalman: {measurement_noise: 4.4e-4}}\n"
      "setpoints: {theta_min: -1.2, theta_max: 1.2}\n"
      "timeouts: {command: 0.5}\n"
      "run: {duration: 123.4}\n"
      "dds: {domain: 232, transport: shm, interfaces: [10.0.0.2, 127.0.0.1], initial_peers: ['10.0.0.1:7412', 10.0.0.3],"
      " discovery_server: \"10.0.0.1\"}\n",
      "edited.yaml");
  c.plant.params.g = 0.1 + 0.2;  // 0.30000000000000004: only 17 significant digits read back
  validate(c);
  const std::string d = describe_config(c);
  const Config back = parse_config(d, "described.yaml");
  expect_same(back, c);
  EXPECT_EQ(describe_config(back), d);
  EXPECT_EQ(back.plant.params.J_eq_p, 0.384);
  EXPECT_EQ(back.model.J_eq_p, 0.0384);
}

// --- scenario -------------------------------------------------------------------------------

TEST(Scenario, DefaultIsTheTwoStepTest) {
  const Scenario s = default_scenario();
  EXPECT_EQ(s.duration, 60.0);
  ASSERT_EQ(s.steps.size(), 5u);
  const double expected[5][3] = {{0, 0, 0}, {2, 0.2, 0}, {17, 0, 0}, {32, 0, 0.3}, {47, 0, 0}};
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(s.steps[i].t, expected[i][0]);
    EXPECT_EQ(s.steps[i].theta, expected[i][1]);
    EXPECT_EQ(s.steps[i].psi, expected[i][2]);
  }
  for (const ScenarioStep& step : s.steps) EXPECT_EQ(check_setpoint(step.theta, step.psi, default_config().setpoints), "");
}

TEST(Scenario, ParsesTheTwoStepTest) {
  const Scenario s = parse_scenario(
      "duration: 60\n"
      "setpoints:\n"
      "  - {t: 0, theta: 0, psi: 0}\n"
      "  - {t: 2, theta: 0.2, psi: 0}\n"
      "  - {t: 17, theta: 0, psi: 0}\n"
      "  - {t: 32, theta: 0, psi: 0.3}\n"
      "  - {t: 47, theta: 0, psi: 0}\n",
      "scenario.yaml", default_config());
  const Scenario d = default_scenario();
  EXPECT_EQ(s.duration, d.duration);
  ASSERT_EQ(s.steps.size(), d.steps.size());
  for (std::size_t i = 0; i < s.steps.size(); ++i) {
    EXPECT_EQ(s.steps[i].t, d.steps[i].t);
    EXPECT_EQ(s.steps[i].theta, d.steps[i].theta);
    EXPECT_EQ(s.steps[i].psi, d.steps[i].psi);
  }
  // Equal times are allowed (non-decreasing), and so are the end points 0 and duration.
  EXPECT_NO_THROW(parse_scenario("duration: 5\nsetpoints: [{t: 0, theta: 0, psi: 0}, {t: 5, theta: 0.1, psi: 0},"
                                 " {t: 5, theta: 0, psi: 0}]",
                                 "s.yaml", default_config()));
}

TEST(Scenario, Errors) {
  const std::string head = "duration: 60\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.2, psi: 0}\n"
                           "  - {t: 17, theta: 0, psi: 0}\n";
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 20, theta: 0.9, psi: 0}\n"),
                  "scenario.yaml: setpoints[3].theta = 0.9: outside [-0.6, 0.6] rad");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 20, theta: 0, psi: -4}\n"),
                  "scenario.yaml: setpoints[3].psi = -4: outside [-3.14159, 3.14159] rad");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 10, theta: 0, psi: 0}\n"),
                  "scenario.yaml: setpoints[3].t = 10: must be >= setpoints[2].t (17)");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 61, theta: 0, psi: 0}\n"),
                  "scenario.yaml: setpoints[3].t = 61: outside [0, 60] s");
  EXPECT_CONTAINS(scenario_error("duration: 60\nsetpoints: [{t: -1, theta: 0, psi: 0}]"),
                  "setpoints[0].t = -1: outside [0, 60] s");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 20, theta: .nan, psi: 0}\n"),
                  "setpoints[3].theta = .nan: not a finite number");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 20, theta: up, psi: 0}\n"), "setpoints[3].theta = 'up': not a number");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 20, theta: 0, phi: 0}\n"), "unknown key 'setpoints[3].phi'");
  EXPECT_CONTAINS(scenario_error(head + "  - {t: 20, theta: 0}\n"), "setpoints[3]: missing key 'psi'");
  EXPECT_CONTAINS(scenario_error(head + "  - 5\n"), "setpoints[3] = 5: must be a map");
  EXPECT_CONTAINS(scenario_error(head + "extra: 1\n"), "scenario.yaml: unknown key 'extra'");
  EXPECT_CONTAINS(scenario_error("duration: 0\nsetpoints: [{t: 0, theta: 0, psi: 0}]"),
                  "duration = 0: must be in [0.5, 86400] s (10 samples of mpc.Ts = 0.05 s to a day)");
  EXPECT_CONTAINS(scenario_error("duration: 1e-9\nsetpoints: [{t: 0, theta: 0, psi: 0}]"), "duration = 1e-09: must be in [0.5, 86400] s");
  EXPECT_CONTAINS(scenario_error("duration: 1e5\nsetpoints: [{t: 0, theta: 0, psi: 0}]"), "duration = 100000: must be in [0.5, 86400] s");
  EXPECT_CONTAINS(scenario_error("duration: inf\nsetpoints: [{t: 0, theta: 0, psi: 0}]"),
                  "duration = inf: not a finite number");
  EXPECT_CONTAINS(scenario_error("setpoints: [{t: 0, theta: 0, psi: 0}]"), "missing key 'duration'");
  EXPECT_CONTAINS(scenario_error("duration: 60\n"), "missing key 'setpoints'");
  EXPECT_CONTAINS(scenario_error("duration: 60\nsetpoints: []\n"), "setpoints = []: must be a non-empty list");
  EXPECT_CONTAINS(scenario_error("duration: 60\nsetpoints: [{t: 0, theta: 0, psi: 0}\n"), "line ");
  // The limits are the caller's: a wider range accepts what the default rejects.
  Config wide = default_config();
  wide.setpoints.theta_max = 1.0;
  EXPECT_NO_THROW(parse_scenario(head + "  - {t: 20, theta: 0.9, psi: 0}\n", "s.yaml", wide));
}

TEST(Scenario, DurationBoundsFollowTs) {
  Config slow = default_config();
  slow.mpc.Ts = 0.1;
  slow.plant.rig.physics_step = 0.01;
  EXPECT_CONTAINS(scenario_error("duration: 0.5\nsetpoints: [{t: 0, theta: 0, psi: 0}]", slow), "must be in [1, 86400] s");
  EXPECT_NO_THROW(parse_scenario("duration: 0.5\nsetpoints: [{t: 0, theta: 0, psi: 0}]", "s.yaml", default_config()));
  EXPECT_NO_THROW(parse_scenario("duration: 86400\nsetpoints: [{t: 0, theta: 0, psi: 0}]", "s.yaml", default_config()));
}

// Every entry of a scenario is pending in the controller's fixed schedule at the start.
std::string scenario_of(int entries) {
  std::string yaml = "duration: 100\nsetpoints:\n";
  for (int i = 0; i < entries; ++i) yaml += "  - {t: " + std::to_string(i) + ", theta: 0, psi: 0}\n";
  return yaml;
}

TEST(Scenario, AtMostTheControllersScheduleCapacity) {
  EXPECT_EQ(parse_scenario(scenario_of(64), "s.yaml", default_config()).steps.size(), 64u);
  EXPECT_CONTAINS(scenario_error(scenario_of(65)),
                  "scenario.yaml: setpoints: 65 entries: at most 64 (the controller's set-point schedule holds that many)");
}

TEST(Scenario, LoadFromFile) {
  const std::string e = error_of([] { load_scenario("/nonexistent/scenario.yaml", default_config()); });
  EXPECT_EQ(e.rfind("/nonexistent/scenario.yaml: ", 0), 0u) << e;
}

TEST(Setpoint, Check) {
  const SetpointLimits limits = default_config().setpoints;
  EXPECT_EQ(check_setpoint(0, 0, limits), "");
  EXPECT_EQ(check_setpoint(0.6, -3.14159, limits), "");  // the limits themselves are accepted
  EXPECT_CONTAINS(check_setpoint(0.61, 0, limits), "theta = 0.61: outside [-0.6, 0.6] rad");
  EXPECT_CONTAINS(check_setpoint(0, 3.2, limits), "psi = 3.2: outside [-3.14159, 3.14159] rad");
  EXPECT_CONTAINS(check_setpoint(std::nan(""), 0, limits), "theta = .nan: not finite");
  EXPECT_CONTAINS(check_setpoint(0, -INFINITY, limits), "psi = -.inf: not finite");
}

}  // namespace
}  // namespace heli
