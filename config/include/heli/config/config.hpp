// The one configuration of a heli run: everything of MODEL.md (Table 1, the motor map, the
// plant's realism knobs), the MPC tuning, the estimator, set-point limits, timeouts and DDS.
// The defaults are MODEL.md's, built in; a YAML file overrides any subset. Every key is declared
// once in config.cpp with its unit and range, and validated there.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "heli/common/dds_settings.hpp"
#include "heli/common/realtime.hpp"
#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/reference.hpp"
#include "heli/estimator/estimators.hpp"
#include "heli/model/nonlinear_model.hpp"
#include "heli/model/parameters.hpp"
#include "heli/plant/bullet_rig.hpp"

namespace heli {

struct PlantConfig {
  RigParameters params;           // the simulated rig: model + plant.mismatch overrides
  RigOptions rig;                 // physics step, pitch stops
  int encoder_counts = 4096;      // counts/rev; angle quantization 2*pi/counts (0 = ideal)
  double noise_std = 0.0;         // rad, Gaussian measurement noise
  double motor_lag = 0.0;         // s, first-order motor time constant (0 = none)
  unsigned seed = 1;              // of the measurement noise
  RigState initial;               // state at t = 0
};

enum class EstimatorKind { derivative_filter, kalman };

struct EstimatorConfig {
  EstimatorKind kind = EstimatorKind::derivative_filter;
  DerivativeFilterSettings derivative_filter;
  KalmanSettings kalman;
};

struct SetpointLimits {
  double theta_min = -0.6, theta_max = 0.6;  // rad, inside the pitch stops
  double psi_min = -3.14159, psi_max = 3.14159;  // rad
};

struct Config {
  RigParameters model;            // the model the controller and estimator use (MODEL.md §1-2)
  PlantConfig plant;
  MpcTuning mpc;
  PrefilterSettings prefilter;    // the set-points' reference filter, before the MPC
  EstimatorConfig estimator;
  SetpointLimits setpoints;
  double command_timeout = 0.2;   // s, plant: no command for this long -> motors 0
  double estimate_timeout = 0.2;  // s, controller: no estimate for this long -> stop commanding
  double duration = 60.0;         // s, default run length when no scenario says otherwise
  DdsSettings dds;
  RealtimeSettings realtime;      // of the loop's node processes
};

// A config error names the key, the value and the rule it breaks.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Built-in defaults (MODEL.md), validated.
Config default_config();
// The whole file (a config, a scenario), or a ConfigError naming it and why it cannot be read.
std::string read_text_file(const std::string& path);
// Defaults overridden by a YAML file; throws ConfigError (message starts with the file name).
Config load_config(const std::string& path);
// Same, from YAML text (`origin` names it in messages).
Config parse_config(const std::string& yaml_text, const std::string& origin);
// Throws ConfigError if any value or combination is invalid.
void validate(const Config& config);
// How many values key takes: 2 for a pair ([pitch, yaw], [theta, psi]), 1 for any other key,
// 0 when there is no such key (for tools that set keys by name: `heli tune --grid`).
int key_values(const std::string& key);
// Every key with its value, unit, range and description, as YAML comments: `heli config`.
std::string describe_config(const Config& config);

// The incremental model the controller predicts with: the linearization (7) of model.* at the
// trim, ZOH-discretized at mpc.Ts, made incremental (section 3.1). The controller and `heli
// check` build their MPC from it, so a recorded decision is re-checked on the same model.
IncrementalModel controller_model(const Config& config);

// Set-point schedule of a run (the scenario), MODEL.md §7's two-step test by default.
struct ScenarioStep {
  double t;      // s
  double theta;  // rad
  double psi;    // rad
};
struct Scenario {
  double duration = 60.0;  // s
  std::vector<ScenarioStep> steps;
};

Scenario default_scenario();
// YAML: { duration: 60, setpoints: [ {t: 0, theta: 0, psi: 0}, {t: 2, theta: 0.2, psi: 0}, ...] }
// Checked against the run's config: throws ConfigError naming the entry for non-finite values,
// times out of order or outside [0, duration], set-points outside config.setpoints, a duration
// outside [10 mpc.Ts, 1 day], and more entries than the controller's schedule holds.
Scenario load_scenario(const std::string& path, const Config& config);
Scenario parse_scenario(const std::string& yaml_text, const std::string& origin, const Config& config);
// Empty string when (theta, psi) is an acceptable set-point, else the reason.
std::string check_setpoint(double theta, double psi, const SetpointLimits& limits);

}  // namespace heli
