// The configuration of a heli run. Every key is declared once, with its unit, range and
// description: in build_params(), the model keys in model_params() (used for model.* and again for
// plant.mismatch.*). The cross-key rules are declared once, in rules(). Parsing, validation and
// describe_config() are all driven by those tables: nothing here is written per key.
#include "heli/config/config.hpp"

#include <arpa/inet.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <set>
#include <sstream>
#include <type_traits>
#include <utility>

#include "heli/common/message_quote.hpp"
#include "heli/config/yaml_document.hpp"
#include "heli/controller/setpoint_schedule.hpp"

namespace heli {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kHalfPi = 1.57079632679489661923;
constexpr double kMultipleTolerance = 1e-9;  // relative: Ts = n * physics_step
// A Bullet step costs about 1.7 us here, so a simulated second at 1e-5 s costs about 0.17 s of
// CPU; finer steps (1e-7 was accepted once) make a run that never finishes.
constexpr double kMinPhysicsStep = 1e-5;  // s
// A failsafe that waits longer than this leaves the rig flying a stale command unattended for
// longer than any hand-over needs (1e9 s, once accepted, turned the failsafe off).
constexpr double kMaxTimeout = 5.0;  // s
constexpr double kMaxDuration = 86400.0;  // s: a day, the longest unattended run we plan for
constexpr int kMinDurationSamples = 10;   // a shorter run cannot show a step response

// ---------------------------------------------------------------------------------------------
// Formatting of values: the shortest text that reads back to the same double, so that
// describe_config() round-trips exactly and messages show what the user wrote.

std::string format_real(double x) {
  if (std::isnan(x)) return ".nan";
  if (std::isinf(x)) return x > 0 ? ".inf" : "-.inf";
  char buf[40];
  int precision = 1;
  for (; precision < 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  // Whole numbers below 1e15 in plain digits (50, not 5e+01).
  const double magnitude = std::abs(x);
  if (magnitude >= 1 && magnitude < 1e15)
    precision = std::max(precision, int(std::floor(std::log10(magnitude))) + 1);
  std::snprintf(buf, sizeof buf, "%.*g", precision, x);
  return buf;
}

// Four significant digits, for derived quantities in messages.
std::string format_short(double x) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.4g", x);
  return buf;
}

// The duration of a run (scenario or run.duration): "" or why not.
std::string check_duration(double duration, double Ts) {
  const double shortest = kMinDurationSamples * Ts;
  if (duration >= shortest && duration <= kMaxDuration) return "";
  return "must be in [" + format_real(shortest) + ", " + format_real(kMaxDuration) + "] s (" +
         std::to_string(kMinDurationSamples) + " samples of mpc.Ts = " + format_real(Ts) + " s to a day)";
}

bool is_yaml_special_number(const std::string& s) {
  static const std::set<std::string> specials = {".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF",
                                                 "-.inf", "-.Inf", "-.INF", ".nan", ".NaN", ".NAN"};
  return specials.count(s) > 0;
}

// A YAML scalar as a number: "" on success, else why not.
std::string to_number(const YAML::Node& node, double& out) {
  if (!node.IsScalar()) return "not a number";
  const std::string& s = node.Scalar();
  if (is_yaml_special_number(s)) return "not a finite number";
  if (s.empty()) return "not a number";
  errno = 0;
  char* end = nullptr;
  const double x = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0') return "not a number";
  if (!std::isfinite(x) || errno == ERANGE) return "not a finite number";
  out = x;
  return "";
}

bool looks_numeric(const std::string& s) {
  if (is_yaml_special_number(s)) return true;
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return !s.empty() && end != s.c_str() && *end == '\0';
}

// A YAML node as the user wrote it, for messages: numbers bare, other scalars quoted.
std::string shown(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined:
      return "(empty)";
    case YAML::NodeType::Scalar:
      return looks_numeric(node.Scalar()) ? node.Scalar() : message_quote(node.Scalar());
    case YAML::NodeType::Sequence: {
      std::string s = "[";
      for (std::size_t i = 0; i < node.size(); ++i) s += (i ? ", " : "") + shown(node[i]);
      return s + "]";
    }
    case YAML::NodeType::Map: {
      std::string s = "{";
      bool first = true;
      for (const auto& kv : node) {
        s += (first ? "" : ", ") + shown(kv.first) + ": " + shown(kv.second);
        first = false;
      }
      return s + "}";
    }
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// Ranges: one declaration per key, used both to check and to describe.

struct Range {
  double lo = -kInf, hi = kInf;
  bool lo_open = false, hi_open = false;
  bool nonzero = false;  // 0 is excluded
  bool or_zero = false;  // 0 is allowed besides [lo, hi]

  bool contains(double x) const {
    if (or_zero && x == 0) return true;
    if (nonzero && x == 0) return false;
    if (lo_open ? !(x > lo) : !(x >= lo)) return false;
    if (hi_open ? !(x < hi) : !(x <= hi)) return false;
    return true;
  }
  bool interval() const { return std::isfinite(lo) && std::isfinite(hi); }
  std::string text() const {
    std::string s;
    if (interval())
      s = std::string(lo_open ? "(" : "[") + format_real(lo) + ", " + format_real(hi) + (hi_open ? ")" : "]");
    else if (std::isfinite(lo))
      s = std::string(lo_open ? "> " : ">= ") + format_real(lo);
    else if (std::isfinite(hi))
      s = std::string(hi_open ? "< " : "<= ") + format_real(hi);
    if (nonzero) s = s.empty() ? "!= 0" : s + ", != 0";
    if (or_zero) s = "0 or " + s;
    return s.empty() ? "any" : s;
  }
  std::string rule() const { return "must be " + std::string(interval() && !or_zero ? "in " : "") + text(); }
};

Range any() { return {}; }
Range positive() { return {0, kInf, true, false}; }
Range non_negative() { return {0, kInf, false, false}; }
Range non_zero() { return {-kInf, kInf, false, false, true}; }
Range at_least(double lo) { return {lo, kInf, false, false}; }
Range closed(double lo, double hi) { return {lo, hi, false, false}; }
Range open(double lo, double hi) { return {lo, hi, true, true}; }
Range open_closed(double lo, double hi) { return {lo, hi, true, false}; }
Range zero_or_at_least(double lo) { return {lo, kInf, false, false, false, true}; }

// ---------------------------------------------------------------------------------------------
// Typed access to a field of Config. The kind of a key follows from the C++ type of its field.

enum class Kind { real, integer, boolean, pair, choice, text, text_list };
// Numbers: pairs use both elements, the other numeric kinds element 0. Texts: `texts`, one
// element for a text.
struct Value : std::array<double, 2> {
  std::vector<std::string> texts;
};

struct Ref {
  Kind kind;
  std::function<Value()> get;
  std::function<void(const Value&)> set;
  double int_min = 0, int_max = 0;  // representable range of an integer field
};

Ref make_ref(double& x) {
  return {Kind::real, [&x] { return Value{{x, 0}, {}}; }, [&x](const Value& v) { x = v[0]; }};
}
Ref make_ref(double (&x)[2]) {
  return {Kind::pair, [&x] { return Value{{x[0], x[1]}, {}}; }, [&x](const Value& v) { x[0] = v[0], x[1] = v[1]; }};
}
Ref make_ref(bool& x) {
  return {Kind::boolean, [&x] { return Value{{x ? 1.0 : 0.0, 0}, {}}; }, [&x](const Value& v) { x = v[0] != 0; }};
}
template <typename T>
std::enable_if_t<std::is_integral_v<T>, Ref> make_ref(T& x) {
  return {Kind::integer, [&x] { return Value{{double(x), 0}, {}}; }, [&x](const Value& v) { x = T(v[0]); },
          double(std::numeric_limits<T>::min()), double(std::numeric_limits<T>::max())};
}
Ref make_ref(std::string& x) {
  return {Kind::text, [&x] { return Value{{0, 0}, {x}}; }, [&x](const Value& v) { x = v.texts.at(0); }};
}
Ref make_ref(std::vector<std::string>& x) {
  return {Kind::text_list, [&x] { return Value{{0, 0}, x}; }, [&x](const Value& v) { x = v.texts; }};
}
template <typename E>
std::enable_if_t<std::is_enum_v<E>, Ref> make_ref(E& x) {
  return {Kind::choice, [&x] { return Value{{double(int(x)), 0}, {}}; }, [&x](const Value& v) { x = E(int(v[0])); }};
}

// follow<&Config::mpc, &MpcTuning::Ts>(c) is c.mpc.Ts.
template <auto M, auto... Ms, typename T>
auto& follow(T& t) {
  if constexpr (sizeof...(Ms) == 0)
    return t.*M;
  else
    return follow<Ms...>(t.*M);
}
template <auto... Ms>
Ref at(Config& c) {
  return make_ref(follow<Ms...>(c));
}

// What a text key accepts: `text` states it, `accepts` checks one text ("" allowed where the
// rule says so).
struct TextRule {
  std::string text;
  std::function<bool(const std::string&)> accepts;
};

// An IPv4 address in dotted form.
bool is_ipv4(const std::string& s) {
  in_addr a{};
  return inet_pton(AF_INET, s.c_str(), &a) == 1;
}
// ADDRESS or ADDRESS:PORT, the port in 1..65535.
bool is_ipv4_and_port(const std::string& s, bool port_required) {
  const std::size_t colon = s.find(':');
  if (colon == std::string::npos) return !port_required && is_ipv4(s);
  const std::string port = s.substr(colon + 1);
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos) return false;
  const long n = std::stol(port);
  return is_ipv4(s.substr(0, colon)) && n >= 1 && n <= 65535;
}
TextRule optional(TextRule rule) {
  return {"'' or " + rule.text, [accepts = rule.accepts](const std::string& s) { return s.empty() || accepts(s); }};
}
TextRule ipv4_address() { return {"an IPv4 address (192.168.1.20)", is_ipv4}; }
TextRule cpu_list() {
  return {"'' or CPUs of this machine as taskset lists them (0, 0,1 or 0-" + std::to_string(online_cpus() - 1) + ")",
          [](const std::string& s) { return s.empty() || parse_cpu_list(s, online_cpus()).has_value(); }};
}
TextRule ipv4_peer() {
  return {"an IPv4 address, with an optional :PORT (192.168.1.20 or 192.168.1.20:7412)",
          [](const std::string& s) { return is_ipv4_and_port(s, false); }};
}

// ---------------------------------------------------------------------------------------------
// THE declaration of every key.

struct Param {
  std::string key;  // full path, sections separated by '.'
  std::string unit;
  Range range;      // of the value (of each element, for pairs)
  std::string description;
  std::function<Ref(Config&)> ref;
  std::vector<std::string> names = {};  // pair: element names; choice: the choices, in enum order
  bool mismatch = false;  // plant.mismatch.*: overrides the model's value for the plant only
  TextRule text_rule = {};  // text, text_list: what each text must be  // plant.mismatch.*: overrides the model's value for the plant only
};

struct ModelParam {
  const char* name;
  const char* unit;
  Range range;
  const char* description;
  double RigParameters::*member;
};

// MODEL.md §1-2: the model keys, under model.* and again, as optional overrides, plant.mismatch.*.
const std::vector<ModelParam>& model_params() {
  static const std::vector<ModelParam> table = {
      {"m_heli", "kg", positive(), "moving mass", &RigParameters::m_heli},
      {"l_cm", "m", positive(), "pivot to centre of mass", &RigParameters::l_cm},
      {"l_p", "m", positive(), "pitch propeller lever arm", &RigParameters::l_p},
      {"l_y", "m", positive(), "yaw propeller lever arm", &RigParameters::l_y},
      {"K_pp", "N/(rad/s)^2", positive(), "pitch propeller thrust constant (must lift the nose)",
       &RigParameters::K_pp},
      {"K_yy", "N/(rad/s)^2", non_zero(), "yaw propeller thrust constant (sign = direction)",
       &RigParameters::K_yy},
      {"K_py", "N.m/(rad/s)^2", any(), "yaw motor's reaction torque on pitch", &RigParameters::K_py},
      {"K_yp", "N.m/(rad/s)^2", any(), "pitch motor's reaction torque on yaw", &RigParameters::K_yp},
      {"B_p", "N.m.s/rad", non_negative(), "viscous friction on pitch", &RigParameters::B_p},
      {"B_y", "N.m.s/rad", non_negative(), "viscous friction on yaw", &RigParameters::B_y},
      {"J_eq_p", "kg.m^2", positive(), "equivalent pitch inertia (Table 1 prints 0.384; Quanser: 0.0384)",
       &RigParameters::J_eq_p},
      {"J_eq_y", "kg.m^2", positive(), "equivalent yaw inertia", &RigParameters::J_eq_y},
      {"g", "m/s^2", positive(), "gravity", &RigParameters::g},
      {"motor_map_c", "(rad/s)^2/%", positive(), "motor map Omega^2 = c * Vm (MODEL.md 2)",
       &RigParameters::motor_map_c},
  };
  return table;
}

using RigParametersOf = RigParameters& (*)(Config&);

std::vector<Param> model_rows(const std::string& section, RigParametersOf params, bool mismatch) {
  std::vector<Param> rows;
  for (const ModelParam& m : model_params()) {
    const auto member = m.member;
    rows.push_back({section + "." + m.name, m.unit, m.range, m.description,
                    [params, member](Config& c) { return make_ref(params(c).*member); }, {}, mismatch});
  }
  return rows;
}

std::vector<Param> build_params() {
  using C = Config;
  using P = PlantConfig;
  using T = MpcTuning;
  using E = EstimatorConfig;
  const std::vector<std::string> pitch_yaw = {"pitch", "yaw"};
  const std::vector<std::string> theta_psi = {"theta", "psi"};
  std::vector<Param> t = model_rows("model", [](Config& c) -> RigParameters& { return c.model; }, false);
  const std::vector<Param> plant = {
      {"plant.physics_step", "s", at_least(kMinPhysicsStep),
       "one Bullet step; <= mpc.Ts and divides it (finer than 1e-5 s only costs CPU: ~0.17 s a simulated s)",
       at<&C::plant, &P::rig, &RigOptions::physics_step>},
      {"plant.pitch_stops", "bool", any(), "mechanical stops on the pitch joint",
       at<&C::plant, &P::rig, &RigOptions::pitch_stops>},
      {"plant.pitch_stop", "rad", open(0, kHalfPi), "stop angle, symmetric +-",
       at<&C::plant, &P::rig, &RigOptions::pitch_stop>},
      {"plant.encoder_counts", "counts/rev", zero_or_at_least(16), "angle quantization 2 pi/counts (0 = ideal)",
       at<&C::plant, &P::encoder_counts>},
      {"plant.noise_std", "rad", non_negative(), "Gaussian measurement noise", at<&C::plant, &P::noise_std>},
      {"plant.motor_lag", "s", non_negative(), "first-order motor time constant (0 = none)",
       at<&C::plant, &P::motor_lag>},
      {"plant.seed", "-", non_negative(), "seed of the measurement noise", at<&C::plant, &P::seed>},
      {"plant.initial.theta", "rad", any(), "pitch at t = 0", at<&C::plant, &P::initial, &RigState::theta>},
      {"plant.initial.psi", "rad", any(), "yaw at t = 0", at<&C::plant, &P::initial, &RigState::psi>},
      {"plant.initial.theta_dot", "rad/s", any(), "pitch rate at t = 0",
       at<&C::plant, &P::initial, &RigState::theta_dot>},
      {"plant.initial.psi_dot", "rad/s", any(), "yaw rate at t = 0", at<&C::plant, &P::initial, &RigState::psi_dot>},
  };
  t.insert(t.end(), plant.begin(), plant.end());
  // plant.params = model, then these overrides (see parse_config).
  const std::vector<Param> mismatch =
      model_rows("plant.mismatch", [](Config& c) -> RigParameters& { return c.plant.params; }, true);
  t.insert(t.end(), mismatch.begin(), mismatch.end());
  const std::vector<Param> rest = {
      {"mpc.Ts", "s", positive(), "sample time", at<&C::mpc, &T::Ts>},
      {"mpc.prediction_horizon", "samples", closed(1, 1000), "p", at<&C::mpc, &T::prediction_horizon>},
      {"mpc.control_horizon", "samples", closed(1, kMaxControlHorizon), "m <= p", at<&C::mpc, &T::control_horizon>},
      {"mpc.Q", "-", positive(), "output weights (diagonal of Q)", at<&C::mpc, &T::Q>, {"q_theta", "q_psi"}},
      {"mpc.R", "-", positive(), "input-increment weights (diagonal of R)", at<&C::mpc, &T::R>,
       {"r_pitch", "r_yaw"}},
      {"mpc.u_min", "%", closed(0, 100), "lower motor signal bound; < u_max, < trim", at<&C::mpc, &T::u_min>,
       pitch_yaw},
      {"mpc.u_max", "%", closed(0, 100), "upper motor signal bound; > trim", at<&C::mpc, &T::u_max>, pitch_yaw},
      {"mpc.du_max", "%/sample", open_closed(0, 100), "rate limit |du| per sample", at<&C::mpc, &T::du_max>,
       pitch_yaw},
      {"mpc.preview", "bool", any(),
       "set-point preview: track y_sp(k+1..k+p) of the schedule in f of eq (22), not y_sp(k) held",
       at<&C::mpc, &T::preview>},
      {"mpc.qp.feasibility_tolerance", "-", open_closed(0, 1e-3),
       "QP constraint violation, relative to max(1, |bound|)", at<&C::mpc, &T::qp, &QpSettings::feasibility_tolerance>},
      {"mpc.qp.max_iterations", "-", at_least(1), "QP active-set changes per solve",
       at<&C::mpc, &T::qp, &QpSettings::max_iterations>},
      {"prefilter.natural_frequency", "rad/s", non_negative(),
       "wn of the second-order reference filter; 0 = from prefilter.rise_time, or no filter",
       at<&C::prefilter, &PrefilterSettings::natural_frequency>, theta_psi},
      {"prefilter.damping", "-", open_closed(0, 10), "zeta of that filter (1: critically damped, no overshoot)",
       at<&C::prefilter, &PrefilterSettings::damping>, theta_psi},
      {"prefilter.rise_time", "s", non_negative(),
       "10-90 % rise time the filter is designed for (sets wn); 0 = wn as given, or no filter",
       at<&C::prefilter, &PrefilterSettings::rise_time>, theta_psi},
      {"estimator.kind", "-", any(), "rate estimator", at<&C::estimator, &E::kind>, {"derivative_filter", "kalman"}},
      {"estimator.derivative_filter.cutoff_hz", "Hz", positive(), "low-pass before differentiation; < 1/(2 Ts)",
       at<&C::estimator, &E::derivative_filter, &DerivativeFilterSettings::cutoff_hz>},
      {"estimator.derivative_filter.damping", "-", positive(), "damping of that second-order low-pass",
       at<&C::estimator, &E::derivative_filter, &DerivativeFilterSettings::damping>},
      {"estimator.kalman.acceleration_noise", "rad/s^2", positive(), "std of the white acceleration disturbance",
       at<&C::estimator, &E::kalman, &KalmanSettings::acceleration_noise>},
      {"estimator.kalman.disturbance_noise", "rad/s^2/sqrt(s)", positive(), "random walk of the input disturbance",
       at<&C::estimator, &E::kalman, &KalmanSettings::disturbance_noise>},
      {"estimator.kalman.measurement_noise", "rad", positive(), "std of the angle measurement",
       at<&C::estimator, &E::kalman, &KalmanSettings::measurement_noise>},
      {"setpoints.theta_min", "rad", any(), "lowest accepted pitch set-point", at<&C::setpoints, &SetpointLimits::theta_min>},
      {"setpoints.theta_max", "rad", any(), "highest accepted pitch set-point", at<&C::setpoints, &SetpointLimits::theta_max>},
      {"setpoints.psi_min", "rad", any(), "lowest accepted yaw set-point", at<&C::setpoints, &SetpointLimits::psi_min>},
      {"setpoints.psi_max", "rad", any(), "highest accepted yaw set-point", at<&C::setpoints, &SetpointLimits::psi_max>},
      {"timeouts.command", "s", open_closed(0, kMaxTimeout),
       "plant: no command for this long -> motors 0 (<= 5 s: longer leaves the rig on a stale command)",
       at<&C::command_timeout>},
      {"timeouts.estimate", "s", open_closed(0, kMaxTimeout),
       "controller: no estimate for this long -> stop commanding (<= 5 s, as timeouts.command)", at<&C::estimate_timeout>},
      {"run.duration", "s", open_closed(0, kMaxDuration), "run length when no scenario says otherwise; >= 10 samples",
       at<&C::duration>},
      {"dds.domain", "-", closed(0, 232), "DDS domain id", at<&C::dds, &DdsSettings::domain>},
      {"dds.transport", "-", any(),
       "udp: UDPv4 only (across hosts too); shm: shared memory only (one host, data-sharing delivery); "
       "auto: Fast DDS's built-ins (UDPv4, and shared memory on one host)",
       at<&C::dds, &DdsSettings::transport>, {"auto", "udp", "shm"}},
      {"dds.interfaces", "-", any(), "allow-list of the local addresses UDP uses ([] = every interface)",
       at<&C::dds, &DdsSettings::interfaces>, {}, false, ipv4_address()},
      {"dds.initial_peers", "-", any(),
       "hosts discovery also announces to by unicast, for networks without multicast (no port: the "
       "domain's ports of the first participants of each host)",
       at<&C::dds, &DdsSettings::initial_peers>, {}, false, ipv4_peer()},
      {"dds.discovery_server", "-", any(),
       "ADDRESS[:PORT] (default port 11811) of a Fast DDS discovery server (`fastdds discovery -i 0 -p "
       "PORT`) to discover through instead of multicast; '' = multicast (and initial_peers)",
       at<&C::dds, &DdsSettings::discovery_server>, {}, false, optional(ipv4_peer())},
      {"dds.security.dir", "-", any(),
       "directory made by `heli keys init DIR`: DDS Security (authentication, access control, "
       "encryption) for every node, each with its own identity; '' = off",
       at<&C::dds, &DdsSettings::security_dir>, {}, false, {"a directory path or ''", [](const std::string&) { return true; }}},
      {"dds.ros2_names", "-", any(),
       "true: topics and types named as ROS 2 names them (rt/heli/measurement, heli::msg::dds_::Measurement_), "
       "so `ros2 topic` sees them; every node of a system must agree",
       at<&C::dds, &DdsSettings::ros2_names>},
      {"dds.loop_delivery", "-", any(),
       "of the loop readers (measurement, estimate, command): best_effort, the newest sample or none "
       "(a lost control sample is worth less than the next one); reliable, every sample resent when lost "
       "(what lockstep needs: `heli sim --lockstep` sets it)",
       at<&C::dds, &DdsSettings::loop_delivery>, {"best_effort", "reliable"}},
      {"faults.drop_percent", "%", closed(0, 100),
       "of the datagrams each node receives, dropped at random (loss injection; needs dds.transport udp)",
       at<&C::dds, &DdsSettings::faults, &LinkFaults::drop_percent>},
      {"faults.delay_ms", "ms", closed(0, 1000),
       "added to every datagram each node receives (delay injection; needs dds.transport udp)",
       at<&C::dds, &DdsSettings::faults, &LinkFaults::delay_ms>},
      {"realtime.priority", "-", closed(0, 99),
       "SCHED_FIFO priority of the loop's nodes (plant, estimator, controller, gateway, board sim), with "
       "their memory locked; 0 = the normal scheduler. Not permitted (no root, CAP_SYS_NICE or rtprio "
       "limit): a warning, and the node runs on normally",
       at<&C::realtime, &RealtimeSettings::priority>},
      {"realtime.cpus", "-", any(), "CPUs the loop's nodes may run on ('' = any)",
       at<&C::realtime, &RealtimeSettings::cpus>, {}, false, cpu_list()},
  };
  t.insert(t.end(), rest.begin(), rest.end());
  return t;
}

const std::vector<Param>& params() {
  static const std::vector<Param> table = build_params();
  return table;
}

const Param* find_param(const std::string& key) {
  for (const Param& p : params())
    if (p.key == key) return &p;
  return nullptr;
}

// Sections for describe_config(); every proper prefix of a key is a section.
const char* section_description(const std::string& section) {
  static const std::vector<std::pair<std::string, std::string>> table = {
      {"model", "the model the controller and estimator use (MODEL.md 1-2)"},
      {"plant", "the simulated rig (MODEL.md 3)"},
      {"plant.initial", "state at t = 0"},
      {"plant.mismatch", "model.* overrides for the plant only; a commented key = same as model"},
      {"mpc", "incremental MPC (MODEL.md 5)"},
      {"mpc.qp", "the QP solver"},
      {"prefilter", "the paper's suggested set-point pre-filter, per axis (theta, psi), before the MPC"},
      {"estimator", "rate estimation (MODEL.md 6)"},
      {"estimator.derivative_filter", "used when kind = derivative_filter"},
      {"estimator.kalman", "used when kind = kalman"},
      {"setpoints", "accepted set-point range; theta inside the pitch stops"},
      {"timeouts", "failsafe timeouts"},
      {"run", "the run"},
      {"dds", "Fast DDS"},
      {"faults", "loss and delay injected on the network, for tests"},
      {"realtime", "real-time scheduling (heli sim and the nodes: --rt-priority, --cpu)"},
  };
  for (const auto& [name, text] : table)
    if (name == section) return text.c_str();
  return "";
}

bool is_section(const std::string& path) {
  for (const Param& p : params())
    if (p.key.size() > path.size() && p.key.compare(0, path.size(), path) == 0 && p.key[path.size()] == '.')
      return true;
  return false;
}

// ---------------------------------------------------------------------------------------------
// Values of keys, for messages and for describe_config().

// A text as a YAML single-quoted scalar, which reads back to the same text (describe_config);
// messages quote texts with message_quote, which escapes what a terminal would act on.
std::string quoted(std::string_view text) {
  std::string s = "'";
  for (char ch : text) s += ch == '\'' ? std::string("''") : std::string(1, ch);
  return s + "'";
}

using TextQuote = std::string (*)(std::string_view);

std::string format_value(const Param& p, const Ref& r, const Value& v, TextQuote quote) {
  switch (r.kind) {
    case Kind::real:
    case Kind::integer:
      return format_real(v[0]);
    case Kind::boolean:
      return v[0] != 0 ? "true" : "false";
    case Kind::pair:
      return "[" + format_real(v[0]) + ", " + format_real(v[1]) + "]";
    case Kind::choice: {
      const int i = int(v[0]);
      return i >= 0 && i < int(p.names.size()) ? p.names[i] : format_real(v[0]);
    }
    case Kind::text:
      return quote(v.texts.at(0));
    case Kind::text_list: {
      std::string s = "[";
      for (std::size_t i = 0; i < v.texts.size(); ++i) s += (i ? ", " : "") + quote(v.texts[i]);
      return s + "]";
    }
  }
  return "?";
}

// "key = value" for a key of the table, as the config holds it.
std::string kv(const Config& config, const std::string& key) {
  Config c = config;
  const Param* p = find_param(key);
  const Ref r = p->ref(c);
  return key + " = " + format_value(*p, r, r.get(), message_quote);
}

// ---------------------------------------------------------------------------------------------
// THE cross-key rules: each states itself and returns "" or "key = value: why".

struct Rule {
  std::string statement;
  std::function<std::string(const Config&)> check;
};

const std::vector<Rule>& rules() {
  static const std::vector<Rule> table = {
      {"mpc.control_horizon <= mpc.prediction_horizon",
       [](const Config& c) -> std::string {
         if (c.mpc.control_horizon <= c.mpc.prediction_horizon) return "";
         return kv(c, "mpc.control_horizon") + ": must be <= mpc.prediction_horizon (" +
                std::to_string(c.mpc.prediction_horizon) + ")";
       }},
      {"mpc.u_min < mpc.u_max, each input",
       [](const Config& c) -> std::string {
         for (int i = 0; i < kInputs; ++i)
           if (!(c.mpc.u_min[i] < c.mpc.u_max[i]))
             return kv(c, "mpc.u_min") + ": " + (i ? "yaw" : "pitch") + " must be < mpc.u_max (" +
                    format_real(c.mpc.u_max[i]) + ")";
         return "";
       }},
      {"the trim inputs of the model lie strictly inside (mpc.u_min, mpc.u_max), else the rig cannot hover",
       [](const Config& c) -> std::string {
         const MotorSignals trim = trim_inputs(c.model);
         const double u[kInputs] = {trim.pitch, trim.yaw};
         for (int i = 0; i < kInputs; ++i) {
           const char* name = i ? "yaw" : "pitch";
           if (!std::isfinite(u[i]))
             return std::string("model: the ") + name + " trim input is " + format_real(u[i]) +
                    " (the torque gains are singular): the rig cannot hover";
           if (u[i] > c.mpc.u_min[i] && u[i] < c.mpc.u_max[i]) continue;
           const char* key = u[i] <= c.mpc.u_min[i] ? "mpc.u_min" : "mpc.u_max";
           return kv(c, key) + ": the " + name + " trim input " + format_short(u[i]) +
                  " % (from model.*) must lie strictly inside [mpc.u_min, mpc.u_max], else the rig cannot hover";
         }
         return "";
       }},
      {"faults.* only with dds.transport udp",
       [](const Config& c) -> std::string {
         if (!c.dds.faults.any() || c.dds.transport == DdsTransport::udp) return "";
         return kv(c, "dds.transport") + ": faults.drop_percent and faults.delay_ms need udp (they act on UDP datagrams)";
       }},
      {"plant.physics_step <= mpc.Ts",
       [](const Config& c) -> std::string {
         if (c.plant.rig.physics_step <= c.mpc.Ts) return "";
         return kv(c, "plant.physics_step") + ": must be <= mpc.Ts (" + format_real(c.mpc.Ts) + ")";
       }},
      {"mpc.Ts is an integer multiple of plant.physics_step (within 1e-9 relative)",
       [](const Config& c) -> std::string {
         const double h = c.plant.rig.physics_step, ts = c.mpc.Ts;
         const double n = std::round(ts / h);
         if (n >= 1 && std::abs(n * h - ts) <= kMultipleTolerance * ts) return "";
         return kv(c, "mpc.Ts") + ": must be an integer multiple of plant.physics_step (" + format_real(h) +
                "); Ts/physics_step = " + format_short(ts / h);
       }},
      {"per axis, at most one of prefilter.natural_frequency and prefilter.rise_time is > 0",
       [](const Config& c) -> std::string {
         for (int a = 0; a < kOutputs; ++a)
           if (c.prefilter.natural_frequency[a] > 0 && c.prefilter.rise_time[a] > 0)
             return kv(c, "prefilter.rise_time") + ": " + (a ? "psi" : "theta") +
                    " must be 0 when prefilter.natural_frequency is set (" +
                    format_real(c.prefilter.natural_frequency[a]) + " rad/s): give one of them";
         return "";
       }},
      {"the pre-filter's wn (given or designed) below the Nyquist frequency pi/mpc.Ts, its rise time >= 2 mpc.Ts",
       [](const Config& c) -> std::string {
         const double nyquist = kHalfPi * 2 / c.mpc.Ts;
         for (int a = 0; a < kOutputs; ++a) {
           const char* axis = a ? "psi" : "theta";
           if (c.prefilter.rise_time[a] > 0 && c.prefilter.rise_time[a] < 2 * c.mpc.Ts)
             return kv(c, "prefilter.rise_time") + ": " + axis + " must be 0 or >= 2 mpc.Ts (" +
                    format_real(2 * c.mpc.Ts) + " s)";
           if (!(natural_frequency(c.prefilter, a) < nyquist))
             return kv(c, c.prefilter.rise_time[a] > 0 ? "prefilter.rise_time" : "prefilter.natural_frequency") + ": " +
                    axis + " gives wn = " + format_short(natural_frequency(c.prefilter, a)) +
                    " rad/s, must be below the Nyquist frequency pi/mpc.Ts (" + format_short(nyquist) + " rad/s)";
         }
         return "";
       }},
      {"setpoints.theta_min < setpoints.theta_max",
       [](const Config& c) -> std::string {
         if (c.setpoints.theta_min < c.setpoints.theta_max) return "";
         return kv(c, "setpoints.theta_min") + ": must be < setpoints.theta_max (" +
                format_real(c.setpoints.theta_max) + ")";
       }},
      {"setpoints.psi_min < setpoints.psi_max",
       [](const Config& c) -> std::string {
         if (c.setpoints.psi_min < c.setpoints.psi_max) return "";
         return kv(c, "setpoints.psi_min") + ": must be < setpoints.psi_max (" + format_real(c.setpoints.psi_max) +
                ")";
       }},
      {"with plant.pitch_stops: -plant.pitch_stop < setpoints.theta_min and setpoints.theta_max < plant.pitch_stop",
       [](const Config& c) -> std::string {
         if (!c.plant.rig.pitch_stops) return "";
         const double stop = c.plant.rig.pitch_stop;
         if (!(c.setpoints.theta_min > -stop))
           return kv(c, "setpoints.theta_min") + ": must be > -plant.pitch_stop (" + format_real(-stop) +
                  ") when plant.pitch_stops is on";
         if (!(c.setpoints.theta_max < stop))
           return kv(c, "setpoints.theta_max") + ": must be < plant.pitch_stop (" + format_real(stop) +
                  ") when plant.pitch_stops is on";
         return "";
       }},
      {"with plant.pitch_stops: |plant.initial.theta| <= plant.pitch_stop",
       [](const Config& c) -> std::string {
         if (!c.plant.rig.pitch_stops || std::abs(c.plant.initial.theta) <= c.plant.rig.pitch_stop) return "";
         return kv(c, "plant.initial.theta") + ": must be within +-plant.pitch_stop (" +
                format_real(c.plant.rig.pitch_stop) + ") when plant.pitch_stops is on";
       }},
      {"estimator.derivative_filter.cutoff_hz < Nyquist 1/(2 mpc.Ts)",
       [](const Config& c) -> std::string {
         const double nyquist = 1.0 / (2.0 * c.mpc.Ts);
         if (c.estimator.derivative_filter.cutoff_hz < nyquist) return "";
         return kv(c, "estimator.derivative_filter.cutoff_hz") + ": must be below the Nyquist frequency 1/(2 mpc.Ts) (" +
                format_real(nyquist) + " Hz)";
       }},
      {"run.duration >= 10 mpc.Ts (a shorter run cannot show a step response)",
       [](const Config& c) -> std::string {
         const std::string why = check_duration(c.duration, c.mpc.Ts);
         return why.empty() ? "" : kv(c, "run.duration") + ": " + why;
       }},
      {"timeouts.command > mpc.Ts and timeouts.estimate > mpc.Ts (one sample must not time out)",
       [](const Config& c) -> std::string {
         const std::pair<const char*, double> timeouts[] = {{"timeouts.command", c.command_timeout},
                                                            {"timeouts.estimate", c.estimate_timeout}};
         for (const auto& [key, timeout] : timeouts)
           if (!(timeout > c.mpc.Ts))
             return kv(c, key) + ": must be > mpc.Ts (" + format_real(c.mpc.Ts) +
                    "), else every sample would time out";
         return "";
       }},
  };
  return table;
}

// The range check of one key: "" or "value: why".
std::string check_range(const Param& p, const Ref& r, const Value& v) {
  const std::string head = p.key + " = " + format_value(p, r, v, message_quote) + ": ";
  switch (r.kind) {
    case Kind::boolean:
      return "";
    case Kind::choice: {
      const int i = int(v[0]);
      if (i >= 0 && i < int(p.names.size())) return "";
      std::string s = head + "must be one of";
      for (const auto& n : p.names) s += " " + n;
      return s;
    }
    case Kind::text:
    case Kind::text_list:
      for (const std::string& t : v.texts)
        if (!p.text_rule.accepts(t)) return head + message_quote(t) + " is not " + p.text_rule.text;
      return "";
    case Kind::real:
    case Kind::integer:
    case Kind::pair:
      break;
  }
  const int n = r.kind == Kind::pair ? 2 : 1;
  for (int i = 0; i < n; ++i) {
    const std::string who = n == 2 ? p.names[i] + " " : "";
    if (!std::isfinite(v[i])) return head + who + "must be finite";
    if (!p.range.contains(v[i])) return head + who + p.range.rule() + (p.unit == "-" ? "" : " " + p.unit);
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// Parsing.

[[noreturn]] void fail(const std::string& message) { throw ConfigError(message); }

// A walk of a YAML document as its readers walk it, following every alias. It never ends if an
// alias refers to one of its own containers, and it takes exponential time through aliases of
// aliases of lists (the "billion laughs"): either makes the document unreadable.
struct AliasWalk {
  static constexpr std::size_t kMaxNodes = 100000;  // a config has a few hundred
  std::vector<YAML::Node> ancestors;
  std::size_t nodes = 0;
  int line = -1;  // of the node where the walk stopped
  const char* why = nullptr;

  bool stop(const YAML::Node& node, const char* reason) {
    line = node.Mark().line + 1;
    why = reason;
    return false;
  }

  // False once the document is found unreadable.
  bool visit(const YAML::Node& node) {
    for (const YAML::Node& a : ancestors)
      if (a.is(node)) return stop(node, "an alias refers to a node that contains it (an anchor used inside itself)");
    if (++nodes > kMaxNodes) return stop(node, "its aliases expand it to more than 100000 nodes");
    if (!node.IsSequence() && !node.IsMap()) return true;
    ancestors.push_back(node);
    bool ok = true;
    for (auto it = node.begin(); it != node.end() && ok; ++it)
      ok = node.IsMap() ? visit(it->first) && visit(it->second) : visit(*it);
    ancestors.pop_back();
    return ok;
  }
};

// Edit distance, for "did you mean".
std::size_t distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string last_part(const std::string& key) { return key.substr(key.rfind('.') + 1); }

std::string unknown_key(const std::string& key, const std::vector<std::string>& known) {
  std::string best;
  std::size_t best_d = 3;
  for (const std::string& k : known) {
    const std::size_t d = last_part(k) == last_part(key) ? 0 : distance(k, key);
    if (d < best_d) best_d = d, best = k;
  }
  return "unknown key '" + key + "'" + (best.empty() ? "" : " (did you mean '" + best + "'?)");
}

std::vector<std::string> all_paths() {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const Param& p : params()) {
    for (std::size_t dot = p.key.find('.'); dot != std::string::npos; dot = p.key.find('.', dot + 1))
      if (seen.insert(p.key.substr(0, dot)).second) out.push_back(p.key.substr(0, dot));
    out.push_back(p.key);
  }
  return out;
}

// The full path of a map key; keys must be plain scalars and appear once per map.
std::string map_key(const YAML::Node& key, const std::string& prefix, std::set<std::string>& seen) {
  if (!key.IsScalar()) fail((prefix.empty() ? "" : prefix + ": ") + "key " + shown(key) + " is not a name");
  const std::string full = prefix.empty() ? key.Scalar() : prefix + "." + key.Scalar();
  if (!seen.insert(key.Scalar()).second) fail("duplicate key '" + full + "'");
  return full;
}

Value parse_leaf(const Param& p, Kind kind, const YAML::Node& node, double int_min, double int_max) {
  const std::string head = p.key + " = " + shown(node) + ": ";
  Value v{};
  switch (kind) {
    case Kind::real: {
      const std::string why = to_number(node, v[0]);
      if (!why.empty()) fail(head + why);
      return v;
    }
    case Kind::integer: {
      const std::string why = to_number(node, v[0]);
      if (!why.empty()) fail(head + why);
      if (v[0] != std::floor(v[0])) fail(head + "not an integer");
      if (v[0] < int_min || v[0] > int_max)
        fail(head + "not a valid integer (outside [" + format_real(int_min) + ", " + format_real(int_max) + "])");
      return v;
    }
    case Kind::boolean: {
      bool b = false;
      if (!node.IsScalar() || !YAML::convert<bool>::decode(node, b)) fail(head + "not a bool (true or false)");
      v[0] = b ? 1 : 0;
      return v;
    }
    case Kind::pair: {
      const std::string rule = "needs exactly 2 numbers [" + p.names[0] + ", " + p.names[1] + "]";
      if (!node.IsSequence() || node.size() != 2) fail(head + rule);
      for (std::size_t i = 0; i < 2; ++i) {
        const std::string why = to_number(node[i], v[i]);
        if (!why.empty()) fail(head + p.names[i] + " is " + why);
      }
      return v;
    }
    case Kind::choice: {
      for (std::size_t i = 0; i < p.names.size(); ++i)
        if (node.IsScalar() && node.Scalar() == p.names[i]) return Value{{double(i), 0}, {}};
      std::string s = head + "must be one of";
      for (std::size_t i = 0; i < p.names.size(); ++i) s += (i ? ", " : " ") + p.names[i];
      fail(s);
    }
    case Kind::text:
      if (node.IsNull()) return Value{{0, 0}, {""}};
      if (!node.IsScalar()) fail(head + "must be " + p.text_rule.text);
      return Value{{0, 0}, {node.Scalar()}};
    case Kind::text_list: {
      if (node.IsNull()) return v;
      const std::string rule = "must be a list [...] of " + p.text_rule.text;
      if (!node.IsSequence()) fail(head + rule);
      for (const auto& item : node) {
        if (!item.IsScalar()) fail(head + rule);
        v.texts.push_back(item.Scalar());
      }
      return v;
    }
  }
  fail(head + "unsupported kind");
}

struct Override {
  const Param* param;
  Value value;
};

void parse_map(const YAML::Node& map, const std::string& prefix, Config& config, std::vector<Override>& mismatch) {
  std::set<std::string> seen;
  for (const auto& entry : map) {
    const std::string key = map_key(entry.first, prefix, seen);
    const YAML::Node& value = entry.second;
    if (const Param* p = find_param(key)) {
      const Ref r = p->ref(config);
      const Value v = parse_leaf(*p, r.kind, value, r.int_min, r.int_max);
      if (p->mismatch)
        mismatch.push_back({p, v});
      else
        r.set(v);
    } else if (is_section(key)) {
      if (value.IsNull()) continue;  // an empty section
      if (!value.IsMap()) fail(key + " = " + shown(value) + ": must be a section (a map of keys)");
      parse_map(value, key, config, mismatch);
    } else {
      fail(unknown_key(key, all_paths()));
    }
  }
}

Config parse_config_unprefixed(const std::string& text) {
  const YAML::Node root = load_yaml_document(text);
  Config config = default_config();
  if (root.IsNull()) return config;  // an empty file: the defaults
  if (!root.IsMap()) fail("the document must be a map of sections (model, plant, mpc, ...), not " + shown(root));
  std::vector<Override> mismatch;
  parse_map(root, "", config, mismatch);
  config.plant.params = config.model;
  for (const Override& o : mismatch) o.param->ref(config).set(o.value);
  validate(config);
  return config;
}

// ---------------------------------------------------------------------------------------------
// describe_config(): nested YAML, one key a line with its comment.

std::string comment_of(const Param& p, const Ref& r) {
  std::string range;
  switch (r.kind) {
    case Kind::boolean:
      range = "true/false";
      break;
    case Kind::choice:
      for (std::size_t i = 0; i < p.names.size(); ++i) range += (i ? "|" : "") + p.names[i];
      break;
    case Kind::pair:
      range = p.range.text() + " each of [" + p.names[0] + ", " + p.names[1] + "]";
      break;
    case Kind::integer:
      range = "integer " + p.range.text();
      break;
    case Kind::real:
      range = p.range.text();
      break;
    case Kind::text:
      range = p.text_rule.text;
      break;
    case Kind::text_list:
      range = "a list of " + p.text_rule.text;
      break;
  }
  return p.unit + ", " + range + ", " + p.description;
}

std::string padded(std::string line, std::size_t column) {
  if (line.size() < column) line.append(column - line.size(), ' ');
  return line;
}

// Scenario helpers.
double parse_number(const YAML::Node& node, const std::string& key) {
  double x = 0;
  const std::string why = to_number(node, x);
  if (!why.empty()) fail(key + " = " + shown(node) + ": " + why);
  return x;
}

Scenario parse_scenario_unprefixed(const std::string& text, const Config& config) {
  const YAML::Node root = load_yaml_document(text);
  if (!root.IsMap()) fail("the document must be a map {duration: s, setpoints: [{t, theta, psi}, ...]}, not " + shown(root));
  Scenario s;
  bool has_duration = false, has_setpoints = false;
  std::set<std::string> seen;
  YAML::Node list;
  for (const auto& entry : root) {
    const std::string key = map_key(entry.first, "", seen);
    if (key == "duration") {
      s.duration = parse_number(entry.second, key);
      const std::string why = check_duration(s.duration, config.mpc.Ts);
      if (!why.empty()) fail("duration = " + format_real(s.duration) + ": " + why);
      has_duration = true;
    } else if (key == "setpoints") {
      list = entry.second;
      has_setpoints = true;
    } else {
      fail(unknown_key(key, {"duration", "setpoints"}));
    }
  }
  if (!has_duration) fail("missing key 'duration' (s)");
  if (!has_setpoints) fail("missing key 'setpoints' (a list of {t, theta, psi})");
  if (!list.IsSequence() || list.size() == 0)
    fail("setpoints = " + shown(list) + ": must be a non-empty list of {t, theta, psi}");
  // The controller holds every pending set-point in a fixed schedule; a longer list would be
  // refused, entry by entry, after the nodes have started.
  if (list.size() > std::size_t(SetpointSchedule::kCapacity))
    fail("setpoints: " + std::to_string(list.size()) + " entries: at most " +
         std::to_string(SetpointSchedule::kCapacity) + " (the controller's set-point schedule holds that many)");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where = "setpoints[" + std::to_string(i) + "]";
    const YAML::Node& e = list[i];
    if (!e.IsMap()) fail(where + " = " + shown(e) + ": must be a map {t, theta, psi}");
    ScenarioStep step{};
    double* fields[3] = {&step.t, &step.theta, &step.psi};
    const char* names[3] = {"t", "theta", "psi"};
    bool given[3] = {false, false, false};
    std::set<std::string> entry_seen;
    for (const auto& kv : e) {
      const std::string key = map_key(kv.first, where, entry_seen);
      const std::string name = kv.first.Scalar();
      int k = 0;
      while (k < 3 && name != names[k]) ++k;
      if (k == 3) fail(unknown_key(key, {where + ".t", where + ".theta", where + ".psi"}));
      *fields[k] = parse_number(kv.second, key);
      given[k] = true;
    }
    for (int k = 0; k < 3; ++k)
      if (!given[k]) fail(where + ": missing key '" + names[k] + "'");
    if (step.t < 0 || step.t > s.duration)
      fail(where + ".t = " + format_real(step.t) + ": outside [0, " + format_real(s.duration) + "] s (duration)");
    if (i > 0 && step.t < s.steps.back().t)
      fail(where + ".t = " + format_real(step.t) + ": must be >= setpoints[" + std::to_string(i - 1) + "].t (" +
           format_real(s.steps.back().t) + "): times must not decrease");
    const std::string why = check_setpoint(step.theta, step.psi, config.setpoints);
    if (!why.empty()) fail(where + "." + why);
    s.steps.push_back(step);
  }
  return s;
}

}  // namespace

