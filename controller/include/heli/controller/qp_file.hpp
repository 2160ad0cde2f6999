// Reader of the `heli_qp_v1` text format (QPs of our MPC with certified optima; format in
// tests/data/README.md). Host-only: throws QpFileError naming the file, the line and the problem.
#pragma once

#include <Eigen/Dense>
#include <stdexcept>
#include <string>
#include <vector>

namespace heli {

struct QpRecord {
  int index = 0;
  std::string set;
  Eigen::VectorXd xi, ysp, uprev;
  Eigen::MatrixXd H, A;
  Eigen::VectorXd f, lbA, ubA, lb, ub, x;
  Eigen::VectorXi active;  // -1 lower, 0 inactive, +1 upper; bounds first, then rows of A
  double obj = 0;
};

class QpFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::vector<QpRecord> read_qp_file(const std::string& path);

}  // namespace heli
