#include "tune.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>
#include <tuple>

#include "heli/config/config.hpp"
#include "heli/config/yaml_document.hpp"
#include "cli_checks.hpp"
#include "heli/monitor/csv_table.hpp"
#include "run_report.hpp"
#include "spawn.hpp"

namespace heli {
namespace {

// The short names of the keys a tuning usually varies.
const std::map<std::string, std::string>& aliases() {
  static const std::map<std::string, std::string> table = {
      {"Q", "mpc.Q"},
      {"R", "mpc.R"},
      {"p", "mpc.prediction_horizon"},
      {"m", "mpc.control_horizon"},
      {"preview", "mpc.preview"},
      {"wn", "prefilter.natural_frequency"},
      {"zeta", "prefilter.damping"},
      {"rise_time", "prefilter.rise_time"},
      {"cutoff", "estimator.derivative_filter.cutoff_hz"},
  };
  return table;
}

class BadInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// ---------------------------------------------------------------------------------------------
// Tunings: the base config's YAML with some keys set.

struct Tuning {
  std::string label;  // "R=2 rise_time=3.2:0"
  YAML::Node yaml;    // the whole config subset of this tuning
  Config config;
};

void set_key(YAML::Node root, const std::string& key, const YAML::Node& value) {
  YAML::Node node = root;
  std::size_t begin = 0;
  for (std::size_t dot; (dot = key.find('.', begin)) != std::string::npos; begin = dot + 1) {
    YAML::Node next = node[key.substr(begin, dot - begin)];
    if (!next.IsMap()) next = YAML::Node(YAML::NodeType::Map);
    node.reset(next);
  }
  node[key.substr(begin)] = value;
}

void merge(YAML::Node into, const YAML::Node& from) {
  for (const auto& kv : from) {
    const std::string k = kv.first.as<std::string>();
    if (kv.second.IsMap() && into[k].IsMap())
      merge(into[k], kv.second);
    else
      into[k] = kv.second;
  }
}

YAML::Node clone_of(const YAML::Node& n) { return YAML::Clone(n); }

// One value of --grid KEY=...: "a" (both elements of a pair key), "a:b" (a pair), or a scalar.
YAML::Node grid_value(const std::string& field, const std::string& key, const std::string& text) {
  if (text.empty()) throw BadInput("--grid " + field + ": an empty value");
  if (key_values(key) == 1) {
    if (text.find(':') != std::string::npos) throw BadInput("--grid " + field + ": " + key + " takes one value, not '" + text + "'");
    return YAML::Node(text);
  }
  const auto colon = text.find(':');
  YAML::Node pair(YAML::NodeType::Sequence);
  pair.push_back(text.substr(0, colon));
  pair.push_back(colon == std::string::npos ? text : text.substr(colon + 1));
  return pair;
}

std::string flat(const YAML::Node& n) {
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

std::vector<Tuning> grid_tunings(const YAML::Node& base, const std::vector<std::string>& grid) {
  std::vector<Tuning> tunings = {{"", clone_of(base), {}}};
  for (const std::string& field : grid) {
    const auto eq = field.find('=');
    if (eq == std::string::npos || eq == 0) throw BadInput("--grid " + field + ": must be KEY=V1,V2,... (KEY a config key or one of Q R p m preview wn zeta rise_time cutoff)");
    const std::string name = field.substr(0, eq);
    const auto alias = aliases().find(name);
    const std::string key = alias != aliases().end() ? alias->second : name;
    if (key_values(key) == 0) throw BadInput("--grid " + field + ": '" + name + "' is not a config key (see heli config) nor one of Q R p m preview wn zeta rise_time cutoff");
    std::vector<Tuning> product;
    for (const Tuning& t : tunings)
      for (const std::string& v : split_list(field.substr(eq + 1), ',')) {
        Tuning next{t.label + (t.label.empty() ? "" : " ") + name + "=" + v, clone_of(t.yaml), {}};
        set_key(next.yaml, key, grid_value(field, key, v));
        product.push_back(next);
      }
    tunings = product;
  }
  return tunings;
}

std::vector<Tuning> list_tunings(const YAML::Node& base, const std::string& path) {
  YAML::Node list;
  try {
    list = load_yaml_document(read_text_file(path));
  } catch (const ConfigError& e) {
    throw BadInput("--list " + path + ": " + e.what());
  }
  if (!list.IsSequence() || list.size() == 0)
    throw BadInput("--list " + path + ": must be a YAML sequence of config subsets, e.g. - {mpc: {R: [2, 2]}}");
  std::vector<Tuning> tunings;
  for (std::size_t i = 0; i < list.size(); ++i) {
    if (!list[i].IsMap()) throw BadInput("--list " + path + ": entry " + std::to_string(i + 1) + " is not a map of config keys");
    Tuning t{flat(list[i]), clone_of(base), {}};
    merge(t.yaml, list[i]);
    tunings.push_back(t);
  }
  return tunings;
}

std::string yaml_text(const YAML::Node& n) {
  YAML::Emitter e;
  e << n;
  return std::string(e.c_str()) + "\n";
}

// ---------------------------------------------------------------------------------------------
// Figures of a run, and the specification.

struct Figures {
  double rise = NAN, overshoot = NAN, settling = NAN, sse = NAN, du = NAN, active = NAN;
};

using Metric = double Figures::*;

const std::vector<std::pair<std::string, Metric>>& metrics() {
  static const std::vector<std::pair<std::string, Metric>> table = {
      {"rise", &Figures::rise}, {"overshoot", &Figures::overshoot}, {"settling", &Figures::settling},
      {"sse", &Figures::sse},   {"du", &Figures::du},               {"active", &Figures::active}};
  return table;
}

std::string metric_names() {
  std::string s;
  for (const auto& [name, _] : metrics()) s += (s.empty() ? "" : ", ") + name;
  return s;
}

Metric metric(const std::string& name) {
  for (const auto& [n, member] : metrics())
    if (n == name) return member;
  return nullptr;
}

// The worst over the steps: the longest rise and settling (NaN, never settled, is worst), the
// largest overshoot and steady-state error; the largest |du| and the samples with an active constraint.
Figures figures_of(const std::string& dir, const Scenario& scenario) {
  const RunSummary s = summarize_run(dir, scenario);
  Figures f{0, 0, 0, 0, s.max_du, 0};
  for (const StepMetrics& m : s.steps) {
    const auto worst = [](double& into, double v) { into = std::isnan(v) || std::isnan(into) ? NAN : std::max(into, v); };
    worst(f.rise, m.rise_time);
    worst(f.overshoot, m.overshoot);
    worst(f.settling, m.settling_time);
    worst(f.sse, m.steady_state_error);
  }
  const CsvTable status = CsvTable::read(dir + "/controller_status.csv");
  for (std::size_t r = 0; r < status.rows(); ++r)
    f.active += status.column("active_lower")[r] != 0 || status.column("active_upper")[r] != 0;
  return f;
}

struct Bound {
  std::string text, name;
  Metric member;
  bool upper, strict;
  double value;
  bool met(const Figures& f) const {
    const double v = f.*member;
    if (std::isnan(v)) return false;
    return upper ? (strict ? v < value : v <= value) : (strict ? v > value : v >= value);
  }
};

std::vector<Bound> parse_spec(const std::string& spec) {
  std::vector<Bound> bounds;
  if (spec.empty()) return bounds;
  for (const std::string& part : split_list(spec, ',')) {
    const auto op = part.find_first_of("<>");
    if (op == std::string::npos || op == 0)
      throw BadInput("--spec " + spec + ": '" + part + "' must be METRIC<=V, <V, >=V or >V (METRIC one of " + metric_names() + ")");
    Bound b{part, part.substr(0, op), metric(part.substr(0, op)), part[op] == '<', true, 0};
    if (!b.member) throw BadInput("--spec " + spec + ": '" + b.name + "' is not a metric (one of " + metric_names() + ")");
    std::size_t at = op + 1;
    if (at < part.size() && part[at] == '=') b.strict = false, ++at;
    const std::string number = part.substr(at);
    char* end = nullptr;
    b.value = std::strtod(number.c_str(), &end);
    if (number.empty() || *end != '\0' || !std::isfinite(b.value))
      throw BadInput("--spec " + spec + ": the bound of " + b.name + " '" + number + "' is not a finite number");
    bounds.push_back(b);
  }
  return bounds;
}

// ---------------------------------------------------------------------------------------------
// The runs: `heli sim --lockstep` per tuning, `jobs` at once, each slot on a domain of its own.

struct Run {
  Tuning tuning;
  std::string dir;
  int exit_code = -1;
  Figures figures;
  bool meets = false;
};

// A run's heli sim, its output to the run's sim.log. It gets SIGTERM if heli tune dies (spawn),
// and then stops its nodes, as on Ctrl-C.
pid_t start_sim(const Run& run, const std::string& config_file, const std::string& scenario_file) {
  // --overwrite: a sweep into the --out of an earlier one replaces its runs, as its table.
  const std::vector<std::string> args = {"sim", "--lockstep", "--config", config_file, "--scenario", scenario_file,
                                         "--record", run.dir + "/run", "--no-plot", "--overwrite"};
  const int log = ::open((run.dir + "/sim.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log < 0) return -1;
  const pid_t pid = spawn(self_executable(), args, {std::nullopt, log});
  ::close(log);
  return pid;
}

void fly_all(std::vector<Run>& runs, int jobs, int first_domain, const std::string& scenario_file) {
  std::map<pid_t, std::pair<std::size_t, int>> running;  // pid -> run, slot
  std::vector<int> free_slots;
  for (int s = jobs - 1; s >= 0; --s) free_slots.push_back(s);
  std::size_t next = 0, done = 0;
  while (done < runs.size()) {
    while (next < runs.size() && !free_slots.empty()) {
      const int slot = free_slots.back();
      free_slots.pop_back();
      Run& run = runs[next];
      std::filesystem::create_directories(run.dir);
      YAML::Node yaml = clone_of(run.tuning.yaml);
      set_key(yaml, "dds.domain", YAML::Node(first_domain + slot));
      const std::string config_file = run.dir + "/tuning.yaml";
      std::ofstream(config_file) << yaml_text(yaml);
      const pid_t pid = start_sim(run, config_file, scenario_file);
      if (pid < 0) {
        run.exit_code = 127;
        free_slots.push_back(slot);
        ++done;
      } else {
        running[pid] = {next, slot};
      }
      ++next;
    }
    if (running.empty()) continue;
    int status = 0;
    const pid_t pid = waitpid(-1, &status, 0);
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    runs[it->second.first].exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    free_slots.push_back(it->second.second);
    running.erase(it);
    ++done;
    std::fprintf(stderr, "\rheli tune: %zu/%zu runs flown", done, runs.size());
  }
  std::fprintf(stderr, "\n");
}

// ---------------------------------------------------------------------------------------------
// Output.

std::string number(double v, const char* format) {
  if (std::isnan(v)) return "nan";
  char b[32];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

void write_csv(const std::string& path, const std::vector<Run>& runs, bool has_spec) {
  std::ofstream out(path);
  out << "id,tuning,r_pitch,r_yaw,rise,overshoot,settling,sse,max_du,active,meets_spec,exit_code\n";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const Run& r = runs[i];
    const Figures& f = r.figures;
    out << std::filesystem::path(r.dir).filename().string() << ",\"" << r.tuning.label << "\"," << number(r.tuning.config.mpc.R[0], "%.17g")
        << ',' << number(r.tuning.config.mpc.R[1], "%.17g");
    for (double v : {f.rise, f.overshoot, f.settling, f.sse, f.du, f.active}) out << ',' << number(v, "%.17g");
    out << ',' << (has_spec ? (r.meets ? "1" : "0") : "") << ',' << r.exit_code << '\n';
  }
}

int draw(const std::string& dir, const std::vector<Bound>& spec) {
  std::ofstream g(dir + "/tune.gp");
  g << "set terminal pngcairo size 1000,700 font 'sans,11'\nset output '" << dir << "/tune.png'\n"
    << "set datafile separator ','\nset grid\nset key off\n"
    << "set title 'heli tune: overshoot against rise time (worst step of each tuning), coloured by R'\n"
    << "set xlabel 'rise time 10-90 % [s]'\nset ylabel 'overshoot [%]'\nset cblabel 'R (pitch)'\n"
    << "set palette rgb 33,13,10\n";
  for (const Bound& b : spec) {
    if (b.name == "rise") g << "set arrow from " << b.value << ", graph 0 to " << b.value << ", graph 1 nohead dt 2 lc rgb '#444444'\n";
    if (b.name == "overshoot") g << "set arrow from graph 0, first " << b.value << " to graph 1, first " << b.value << " nohead dt 2 lc rgb '#444444'\n";
  }
  g << "plot '" << dir << "/tune.csv' using 'rise':'overshoot':'r_pitch' with points pt 7 ps 1.5 lc palette\n";
  g.close();
  const std::string command = "gnuplot '" + dir + "/tune.gp' 2> '" + dir + "/tune.log'";
  return std::system(command.c_str());
}

void print_table(std::ostream& out, const std::vector<const Run*>& order, bool has_spec) {
  std::size_t width = 6;
  for (const Run* r : order) width = std::max(width, r->tuning.label.size());
  char line[512];
  std::snprintf(line, sizeof line, "%-4s %-*s %8s %10s %10s %10s %9s %7s %s\n", "id", int(width), "tuning", "rise",
                "overshoot", "settling", "sse", "max|du|", "active", has_spec ? "spec" : "");
  out << line;
  std::snprintf(line, sizeof line, "%-4s %-*s %8s %10s %10s %10s %9s %7s\n", "", int(width), "", "s", "%", "s", "rad",
                "%/sample", "samples");
  out << line;
  for (const Run* r : order) {
    const Figures& f = r->figures;
    const std::string mark = r->exit_code != 0 ? "run failed (exit " + std::to_string(r->exit_code) + ", " + r->dir + "/sim.log)"
                             : has_spec       ? (r->meets ? "meets" : "-")
                                              : "";
    std::snprintf(line, sizeof line, "%-4s %-*s %8s %10s %10s %10s %9s %7s %s\n",
                  std::filesystem::path(r->dir).filename().string().c_str(), int(width), r->tuning.label.c_str(),
                  number(f.rise, "%.2f").c_str(), number(f.overshoot, "%.2f").c_str(), number(f.settling, "%.2f").c_str(),
                  number(f.sse, "%.2e").c_str(), number(f.du, "%.3f").c_str(), number(f.active, "%.0f").c_str(), mark.c_str());
    out << line;
  }
}

std::string default_out_dir() {
  char stamp[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::localtime(&now));
  return std::string("heli-runs/tune-") + stamp;
}

}  // namespace

int run_tune(const TuneOptions& o) {
  const auto started = std::chrono::steady_clock::now();
  std::vector<Run> runs;
  std::vector<Bound> spec;
  Scenario scenario;
  std::string out_dir = o.out_dir.empty() ? default_out_dir() : o.out_dir;
  int first_domain = 0, jobs = o.jobs;
  try {
    // Everything is checked before the first run: the spec, the sort, each tuning's config and
    // the scenario against it, the domains and the output folder.
    spec = parse_spec(o.spec);
    if (!metric(o.sort)) throw BadInput("--sort " + o.sort + ": not a metric (one of " + metric_names() + ")");
    if (o.grid.empty() == o.list_path.empty()) throw BadInput("give the tunings with --grid KEY=V1,V2,... (repeatable) or --list FILE, not both");
    // The file read once: checked as a config, and kept as the YAML each tuning overrides.
    const std::string base_text = o.config_path.empty() ? "" : read_text_file(o.config_path);
    const Config base_config = o.config_path.empty() ? default_config() : parse_config(base_text, o.config_path);
    YAML::Node base = o.config_path.empty() ? YAML::Node(YAML::NodeType::Map) : load_yaml_document(base_text);
    if (base.IsNull()) base = YAML::Node(YAML::NodeType::Map);
    std::vector<Tuning> tunings = o.grid.empty() ? list_tunings(base, o.list_path) : grid_tunings(base, o.grid);
    for (Tuning& t : tunings) {
      try {
        t.config = parse_config(yaml_text(t.yaml), "tuning '" + t.label + "'");
        if (!o.scenario_path.empty()) load_scenario(o.scenario_path, t.config);
      } catch (const ConfigError& e) {
        throw BadInput(e.what());
      }
    }
    const int cpus = int(std::max(1u, std::thread::hardware_concurrency()));
    if (jobs == 0) jobs = cpus;
    if (jobs > cpus) {
      // Each lockstep run keeps its nodes busy: more runs than CPUs starve the nodes' heartbeats,
      // and their launchers call live nodes frozen.
      std::fprintf(stderr, "heli tune: --jobs %d capped at %d, the CPUs of this machine\n", jobs, cpus);
      jobs = cpus;
    }
    jobs = std::min<int>(jobs, int(tunings.size()));
    first_domain = o.domain >= 0 ? o.domain : base_config.dds.domain;
    if (first_domain + jobs - 1 > 232)
      throw BadInput("--domain " + std::to_string(first_domain) + ": " + std::to_string(jobs) + " runs at once need domains up to " +
                     std::to_string(first_domain + jobs - 1) + ", beyond 232");
    if (std::filesystem::exists(out_dir) && !std::filesystem::is_empty(out_dir))
      throw BadInput("--out " + out_dir + ": exists and is not empty");
    scenario = o.scenario_path.empty() ? default_scenario() : load_scenario(o.scenario_path, base_config);
    for (std::size_t i = 0; i < tunings.size(); ++i) {
      char id[24];
      std::snprintf(id, sizeof id, "%03zu", i + 1);
      runs.push_back({tunings[i], out_dir + "/" + id, -1, {}, false});
    }
  } catch (const BadInput& e) {
    std::cerr << "heli tune: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "heli tune: " << e.what() << "\n";
    return 2;
  }
  std::filesystem::create_directories(out_dir);
  const std::string scenario_file = out_dir + "/scenario.yaml";
  {
    std::ofstream s(scenario_file);
    s << "duration: " << number(scenario.duration, "%.17g") << "\nsetpoints:\n";
    for (const ScenarioStep& st : scenario.steps)
      s << "  - {t: " << number(st.t, "%.17g") << ", theta: " << number(st.theta, "%.17g") << ", psi: " << number(st.psi, "%.17g") << "}\n";
  }
  std::fprintf(stderr, "heli tune: %zu tunings, %d at once on DDS domains %d..%d, into %s\n", runs.size(), jobs,
               first_domain, first_domain + jobs - 1, out_dir.c_str());
  fly_all(runs, jobs, first_domain, scenario_file);
  bool all_flown = true;
  for (Run& r : runs) {
    if (r.exit_code != 0) {
      all_flown = false;
      continue;
    }
    r.figures = figures_of(r.dir + "/run", scenario);
    r.meets = std::all_of(spec.begin(), spec.end(), [&](const Bound& b) { return b.met(r.figures); });
  }
  // Those meeting the spec first, then by the sort metric (NaN last), then in grid order.
  std::vector<const Run*> order;
  for (const Run& r : runs) order.push_back(&r);
  const auto key = [&](const Run* r) {
    const double v = r->figures.*metric(o.sort);
    return std::make_tuple(r->exit_code != 0, !r->meets && !spec.empty(), std::isnan(v), std::isnan(v) ? 0.0 : v);
  };
  std::stable_sort(order.begin(), order.end(), [&](const Run* a, const Run* b) { return key(a) < key(b); });
  write_csv(out_dir + "/tune.csv", runs, !spec.empty());
  std::ostringstream table;
  print_table(table, order, !spec.empty());
  std::ofstream(out_dir + "/tune.txt") << table.str();
  std::cout << table.str();
  const std::size_t meeting = std::count_if(runs.begin(), runs.end(), [](const Run& r) { return r.meets; });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::cout << "\n" << runs.size() << " tunings flown in " << number(wall, "%.1f") << " s (" << jobs << " at once)";
  if (!spec.empty()) std::cout << "; " << meeting << " meet " << o.spec;
  std::cout << "; sorted by " << o.sort << (spec.empty() ? "" : " among those meeting the spec, then the others") << "\n";
  const bool drawn = draw(out_dir, spec) == 0;
  std::cout << "table: " << out_dir << "/tune.csv, tune.txt" << (drawn ? ", plot: " + out_dir + "/tune.png" : " (gnuplot failed: see tune.log)")
            << "\n";
  return all_flown ? 0 : 1;
}

}  // namespace heli
