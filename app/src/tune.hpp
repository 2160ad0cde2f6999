// `heli tune`: flies a grid or a list of tunings over the scenario, each a real `heli sim`
// lockstep run (the same processes, DDS and Bullet plant as a single run, so its figures are
// those of `heli sim` with that config, exactly), several at once on DDS domains of their own;
// prints the step figures per tuning, marks and sorts them against a specification, writes them
// as CSV and draws overshoot against rise time, coloured by R, with gnuplot.
#pragma once

#include <string>
#include <vector>

namespace heli {

struct TuneOptions {
  std::string config_path;            // the base config (any subset; default built in)
  std::string scenario_path;          // default: the two-step test
  std::vector<std::string> grid;      // "KEY=V1,V2,..." each; the tunings are their product
  std::string list_path;              // YAML: a sequence of config subsets, one tuning each
  std::string spec;                   // "rise<=4,overshoot<=20"
  std::string sort = "settling";      // the metric tunings meeting the spec are sorted by
  int jobs = 0;                       // runs at once (0: one per CPU)
  std::string out_dir;                // default heli-runs/tune-<date-time>
  int domain = -1;                    // first DDS domain (default dds.domain of the base config)
};

// 0 every tuning flown (meeting the spec or not), 1 some run failed, 2 bad input (nothing run).
int run_tune(const TuneOptions& options);

}  // namespace heli
