// `heli check RUN`: re-checks every decision the controller recorded in RUN/actuator_command.csv.
//
// For decision k the QP (20)-(24) is rebuilt from RUN/config.yaml and the recorded x_i(k), u(k-1)
// and y_sp, by the controller's own code (controller_model(), IncrementalMpc::form_qp), and solved
// again. What is certified, per decision:
// - an optimal one (qp_status 0): the re-solved du* = [du(k|k); ...; du(k+m-1|k)] with its active
//   set and multipliers lambda satisfies the KKT conditions, each checked here in plain arithmetic
//   on H, f and the constraints of eq (24) written out from their definition: primal feasibility
//   (rate bounds and the cumulative-sum rows), dual feasibility (lambda >= 0 in the lower-bound
//   form), complementarity (every active constraint at its bound) and stationarity
//   H du* + f - sum lambda_c n_c = 0, all to 1e-9 relative (to max(1, |bound|), resp. max(1, |f|,
//   |H du*|)). H is positive definite, so du* is the QP's unique optimum. Then the recorded move
//   du(k) equals du*(k|k) to 1e-9 relative (to max(1, du_max)), and the command holds
//   the constraints exactly: u_min <= u(k) <= u_max, |du(k)| <= du_max, and u(k) = u(k-1) + du(k)
//   to 1e-9 relative (the projection onto the bounds may move it by the QP's tolerance).
// - a held one (not optimal): the re-solve is not optimal either (same status), and u(k) is
//   u(k-1) clipped to the bounds, exactly.
// Only du(k|k) is recorded, so the later blocks are certified as the optimum's, not compared.
// Not certified: that x_i(k) was right (it comes from the estimator).
#pragma once

#include <string>

namespace heli {

// 0 every decision passed (one-line summary on stdout); 1 the first failing k is named;
// 2 the run folder, its config or its recording cannot be read. `config_path` empty: RUN/config.yaml.
int run_check(const std::string& run_dir, const std::string& config_path);

}  // namespace heli
