// Checks of command-line values that CLI11 cannot make, done before anything starts: each returns
// "" or why the value is refused (main prints it after the option and exits 2).
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace heli {

// The parts of a command-line list between each `by`, empty ones too: "" is one empty part and
// "a," two, so that `--grid R=` can be refused for its empty value. `skip_empty` drops them
// (`--wait-for estimator,,controller,`).
std::vector<std::string> split_list(const std::string& text, char by, bool skip_empty = false);

// Like CLI::Range for reals, but nan is refused too (CLI::Range lets it through: every comparison
// with nan is false, and `--duration nan` reached the plant).
CLI::Validator finite_range(double lo, double hi);

// CPUs of this machine as taskset lists them (--cpu): 0, 0,1 or 0-1.
CLI::Validator cpu_list();

// A folder to record into (or the folder of FILE.mcap): it must exist or be creatable, and hold
// no recording (run.mcap, or FILE.mcap itself) unless `overwrite`: running the same command twice
// must not lose the first flight.
std::string record_folder_problem(const std::string& path, bool overwrite);

// A numeric IPv4 or IPv6 address, or localhost: what heli bridge can listen on.
std::string bind_address_problem(const std::string& address);

// Topic names without "heli/", as `heli monitor --wait-for-topics` takes them: each must be a heli
// topic, else the monitor would wait for its writer forever.
std::string unknown_topic(const std::vector<std::string>& names);

// Node names, as --wait-for of node `self` takes them: each must be a heli node's (kNodeNames)
// and not `self`, else the node would wait for it until its start-up timeout.
std::string unknown_node(const std::vector<std::string>& names, const std::string& self);

}  // namespace heli
