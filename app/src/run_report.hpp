// The figures of a recorded run: the step table (beside MODEL.md's reference figures) and the
// statistics of commands, solve times and loop latency.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "heli/config/config.hpp"
#include "heli/common/step_metrics.hpp"

namespace heli {

struct Percentiles {
  double median = 0, p99 = 0, max = 0;
  std::size_t count = 0;
};

struct RunSummary {
  std::vector<StepMetrics> steps;
  double max_du = 0;
  double min_u[2] = {0, 0}, max_u[2] = {0, 0};
  Percentiles solve_time;       // s
  Percentiles command_latency;  // s, measurement published -> command at the plant
  std::size_t samples = 0, held = 0, failsafe_samples = 0;
};

RunSummary summarize_run(const std::string& run_dir, const Scenario& scenario);
void print_run_summary(std::ostream& out, const RunSummary& summary, const std::string& run_dir);

}  // namespace heli