YAML::Node load_yaml_document(const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    fail("line " + std::to_string(e.mark.line + 1) + ", column " + std::to_string(e.mark.column + 1) +
         ": YAML syntax error: " + e.msg);
  } catch (const YAML::Exception& e) {
    fail(std::string("YAML error: ") + e.what());
  }
  AliasWalk walk;
  if (!walk.visit(root)) fail("line " + std::to_string(walk.line) + ": " + walk.why);
  return root;
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot read file: " + std::strerror(errno));
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// ---------------------------------------------------------------------------------------------

// ROS 2's domain variable, the domain when neither the config nor --domain names one.
int ros_domain_id() {
  const char* text = std::getenv("ROS_DOMAIN_ID");
  if (text == nullptr || *text == 0) return 0;
  char* end = nullptr;
  const long id = std::strtol(text, &end, 10);
  if (*end != 0 || id < 0 || id > 232)
    throw ConfigError(std::string("ROS_DOMAIN_ID = '") + text + "': must be a DDS domain id 0..232 (or unset)");
  return int(id);
}

Config default_config() {
  Config c;
  c.dds.domain = ros_domain_id();
  c.plant.params = c.model;
  validate(c);
  return c;
}

Config parse_config(const std::string& yaml_text, const std::string& origin) {
  try {
    return parse_config_unprefixed(yaml_text);
  } catch (const ConfigError& e) {
    throw ConfigError(origin + ": " + e.what());
  }
}

