#include "sim_launcher.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <csignal>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <cstdio>
#include <iostream>
#include <thread>
#include <vector>

#include "heli/common/node.hpp"
#include "report.hpp"
#include "run_report.hpp"

namespace heli {
namespace {

struct Child {
  std::string name;
  std::vector<std::string> args;
  int failure_code = 1;  // the launcher's exit code when this node fails
  pid_t pid = -1;
  bool exited = false;
  int status = 0;
};

std::string self_executable() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

pid_t spawn(const std::string& exe, const std::vector<std::string>& args) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(exe.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

std::string describe_exit(int status) {
  if (WIFSIGNALED(status)) return std::string("was killed by signal ") + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  return "exited with code " + std::to_string(WEXITSTATUS(status));
}

bool succeeded(const Child& c) { return c.exited && WIFEXITED(c.status) && WEXITSTATUS(c.status) == 0; }

// Reaps every child that has exited; returns the first newly exited one (or nullptr).
Child* reap(std::vector<Child>& children) {
  Child* first = nullptr;
  for (Child& c : children) {
    if (c.exited) continue;
    int status = 0;
    if (waitpid(c.pid, &status, WNOHANG) != c.pid) continue;
    c.exited = true;
    c.status = status;
    if (!first) first = &c;
  }
  return first;
}

// SIGTERM to every named child still running, then waits up to `grace` s before SIGKILL.
void stop(std::vector<Child>& children, const std::vector<std::string>& names, double grace) {
  auto selected = [&](const Child& c) {
    if (names.empty()) return true;
    for (const auto& n : names)
      if (n == c.name) return true;
    return false;
  };
  for (Child& c : children)
    if (!c.exited && selected(c)) kill(c.pid, SIGTERM);
  const double deadline = wall_seconds() + grace;
  for (;;) {
    reap(children);
    bool running = false;
    for (const Child& c : children) running = running || (!c.exited && selected(c));
    if (!running) return;
    if (wall_seconds() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  for (Child& c : children)
    if (!c.exited && selected(c)) kill(c.pid, SIGKILL);
  for (Child& c : children)
    if (!c.exited && selected(c)) {
      waitpid(c.pid, &c.status, 0);
      c.exited = true;
    }
}

std::string default_run_dir() {
  const std::time_t now = std::time(nullptr);
  char name[32];
  std::strftime(name, sizeof name, "%Y%m%d-%H%M%S", std::localtime(&now));
  return std::string("heli-runs/") + name;
}

void write_scenario(const std::string& path, const Scenario& scenario) {
  std::ofstream out(path);
  out.precision(17);
  out << "duration: " << scenario.duration << "\nsetpoints:\n";
  for (const ScenarioStep& s : scenario.steps) out << "  - {t: " << s.t << ", theta: " << s.theta << ", psi: " << s.psi << "}\n";
}

}  // namespace

int run_sim(const SimOptions& options, const Config& config, const Scenario& scenario) {
  auto log = node_logger("sim");
  const std::string dir = options.record_dir.empty() ? default_run_dir() : options.record_dir;
  std::filesystem::create_directories(dir);
  const std::string config_file = dir + "/config.yaml", scenario_file = dir + "/scenario.yaml";
  std::ofstream(config_file) << describe_config(config);
  write_scenario(scenario_file, scenario);

  const std::vector<std::string> common = {"--config", config_file};
  auto with = [&](std::vector<std::string> head, std::vector<std::string> tail) {
    head.insert(head.end(), common.begin(), common.end());
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };
  const bool on_board = options.rig != Rig::sim;
  const bool host_loop = !on_board || !options.onboard_mpc;  // estimator and controller on the host
  const std::string duration = std::to_string(scenario.duration);
  std::string peers = host_loop ? "estimator,controller,setpoints,recorder" : "setpoints,recorder";
  std::string topics = on_board ? (host_loop ? "measurement,state_estimate,actuator_command,controller_status,link_status"
                                             : "measurement,board_telemetry,link_status")
                                : "measurement,state_estimate,actuator_command,controller_status,plant_truth";
  std::vector<Child> children;
  if (!on_board) {
    children.push_back({"plant", with({"plant"}, {options.lockstep ? "--lockstep" : "--realtime", "--duration", duration, "--wait-for", peers}), 10});
  } else {
    const std::string port = options.rig == Rig::virtual_board ? dir + "/board.pty" : options.port;
    if (options.rig == Rig::virtual_board)
      children.push_back({"board", with({"board-sim"}, {"--link", port, "--speed", std::to_string(options.speed)}), 15});
    children.push_back({"gateway", with({"gateway"}, {"--port", port, "--baud", std::to_string(options.baud), "--mode",
                                                      options.onboard_mpc ? "onboard" : "host", "--duration", duration,
                                                      "--wait-for", peers}),
                        10});
  }
  if (host_loop) {
    children.push_back({"estimator", with({"estimator"}, {}), 11});
    children.push_back({"controller", with({"controller"}, {"--wait-setpoints"}), 12});
  }
  children.push_back({"setpoints", with({"scenario"}, {"--scenario", scenario_file}), 13});
  children.push_back({"recorder", with({"monitor"}, {"--record", dir, "--until-finished", "--wait-for-topics", topics, "--quiet"}), 14});
  const std::string exe = self_executable();
  install_stop_handlers();
  const char* kind = on_board ? (options.rig == Rig::board ? "board" : "virtual-board") : options.lockstep ? "lockstep" : "real-time";
  log->info("{} run of {} s ({}), recording to {}", kind, scenario.duration,
            host_loop ? "MPC on the host" : "MPC on the board", dir);
  const double started = wall_seconds();
  for (Child& c : children) c.pid = spawn(exe, c.args);

  Child& driver = children[on_board && options.rig == Rig::virtual_board ? 1 : 0];  // plant or gateway
  Child& recorder = children.back();
  while (!stop_requested()) {
    Child* done = reap(children);
    if (done == &driver && succeeded(driver)) break;
    if (done != nullptr) {
      const int code = done->failure_code;
      log->error("the {} (pid {}) {}: stopping the others", done->name, done->pid, describe_exit(done->status));
      stop(children, {}, 5.0);
      return code;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (stop_requested()) {
    log->warn("interrupted: stopping every node");
    stop(children, {}, 5.0);
    return 130;
  }
  const double flown = wall_seconds() - started;
  stop(children, {"estimator", "controller", "setpoints", "board"}, 5.0);
  const double deadline = wall_seconds() + 10;  // the recorder leaves by itself once the topics are quiet
  while (!recorder.exited && wall_seconds() < deadline) {
    reap(children);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  stop(children, {"recorder"}, 2.0);
  for (const Child& c : children) {
    if (succeeded(c)) continue;
    log->error("the {} {} while stopping", c.name, describe_exit(c.status));
    return c.failure_code;
  }
  const RunSummary summary = summarize_run(dir, scenario);
  write_report(dir);
  std::printf("\nrun took %.2f s of wall time, start-up included (the plant's last log line gives the loop rate)\n", flown);
  print_run_summary(std::cout, summary, dir);
  return 0;
}

}  // namespace heli
