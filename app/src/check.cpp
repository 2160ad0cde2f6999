#include "check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <stdexcept>
#include <vector>

#include "heli/config/config.hpp"
#include "heli/controller/incremental_mpc.hpp"
#include "heli/controller/reference.hpp"
#include "heli/controller/setpoint_schedule.hpp"
#include "heli/monitor/csv_table.hpp"

namespace heli {
namespace {

using Mpc = IncrementalMpc<double>;

constexpr double kKktTolerance = 1e-9;  // relative, as the QP's feasibility tolerance

// One recorded decision: what the controller computed u(k) from, and what it commanded.
struct Decision {
  long k = 0, epoch = 0;
  double stamp = 0;
  Mpc::IncrementalState xi;
  Mpc::Output ysp;
  Mpc::Input u_prev, u, du;
  int qp_status = 0;
};

std::vector<Decision> read_decisions(const std::string& path) {
  const CsvTable t = CsvTable::read(path);
  std::vector<Decision> out(t.rows());
  auto fill = [&](const std::string& name, auto&& set) {
    const std::vector<double>& column = t.column(name);
    for (std::size_t r = 0; r < out.size(); ++r) set(out[r], column[r]);
  };
  fill("k", [](Decision& d, double v) { d.k = long(v); });
  fill("epoch", [](Decision& d, double v) { d.epoch = long(v); });
  fill("stamp", [](Decision& d, double v) { d.stamp = v; });
  fill("qp_status", [](Decision& d, double v) { d.qp_status = int(v); });
  for (int i = 0; i < kIncrementalStates; ++i)
    fill("xi_" + std::to_string(i), [i](Decision& d, double v) { d.xi(i) = v; });
  for (int i = 0; i < kInputs; ++i) {
    fill("u_prev_" + std::to_string(i), [i](Decision& d, double v) { d.u_prev(i) = v; });
    fill("setpoint_" + std::to_string(i), [i](Decision& d, double v) { d.ysp(i) = v; });
  }
  fill("vm_pitch", [](Decision& d, double v) { d.u(0) = v; });
  fill("vm_yaw", [](Decision& d, double v) { d.u(1) = v; });
  fill("du_pitch", [](Decision& d, double v) { d.du(0) = v; });
  fill("du_yaw", [](Decision& d, double v) { d.du(1) = v; });
  return out;
}

// The rows of eq (24) written out from their definition: row 2j+i sums du of input i over
// steps 0..j, so that u(k+j) = u(k-1) + row' du (independent of how the MPC builds its own).
Eigen::MatrixXd cumulative_rows(int m) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(kInputs * m, kInputs * m);
  for (int j = 0; j < m; ++j)
    for (int l = 0; l <= j; ++l)
      for (int i = 0; i < kInputs; ++i) A(kInputs * j + i, kInputs * l + i) = 1;
  return A;
}

// The worst relative violation of each KKT condition at the re-solved du*.
struct Kkt {
  double primal = 0, dual = 0, complementarity = 0, stationarity = 0;
};

// Constraint c = 2 i + side as the solver numbers its active set: i < n the bound of du_i, else
// row i - n; side 0 lower, 1 upper, written as n_c' du >= b_c.
Kkt kkt_of(const Mpc& mpc, const Eigen::MatrixXd& A) {
  const auto& qp = mpc.qp();
  const int n = qp.variables(), rows = int(A.rows());
  const Eigen::VectorXd x = qp.x(), f = mpc.gradient();
  const Eigen::MatrixXd H = mpc.hessian();
  const Eigen::VectorXd lb = mpc.lower_rate_bounds(), ub = mpc.upper_rate_bounds();
  const Eigen::VectorXd lbA = mpc.lower_row_bounds(), ubA = mpc.upper_row_bounds();
  auto normal = [&](int c) -> Eigen::VectorXd {
    const int i = c >> 1;
    Eigen::VectorXd v = i < n ? Eigen::VectorXd(Eigen::VectorXd::Unit(n, i)) : Eigen::VectorXd(A.row(i - n).transpose());
    return (c & 1) ? Eigen::VectorXd(-v) : v;
  };
  auto bound = [&](int c) {
    const int i = c >> 1;
    if (i < n) return (c & 1) ? -ub(i) : lb(i);
    return (c & 1) ? -ubA(i - n) : lbA(i - n);
  };
  const Eigen::VectorXd Hx = H * x;
  const double gradient_scale = std::max({1.0, f.cwiseAbs().maxCoeff(), Hx.cwiseAbs().maxCoeff()});
  Kkt r;
  for (int c = 0; c < 2 * (n + rows); ++c)
    r.primal = std::max(r.primal, (bound(c) - normal(c).dot(x)) / std::max(1.0, std::abs(bound(c))));
  Eigen::VectorXd g = Hx + f;
  for (int a = 0; a < qp.active_count(); ++a) {
    const int c = qp.active_constraint(a);
    const double lambda = qp.multiplier(a);
    const double slack = normal(c).dot(x) - bound(c);
    r.dual = std::max(r.dual, -lambda / gradient_scale);
    r.complementarity =
        std::max(r.complementarity, std::abs(lambda * slack) / (gradient_scale * std::max(1.0, std::abs(bound(c)))));
    g -= lambda * normal(c);
  }
  r.stationarity = g.cwiseAbs().maxCoeff() / gradient_scale;
  return r;
}

struct Summary {
  long optimal = 0, held = 0;
  Kkt worst;
  double move = 0;  // worst |du(k) - du*(k|k)|, relative
};

std::string text(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

const char* input_name(int i) { return i == 0 ? "pitch" : "yaw"; }

// The command itself, exactly: within the bounds and the rate limit.
std::string check_command(const MpcTuning& t, const Decision& d) {
  for (int i = 0; i < kInputs; ++i) {
    if (!(d.u(i) >= t.u_min[i] && d.u(i) <= t.u_max[i]))
      return std::string("u_") + input_name(i) + " = " + text(d.u(i)) + " % outside [" + text(t.u_min[i]) + ", " +
             text(t.u_max[i]) + "] (mpc.u_min, mpc.u_max)";
    if (!(std::abs(d.du(i)) <= t.du_max[i]))
      return std::string("du_") + input_name(i) + " = " + text(d.du(i)) + " % beyond the rate limit " + text(t.du_max[i]);
  }
  return "";
}

// The set-points a decision was computed from: the recorded y_sp(k), and with preview
// y_sp(k+1..k+p) rebuilt the controller's way from the schedule it received (setpoint.csv).
class Previewer {
 public:
  Previewer(const Config& config, const std::string& run_dir) : on_(config.mpc.preview) {
    if (!on_) return;
    reference_.configure(config.prefilter, config.mpc.Ts, config.mpc.prediction_horizon, true);
    const CsvTable t = CsvTable::read(run_dir + "/setpoint.csv");
    for (std::size_t r = 0; r < t.rows(); ++r)
      entries_.push_back({t.column("stamp")[r], t.column("theta")[r], t.column("psi")[r]});
  }
  // "" and the preview ready for d, or why the recorded set-point is not the rebuilt one.
  std::string prepare(const Decision& d) {
    if (!on_) return "";
    if (d.epoch != epoch_ || d.k != k_ + 1) restart(d);  // as the controller resyncs
    epoch_ = d.epoch;
    k_ = d.k;
    const Mpc::Output& r = reference_.advance(schedule_, d.stamp);
    if ((r - d.ysp).cwiseAbs().maxCoeff() > kKktTolerance)
      return "the recorded set-point [" + text(d.ysp(0)) + ", " + text(d.ysp(1)) +
             "] is not the one rebuilt from setpoint.csv [" + text(r(0)) + ", " + text(r(1)) +
             "] (mpc.preview is on: the schedule must be known before the flight)";
    return "";
  }
  const Mpc::Step& step(Mpc& mpc, const Decision& d) const {
    return on_ ? mpc.step(d.xi, reference_.preview(), d.u_prev) : mpc.step(d.xi, d.ysp, d.u_prev);
  }

 private:
  void restart(const Decision& d) {
    schedule_ = SetpointSchedule();
    for (std::size_t i = 0; i < entries_.size(); ++i) schedule_.add(entries_[i], std::uint32_t(i), 0);
    reference_.reset(d.xi.tail<kOutputs>());
  }
  bool on_;
  ReferenceTrajectory reference_;
  SetpointSchedule schedule_;
  std::vector<SetpointSchedule::Entry> entries_;
  long epoch_ = -1, k_ = -2;
};

std::string check_held(const Previewer& preview, Mpc& mpc, const Decision& d) {
  const Mpc::Step& step = preview.step(mpc, d);
  if (int(step.status) != d.qp_status)
    return std::string("recorded as held (QP status ") + std::to_string(d.qp_status) + "), but the rebuilt QP is " +
           to_string(step.status);
  const MpcTuning& t = mpc.tuning();
  for (int i = 0; i < kInputs; ++i) {
    const double hold = std::min(std::max(d.u_prev(i), t.u_min[i]), t.u_max[i]);
    if (d.u(i) != hold)
      return std::string("held, but u_") + input_name(i) + " = " + text(d.u(i)) + " is not u(k-1) clipped (" + text(hold) + ")";
  }
  return "";
}

std::string check_optimal(const Previewer& preview, Mpc& mpc, const Eigen::MatrixXd& A, const Decision& d, Summary& s) {
  const Mpc::Step& step = preview.step(mpc, d);
  if (step.status != QpStatus::optimal)
    return std::string("the QP rebuilt from the recording is ") + to_string(step.status) +
           ", the controller found it optimal";
  if (mpc.qp().rows() != A.rows())
    return "the controller's QP has " + std::to_string(mpc.qp().rows()) + " constraint rows, eq (24) has " +
           std::to_string(A.rows());
  const Kkt r = kkt_of(mpc, A);
  const std::pair<const char*, double> conditions[] = {{"primal feasibility", r.primal},
                                                       {"dual feasibility (a multiplier < 0)", r.dual},
                                                       {"complementarity", r.complementarity},
                                                       {"stationarity H du + f - N lambda", r.stationarity}};
  for (const auto& [name, value] : conditions)
    if (value > kKktTolerance) return std::string(name) + " of the re-solved QP violated by " + text(value) + " (relative)";
  s.worst.primal = std::max(s.worst.primal, r.primal);
  s.worst.dual = std::max(s.worst.dual, r.dual);
  s.worst.complementarity = std::max(s.worst.complementarity, r.complementarity);
  s.worst.stationarity = std::max(s.worst.stationarity, r.stationarity);

  const MpcTuning& t = mpc.tuning();
  const Mpc::Input optimum = mpc.qp().x().head<kInputs>();
  double scale = 1;
  for (int i = 0; i < kInputs; ++i) scale = std::max(scale, t.du_max[i]);  // du's own bound, 5 %
  const double move = (d.du - optimum).cwiseAbs().maxCoeff() / scale;
  if (move > kKktTolerance)
    return "the recorded move du = [" + text(d.du(0)) + ", " + text(d.du(1)) + "] is not the optimum's first block [" +
           text(optimum(0)) + ", " + text(optimum(1)) + "]: off by " + text(move) + " (relative)";
  s.move = std::max(s.move, move);
  // The projection onto the bounds may move u(k) off u(k-1) + du(k) by the QP's tolerance.
  for (int i = 0; i < kInputs; ++i)
    if (std::abs(d.u(i) - (d.u_prev(i) + d.du(i))) > kKktTolerance * scale)
      return std::string("u_") + input_name(i) + " = " + text(d.u(i)) + " is not u(k-1) + du = " +
             text(d.u_prev(i) + d.du(i));
  return "";
}

}  // namespace

int run_check(const std::string& run_dir, const std::string& config_path) {
  const std::string config_file = config_path.empty() ? run_dir + "/config.yaml" : config_path;
  const std::string commands_file = run_dir + "/actuator_command.csv";
  Config config;
  std::vector<Decision> decisions;
  try {
    config = load_config(config_file);
    if (!std::filesystem::exists(commands_file))
      throw std::runtime_error(commands_file + ": no such file (a run with the MPC on the board records none)");
    decisions = read_decisions(commands_file);
  } catch (const std::exception& e) {
    std::cerr << "heli check: " << e.what() << "\n";
    return 2;
  }
  if (decisions.empty()) {
    std::cerr << "heli check: " << commands_file << ": no decision recorded\n";
    return 2;
  }
  Mpc mpc;
  if (!mpc.configure(controller_model(config), config.mpc)) {
    std::cerr << "heli check: " << config_file << ": the MPC cannot be built (H is not positive definite)\n";
    return 2;
  }
  const Eigen::MatrixXd A = cumulative_rows(config.mpc.control_horizon);
  std::optional<Previewer> preview;
  try {
    preview.emplace(config, run_dir);
  } catch (const std::exception& e) {
    std::cerr << "heli check: " << e.what() << "\n";
    return 2;
  }
  Summary s;
  for (const Decision& d : decisions) {
    const bool optimal = d.qp_status == int(QpStatus::optimal);
    std::string why = check_command(config.mpc, d);
    if (why.empty()) why = preview->prepare(d);
    if (why.empty()) why = optimal ? check_optimal(*preview, mpc, A, d, s) : check_held(*preview, mpc, d);
    if (!why.empty()) {
      std::cerr << "heli check: " << commands_file << ": k=" << d.k << ": " << why << "\n";
      return 1;
    }
    ++(optimal ? s.optimal : s.held);
  }
  std::printf(
      "heli check: %zu decisions checked (%ld optimal, %ld held), all within 1e-9: worst relative stationarity %.2e, "
      "primal %.2e, dual %.2e, complementarity %.2e, first move vs re-solve %.2e; commands within bounds exactly\n",
      decisions.size(), s.optimal, s.held, s.worst.stationarity, s.worst.primal, s.worst.dual, s.worst.complementarity,
      s.move);
  return 0;
}

}  // namespace heli
