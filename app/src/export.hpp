// `heli export RUN --wide FILE.csv`: every CSV of a run folder merged on one time column, for
// PlotJuggler and spreadsheets (one file to import instead of one per topic).
#pragma once

#include <string>

namespace heli {

// Columns: `time` (the run's time, s: each row's `stamp`), then `<topic>/<column>` for every
// column of every recorded topic that has a stamp, in the recorder's order. One row per distinct
// time; a topic without a sample at that time leaves its cells empty; where a topic has several
// rows at one time (a hot standby's commands beside the primary's, a restarted plant's epochs)
// the first is kept. Returns the exit code: 0 written, 2 not a run folder or FILE not writable.
int export_wide(const std::string& run_dir, const std::string& file);

}  // namespace heli
