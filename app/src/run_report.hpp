// The figures of a recorded run: the step table (beside MODEL.md's reference figures) and the
// statistics of commands, solve times and loop latency.
#pragma once

#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "heli/config/config.hpp"
#include "heli/common/step_metrics.hpp"

namespace heli {

struct Percentiles {
  double median = 0, p90 = 0, p99 = 0, p999 = 0, max = 0;
  std::size_t count = 0;
};

// One sample of the flight: its epoch (a start of the plant or an arming of the board) and k.
struct SampleRef {
  long epoch = -1, k = -1;
  double stamp = 0;  // s
  bool valid() const { return k >= 0; }
};

// Where the flight was flown in failsafe (motors forced off): the first such sample and how many.
struct FailsafeReport {
  std::string source;  // "plant" (plant_truth.failsafe) or "board" (link_status board_state 3)
  SampleRef first;
  std::size_t samples = 0;
  std::string reason;  // as the node reported it, if known
};

struct RunSummary {
  std::vector<StepMetrics> steps;
  std::size_t setpoints_by_hand = 0;  // set-point changes in force that the scenario does not hold
  double initial_t = 0, initial_theta = 0, initial_psi = 0;  // the first recorded output (s, rad)
  double max_du = 0;
  double min_u[2] = {0, 0}, max_u[2] = {0, 0};
  Percentiles solve_time;       // s
  Percentiles command_latency;  // s, measurement published -> command at the plant
  std::size_t samples = 0, held = 0;
  std::size_t without_command = 0;  // Bullet plant samples, not in failsafe, that no command reached in time
  FailsafeReport failsafe;  // samples == 0: none
};

// The set-points in force during the recorded flight, as steps: the commands' own (so set-points
// sent by hand with `heli setpoint` are in), else the recorded heli/setpoint (schedule and hand-sent
// entries by time), else the scenario's. The duration is the scenario's, or the last recorded
// output's stamp when it is longer (a folder of `heli monitor --record`).
Scenario flown_schedule(const std::string& run_dir, const Scenario& scenario);

// `board_failsafe`: the sample at which the launcher saw the board enter failsafe (a board run
// records no truth; link_status has no sample number), if it did.
RunSummary summarize_run(const std::string& run_dir, const Scenario& scenario, const FailsafeReport& board_failsafe = {});
std::string describe(const FailsafeReport& failsafe);  // "plant in failsafe from k=..., t=... s: N samples"

// A loop topic of the recording that misses samples of the flight or holds some twice.
struct RecordingGap {
  std::string topic;
  std::size_t missing = 0, duplicates = 0;
  std::string missing_k;  // "k 839..845, 900 (epoch 1)", the first ranges
};
// Every loop topic in `topics` (CSV names without .csv) must have exactly one row per flown
// sample, unique by (epoch, k): the plant's topics (measurement, plant_truth) every k of each
// epoch's range (on a board: a measurement for every estimate, and the last one); an estimate
// for every command, a status for every command, and a command for every sample whose command
// the plant received (plant_truth.command_latency >= 0).
// `flown`: per epoch, the first and last k of the flight as the launcher saw it live (the
// recording alone cannot tell what a killed recorder missed at the end); `final_epoch`: the one
// the flight ended in (the others ended when their plant was killed and restarted).
using FlightSpans = std::map<long, std::pair<long, long>>;
std::vector<RecordingGap> check_recording(const std::string& run_dir, const std::vector<std::string>& topics,
                                          const FlightSpans& flown, long final_epoch);
void print_run_summary(std::ostream& out, const RunSummary& summary, const std::string& run_dir);

}  // namespace heli