Config load_config(const std::string& path) { return parse_config(read_text_file(path), path); }

int key_values(const std::string& key) {
  const Param* p = find_param(key);
  if (!p) return 0;
  Config c;
  return p->ref(c).kind == Kind::pair ? 2 : 1;
}

void validate(const Config& config) {
  Config c = config;  // the accessors are non-const; nothing is written
  for (const Param& p : params()) {
    const Ref r = p.ref(c);
    const std::string why = check_range(p, r, r.get());
    if (!why.empty()) throw ConfigError(why);
  }
  for (const Rule& rule : rules()) {
    const std::string why = rule.check(c);
    if (!why.empty()) throw ConfigError(why);
  }
}

std::string describe_config(const Config& config) {
  constexpr std::size_t kCommentColumn = 44;
  Config c = config;
  std::ostringstream out;
  out << "# heli configuration: every key with its current value, then  # unit, range, description.\n"
         "# Any subset of it is a valid config file; omitted keys keep their built-in defaults.\n";
  std::vector<std::string> open;  // the sections of the previous key
  for (const Param& p : params()) {
    std::vector<std::string> parts;
    for (std::size_t b = 0, e; b <= p.key.size(); b = e + 1) {
      e = p.key.find('.', b);
      if (e == std::string::npos) e = p.key.size();
      parts.push_back(p.key.substr(b, e - b));
    }
    const std::vector<std::string> sections(parts.begin(), parts.end() - 1);
    std::size_t common = 0;
    while (common < open.size() && common < sections.size() && open[common] == sections[common]) ++common;
    std::string path;
    for (std::size_t i = 0; i < sections.size(); ++i) {
      path += (i ? "." : "") + sections[i];
      if (i < common) continue;
      out << padded(std::string(2 * i, ' ') + sections[i] + ":", kCommentColumn) << "# "
          << section_description(path) << "\n";
    }
    open = sections;
    const Ref r = p.ref(c);
    const Value v = r.get();
    std::string line = std::string(2 * sections.size(), ' ');
    if (p.mismatch) {
      // Same as the model: shown commented out, so that it follows model.* when that is edited.
      const Param* model = find_param("model." + parts.back());
      const Value mv = model->ref(c).get();
      if (mv == v && mv.texts == v.texts) line += "# ";
    }
    line += parts.back() + ": " + format_value(p, r, v, quoted);
    out << padded(line, kCommentColumn) << "# " << comment_of(p, r) << "\n";
  }
  out << "# Consistency rules (checked after the ranges above):\n";
  for (const Rule& rule : rules()) out << "#   - " << rule.statement << "\n";
  return out.str();
}

