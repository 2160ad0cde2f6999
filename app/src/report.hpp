// `heli report RUN`: the paper's Figure 2 for a recorded run (per axis the set-point and the
// output, and both control signals with their bounds) as PNG and SVG drawn by gnuplot, plus the
// step table beside MODEL.md's reference figures (report.txt).
#pragma once

#include <string>

namespace heli {

// Writes RUN/report.png, report.svg and report.txt; returns the exit code (message on stderr).
int write_report(const std::string& run_dir);

}  // namespace heli
