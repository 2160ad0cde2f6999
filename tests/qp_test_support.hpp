// Shared by the QP and MPC tests: the certified QP file and a KKT check of a solution.
#pragma once

#include <Eigen/Dense>
#include <string>

#include "heli/controller/qp_file.hpp"

namespace heli::test {

inline std::string qp_file_path() { return HELI_TEST_DATA_DIR "/mpc_qps.txt"; }

struct KktReport {
  double stationarity = 0;  // |H x + f - A_all' lambda|_inf
  double primal = 0;        // largest constraint violation
  double dual = 0;          // most negative multiplier (as a positive number)
  double complementarity = 0;  // largest |lambda_i * slack_i|
};

}  // namespace heli::test