IncrementalModel controller_model(const Config& config) {
  return incremental_model(zoh_discretize(continuous_model(config.model), config.mpc.Ts));
}

Scenario default_scenario() {
  Scenario s;
  s.duration = 60.0;
  s.steps = {{0, 0, 0}, {2, 0.2, 0}, {17, 0, 0}, {32, 0, 0.3}, {47, 0, 0}};
  return s;
}

Scenario parse_scenario(const std::string& yaml_text, const std::string& origin, const Config& config) {
  try {
    return parse_scenario_unprefixed(yaml_text, config);
  } catch (const ConfigError& e) {
    throw ConfigError(origin + ": " + e.what());
  }
}

Scenario load_scenario(const std::string& path, const Config& config) {
  return parse_scenario(read_text_file(path), path, config);
}

std::string check_setpoint(double theta, double psi, const SetpointLimits& limits) {
  const struct {
    const char* name;
    double value, lo, hi;
  } axes[] = {{"theta", theta, limits.theta_min, limits.theta_max}, {"psi", psi, limits.psi_min, limits.psi_max}};
  for (const auto& a : axes) {
    if (!std::isfinite(a.value)) return std::string(a.name) + " = " + format_real(a.value) + ": not finite";
    if (a.value < a.lo || a.value > a.hi)
      return std::string(a.name) + " = " + format_real(a.value) + ": outside [" + format_real(a.lo) + ", " +
             format_real(a.hi) + "] rad";
  }
  return "";
}

}  // namespace heli
