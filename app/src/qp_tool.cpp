#include "qp_tool.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "heli/controller/qp_file.hpp"
#include "heli/controller/incremental_mpc.hpp"

namespace heli {

constexpr int kMaxQpSize = kMaxDecisionVariables;  // read_qp_file refuses larger QPs

int run_qp_tool(const std::string& path, const std::string& out_path) {
  std::vector<QpRecord> qps;
  try {
    qps = read_qp_file(path);
  } catch (const QpFileError& e) {
    std::cerr << "heli: " << e.what() << "\n";
    return 2;
  }
  if (qps.empty()) {
    std::cerr << path << ": no QP in the file\n";
    return 2;
  }
  using Solver = DualActiveSetQp<double, kMaxQpSize, kMaxQpSize>;
  Solver solver;
  std::ofstream out;
  if (!out_path.empty()) {
    out.open(out_path);
    if (!out) throw std::runtime_error("cannot write " + out_path);
    out.precision(17);
  }
  std::vector<double> times;
  double worst = 0;
  int not_optimal = 0;
  const QpRecord* configured = nullptr;
  for (const QpRecord& qp : qps) {
    if (configured == nullptr || qp.H != configured->H || qp.A != configured->A) {  // factor H once
      if (!solver.configure(qp.H, qp.A)) {
        std::cerr << path << ": qp " << qp.index << ": H is not positive definite\n";
        return 2;
      }
      configured = &qp;
    }
    const Solver::Vector f = qp.f, lb = qp.lb, ub = qp.ub;
    const Solver::RowVector lbA = qp.lbA, ubA = qp.ubA;
    const auto t0 = std::chrono::steady_clock::now();
    const QpStatus status = solver.solve(f, lb, ub, lbA, ubA);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (status != QpStatus::optimal) {
      ++not_optimal;
      std::cerr << "qp " << qp.index << ": " << to_string(status) << "\n";
    } else {
      worst = std::max(worst, (solver.x() - qp.x).cwiseAbs().maxCoeff());
    }
    if (out.is_open()) {
      out << qp.index;
      for (int i = 0; i < solver.x().size(); ++i) out << ' ' << (status == QpStatus::optimal ? solver.x()(i) : NAN);
      out << '\n';
    }
  }
  std::sort(times.begin(), times.end());
  const auto at = [&](double q) { return times[std::size_t(q * (times.size() - 1))] * 1e6; };
  std::printf("%zu QPs: solve time median %.3f us, p99 %.3f us, max %.3f us; largest |x - x_file| %.3e; %d not optimal\n",
              qps.size(), at(0.5), at(0.99), times.back() * 1e6, worst, not_optimal);
  return not_optimal == 0 ? 0 : 1;
}

}  // namespace heli
