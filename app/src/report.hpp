// `heli report RUN`: a recorded run (of heli sim or heli monitor --record) at a glance, as PNG and
// SVG drawn by gnuplot: per axis the set-point in force, the output and the estimate (the
// paper's Figure 2), the control signals on a zoomed axis with their bounds where inside, the
// moves du against +-du_max, the estimation error against the truth (or the innovation), and the
// solve time and iterations per sample with non-optimal solves marked; plus the step table
// beside MODEL.md's reference figures (report.txt), with the initial condition.
#pragma once

#include <string>

namespace heli {

// Writes RUN/report.png, report.svg and report.txt; returns the exit code (message on stderr).
// `print_table`: also print the step table on stdout (`heli report`; `heli sim` prints its own).
int write_report(const std::string& run_dir, bool print_table = false);

}  // namespace heli
