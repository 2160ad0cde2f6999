// heli: one executable, one subcommand per role (each node also runs alone, so the nodes can be
// spread over hosts).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <tuple>

#include "heli/config/config.hpp"
#include "heli/common/node.hpp"
#include "heli/common/realtime.hpp"
#include "heli/controller/controller_node.hpp"
#include "heli/estimator/estimator_node.hpp"
#include "heli/firmware/virtual_board.hpp"
#include "heli/gateway/gateway.hpp"
#include "heli/protocol/link_rate.hpp"
#include "heli/monitor/foxglove_bridge.hpp"
#include "heli/monitor/monitor_node.hpp"
#include "heli/monitor/topic_tools.hpp"
#include "heli/plant/plant_node.hpp"
#include "arm.hpp"
#include "board_check.hpp"
#include "check.hpp"
#include "export.hpp"
#include "cli_checks.hpp"
#include "qp_tool.hpp"
#include "replay.hpp"
#include "report.hpp"
#include "setpoint_source.hpp"
#include "sim_launcher.hpp"
#include "keys.hpp"
#include "tune.hpp"

namespace {

struct CommonOptions {
  std::string config_path;
  int domain = -1;
  int rt_priority = -1;  // -1: realtime.priority of the config
  std::string cpus;      // "": realtime.cpus of the config
};

void add_common(CLI::App* cmd, CommonOptions& o) {
  cmd->add_option("--config", o.config_path, "YAML file overriding any subset of the built-in defaults")
      ->check(CLI::ExistingFile);
  cmd->add_option("--domain", o.domain, "DDS domain id (default: dds.domain of --config, built in 0)")->check(CLI::Range(0, 232));
}

// The loop's nodes, and heli sim which starts them: how they are scheduled.
void add_realtime(CLI::App* cmd, CommonOptions& o) {
  cmd->add_option("--rt-priority", o.rt_priority,
                  "SCHED_FIFO priority of the loop's nodes, memory locked; 0 = normal (default realtime.priority)")
      ->check(CLI::Range(0, 99));
  cmd->add_option("--cpu", o.cpus, "CPUs the loop's nodes run on, e.g. 1 or 0-1 (default realtime.cpus: any)")
      ->check(heli::cpu_list());
}

heli::Config load(const CommonOptions& o) {
  heli::Config c = o.config_path.empty() ? heli::default_config() : heli::load_config(o.config_path);
  if (o.domain >= 0) c.dds.domain = o.domain;
  if (o.rt_priority >= 0) c.realtime.priority = o.rt_priority;
  if (!o.cpus.empty()) c.realtime.cpus = o.cpus;
  return c;
}

// Before the node's participant exists, so that the threads Fast DDS starts inherit it. A node
// beside a lockstep plant has no deadline and runs flat out: it comes below real-time loops on the
// same machine (kLockstepNodeNice), as batch work.
void schedule_node(const heli::RealtimeSettings& settings, const std::string& node, bool on_wall_clock) {
  heli::favour_node_process(on_wall_clock ? heli::kNodeNice : heli::kLockstepNodeNice);
  heli::schedule_as_batch_work(!on_wall_clock);
  const heli::RealtimeOutcome outcome = heli::apply_realtime(settings);
  const auto log = heli::node_logger(node);
  log->info("nice {}{}", getpriority(PRIO_PROCESS, 0),
            on_wall_clock ? "" : " (lockstep: no deadline, below real-time loops, batch work)");
  if (!outcome.applied.empty()) log->info("real time: {}", outcome.applied);
  for (const std::string& refused : outcome.refused) log->warn("real time: {}: running without it", refused);
}

heli::Scenario scenario_of(const std::string& path, const heli::Config& c) {
  return path.empty() ? heli::default_scenario() : heli::load_scenario(path, c);
}

// --baud of sim, gateway and board check: only the rates the board's USB-serial bridge passes.
bool baud_accepted(int baud) {
  if (heli::proto::supported_baud(baud)) return true;
  std::cerr << "heli: --baud " << baud << ": " << heli::baud_refusal() << "\n";
  return false;
}

// Bad input found after parsing: the option, why, and exit code 2.
int refuse(const std::string& option, const std::string& why) {
  std::cerr << "heli: " << option << ": " << why << "\n";
  return 2;
}

// The command line, run: its exit code.
int run_command(int argc, char** argv);

}  // namespace

// Every participant is gone by the time a command returns (bound_participant_deletions), but
// Fast DDS's static teardown (RTPSDomain::stopAll) still sleeps 100 ms: each node's exit, and so
// each heli sim run, paid it several times over. The process leaves without static destructors
// once its output is flushed.
int main(int argc, char** argv) {
  heli::bound_participant_deletions();
  const int code = run_command(argc, argv);
  spdlog::shutdown();
  std::fflush(nullptr);
  std::_Exit(code);
}

namespace {

int run_command(int argc, char** argv) {
  CLI::App app{"heli: model predictive control of a 2-DOF helicopter over Fast DDS"};
  app.require_subcommand(1);
  CommonOptions common;

  auto* sim = app.add_subcommand("sim", "fly a scenario: plant (or board), estimator, controller, set-points and recorder as separate processes");
  heli::SimOptions sim_options;
  std::string scenario_path;
  add_common(sim, common);
  add_realtime(sim, common);
  sim->add_option("--scenario", scenario_path, "set-point schedule (YAML); default: the two-step test")->check(CLI::ExistingFile);
  auto* lockstep = sim->add_flag("--lockstep", "advance only when the command arrived (deterministic; default)");
  auto* realtime = sim->add_flag("--realtime", "run on the wall clock, as on the rig");
  lockstep->excludes(realtime);
  sim->add_option("--record", sim_options.record_dir, "run folder for the recording: CSV per topic and run.mcap (default heli-runs/<date-time>)");
  std::string rig = "sim", sim_mode = "host";
  sim->add_option("--rig", rig, "sim: the Bullet plant; virtual: the firmware on a virtual board behind a pty; board: the real board")
      ->check(CLI::IsMember({"sim", "virtual", "board"}));
  sim->add_option("--port", sim_options.port, "serial device of the board (--rig board)");
  sim->add_option("--baud", sim_options.baud, "baud rate of the board's UART: 115200 (default), 230400, 250000, 500000, 1000000");
  sim->add_option("--mode", sim_mode, "host: estimator and MPC on the host; onboard: on the board (the paper's mode)")
      ->check(CLI::IsMember({"host", "onboard"}));
  sim->add_option("--speed", sim_options.speed, "virtual board: board time per wall time")->check(heli::finite_range(0.1, 20.0));
  std::vector<std::string> fault_texts;
  sim->add_option("--fault", fault_texts,
                  "NODE:ACTION@T (repeatable): at T s of the flight, kill (SIGKILL), stop (SIGSTOP), cont (SIGCONT) or "
                  "restart NODE (plant, estimator, controller, standby, setpoints, recorder, gateway, board)");
  sim->footer(heli::kSimExitCodes);
  sim->add_option("--log-time", sim_options.log_time, "MCAP log times: wall (wall clock, as live tools see it) or sim (the run's time)")
      ->check(CLI::IsMember({"wall", "sim"}))
      ->capture_default_str();
  auto* no_plot = sim->add_flag("--no-plot", "do not draw report.png/svg at the end (heli report RUN draws them later; heli tune's runs)");
  sim->add_flag("--standby", sim_options.standby, "start a hot-standby controller beside the primary (it takes over when the primary dies or freezes)");
  bool sim_overwrite = false;
  sim->add_flag("--overwrite", sim_overwrite, "record into a --record folder that holds a recording, replacing it (refused without)");

  auto* plant = app.add_subcommand("plant", "the Bullet plant participant");
  heli::PlantNodeOptions plant_options;
  std::string plant_wait = "estimator,controller", estimator_wait, controller_wait;
  add_common(plant, common);
  add_realtime(plant, common);
  auto* plant_lockstep = plant->add_flag("--lockstep", "advance only when the command arrived (default)");
  auto* plant_realtime = plant->add_flag("--realtime", "run on the wall clock");
  plant_lockstep->excludes(plant_realtime);
  plant->add_option("--duration", plant_options.duration, "simulated seconds (default run.duration)")->check(heli::finite_range(0.001, 86400.0));
  plant->add_option("--wait-for", plant_wait, "comma-separated nodes that must be ready before the run starts")->capture_default_str();

  auto* estimator = app.add_subcommand("estimator", "the state-estimator participant");
  heli::EstimatorNodeOptions estimator_options;
  add_common(estimator, common);
  add_realtime(estimator, common);
  estimator->add_flag("--stay", estimator_options.stay, "once the run is over, wait for the next plant instead of exiting");
  estimator->add_flag("--lockstep", estimator_options.lockstep,
                      "the plant runs in lockstep: wait up to 2 s for a measurement before failing safe (not timeouts.estimate)");
  estimator->add_option("--wait-for", estimator_wait,
                        "comma-separated nodes that must be ready before it is; a recorder among them must "
                        "receive every estimate instead (heli sim gives recorder)");

  auto* controller = app.add_subcommand("controller", "the MPC controller participant");
  heli::ControllerNodeOptions controller_options;
  add_common(controller, common);
  add_realtime(controller, common);
  controller->add_flag("--wait-setpoints", controller_options.wait_for_setpoints,
                       "be ready only once a complete set-point schedule has arrived");
  controller->add_flag("--standby", controller_options.standby,
                       "a hot standby: the plant takes its commands only once the primary has been silent for 100 ms");
  controller->add_flag("--stay", controller_options.stay, "once the run is over, wait for the next plant instead of exiting");
  controller->add_flag("--lockstep", controller_options.lockstep,
                       "the plant runs in lockstep: wait up to 2 s for an estimate before failing safe (not timeouts.estimate)");
  controller->add_option("--wait-for", controller_wait,
                         "comma-separated nodes that must be ready before it is; a recorder among them must "
                         "receive every command and status instead (heli sim gives recorder)");

  auto* scenario = app.add_subcommand("scenario", "publish a set-point schedule and keep it available");
  add_common(scenario, common);
  scenario->add_option("--scenario", scenario_path, "set-point schedule (YAML); default: the two-step test")->check(CLI::ExistingFile);

  auto* setpoint = app.add_subcommand("setpoint", "send one set-point to the running controller");
  double theta = 0, psi = 0, at = 0;
  add_common(setpoint, common);
  setpoint->add_option("--theta", theta, "pitch set-point, rad")->required();
  setpoint->add_option("--psi", psi, "yaw set-point, rad")->required();
  setpoint->add_option("--at", at, "in force from this time of the run, s (default: at once)");
  double setpoint_timeout = 10;
  setpoint->add_option("--timeout", setpoint_timeout, "s to wait for a controller, and then for its answer")
      ->check(CLI::Range(0.1, 60.0))
      ->capture_default_str();

  double arm_timeout = 5;
  auto* arm = app.add_subcommand("arm", "re-arm the plant or the board after a failsafe or a disarm (acknowledged)");
  add_common(arm, common);
  arm->add_option("--timeout", arm_timeout, "s to wait for the plant's or gateway's answer")->check(CLI::Range(0.1, 60.0));
  auto* disarm = app.add_subcommand("disarm", "turn the motors of the plant or the board off (acknowledged)");
  add_common(disarm, common);
  disarm->add_option("--timeout", arm_timeout, "s to wait for the plant's or gateway's answer")->check(CLI::Range(0.1, 60.0));

  auto* monitor = app.add_subcommand("monitor", "show every topic live (like top) and optionally record them (CSV and MCAP)");
  heli::MonitorOptions monitor_options;
  bool quiet = false;
  add_common(monitor, common);
  monitor->add_option("--record", monitor_options.record_dir, "write one CSV per topic and run.mcap into this folder, or only this file if it ends in .mcap");
  monitor->add_flag("--quiet", quiet, "do not print the live table");
  monitor->add_flag("--until-finished", monitor_options.until_finished, "exit once the plant has finished its run");
  monitor->add_flag("--append", monitor_options.append,
                    "continue the CSV files of the --record folder (a restarted recorder); MCAP into the first free run-N.mcap");
  bool monitor_overwrite = false;
  monitor->add_flag("--overwrite", monitor_overwrite, "record into a --record folder (or FILE.mcap) that holds a recording, replacing it");
  std::string monitor_log_time = "wall";
  monitor->add_option("--log-time", monitor_log_time,
                      "MCAP log times: wall (wall clock at reception, publish time the writer's; default) or sim (the samples' stamps)")
      ->check(CLI::IsMember({"wall", "sim"}))
      ->capture_default_str();
  std::string wait_topics;
  monitor->add_option("--wait-for-topics", wait_topics, "comma-separated topics (without heli/) that must have a writer before it is ready");

  auto* topics = app.add_subcommand("topics", "list every heli topic on the domain: type, QoS, writers and readers");
  double topics_wait = 2;
  add_common(topics, common);
  topics->add_option("--wait", topics_wait, "s of discovery before the list is printed")
      ->check(heli::finite_range(0.1, 60.0))
      ->capture_default_str();
  auto* echo = app.add_subcommand("echo", "print the samples of a topic as they arrive (Ctrl-C stops)");
  heli::EchoOptions echo_options;
  add_common(echo, common);
  echo->add_option("TOPIC", echo_options.topic, "heli/measurement or measurement (one of " + heli::data_topic_list() + ")")->required();
  echo->add_option("--count", echo_options.count, "exit after N samples (default: until Ctrl-C)")->check(CLI::Range(1L, 1000000000L));
  auto* echo_csv = echo->add_flag("--csv", "CSV: a header, then one row per sample (the recorder's columns)");
  auto* echo_json = echo->add_flag("--json", "one JSON object per line and sample");
  echo_csv->excludes(echo_json);
  auto* hz = app.add_subcommand("hz", "rate, jitter and deadline misses of a topic, once a second (Ctrl-C stops)");
  heli::HzOptions hz_options;
  add_common(hz, common);
  hz->add_option("TOPIC", hz_options.topic, "heli/measurement or measurement (one of " + heli::data_topic_list() + ")")->required();
  hz->add_option("--window", hz_options.window, "intervals the statistics are taken over")->check(CLI::Range(2, 100000))->capture_default_str();

  auto* bridge = app.add_subcommand("bridge", "serve every heli topic live to Foxglove (WebSocket, foxglove.websocket.v1)");
  heli::BridgeOptions bridge_options;
  add_common(bridge, common);
  bridge->add_option("--bind", bridge_options.bind, "address to listen on (default 127.0.0.1; 0.0.0.0 for every interface)");
  bridge->add_option("--port", bridge_options.port, "TCP port (default 8765; 0: any free port)")->check(CLI::Range(0, 65535));
  bridge->add_option("--allow-origin", bridge_options.allowed_origins,
                     "admit WebSocket clients from this browser Origin too, e.g. https://app.foxglove.dev (repeatable; '*': any); "
                     "by default only local pages (localhost, 127.x, [::1], file://) and non-browser clients");

  auto* replay = app.add_subcommand("replay", "republish a recorded MCAP file on its topics at the recorded speed");
  heli::ReplayOptions replay_options;
  add_common(replay, common);
  replay->add_option("FILE", replay_options.file, "MCAP file written by heli monitor --record or heli sim")->required();
  replay->add_option("--rate", replay_options.rate, "speed: 2 = twice as fast, 0 = as fast as possible (default 1)");
  replay->add_option("--readers", replay_options.readers, "matched readers each topic needs before publishing (default 1)")
      ->check(CLI::Range(1, 1000));
  replay->add_option("--reader-timeout", replay_options.reader_timeout, "s to wait for those readers (default 10)")
      ->check(heli::finite_range(0.0, 3600.0));
  replay->footer("Exit codes: 0 every message acknowledged by every matched reader; 1 some were not; 2 missing or invalid "
                 "file; 3 a topic had too few readers within --reader-timeout (nothing published); 130 interrupted.");

  auto* board_sim = app.add_subcommand("board-sim", "the firmware on a virtual board: nonlinear plant, UART on a pseudo-terminal");
  heli::BoardSimOptions board_options;
  add_common(board_sim, common);
  add_realtime(board_sim, common);
  board_sim->add_option("--link", board_options.link, "keep a symlink to the pty here (stable when the UART is re-plugged)");
  board_sim->add_option("--speed", board_options.speed, "board time per wall time")->check(heli::finite_range(0.1, 20.0));
  board_sim->add_option("--duration", board_options.duration, "s of board time (default: until stopped)")->check(heli::finite_range(0.0, 86400.0));
  board_sim->add_flag("--hand", board_options.hand, "read hand moves from stdin: 'move pitch|yaw DEGREES [SECONDS]', 'release'");

  auto* gateway = app.add_subcommand("gateway", "map the board's serial protocol to the heli topics");
  heli::GatewayOptions gateway_options;
  std::string gateway_mode = "host", gateway_wait;
  add_common(gateway, common);
  add_realtime(gateway, common);
  gateway->add_option("--port", gateway_options.port,
                      "serial device, e.g. /dev/ttyACM0 (one that is no terminal is refused; a missing one is waited for)")
      ->required();
  gateway->add_option("--baud", gateway_options.baud, "baud rate: 115200 (default), 230400, 250000, 500000, 1000000");
  gateway->add_option("--mode", gateway_mode, "host: forward the controller's commands; onboard: forward set-points")
      ->check(CLI::IsMember({"host", "onboard"}))
      ->capture_default_str();
  gateway->add_option("--duration", gateway_options.duration, "s of board time after arming (default: until stopped)")
      ->check(heli::finite_range(0.0, 86400.0));
  gateway->add_option("--wait-for", gateway_wait,
                      "comma-separated nodes that must be ready before the board is armed, waited for up to 30 s "
                      "(default: estimator,controller with --mode host, none with --mode onboard)");

  auto* board = app.add_subcommand("board", "tools for a real board");
  board->require_subcommand(1);
  auto* board_check = board->add_subcommand("check", "guided bring-up: link, last fault, each encoder by hand, each motor at a low duty");
  heli::BoardCheckOptions check_options;
  add_common(board_check, common);
  board_check->add_option("--port", check_options.port, "serial device of the board, e.g. /dev/ttyACM0")->required();
  board_check->add_option("--baud", check_options.baud, "baud rate: 115200 (default), 230400, 250000, 500000, 1000000");
  board_check->add_option("--duty", check_options.duty, "% for each motor in turn (default 10; the board holds motor tests at <= 15)")
      ->check(heli::finite_range(1.0, 15.0));
  board_check->add_option("--spin", check_options.spin, "s per motor (default 2)")->check(heli::finite_range(0.5, 10.0));

  auto* qp = app.add_subcommand("qp", "solve every QP of a heli_qp_v1 file and compare with its optima");
  std::string qp_file, qp_out;
  qp->add_option("FILE", qp_file, "QP file")->required()->check(CLI::ExistingFile);
  qp->add_option("--out", qp_out, "write one line per QP: its index, then the solution");

  auto* report = app.add_subcommand("report", "draw a recorded run as the paper's Figure 2 (PNG, SVG) with its step table");
  std::string report_dir;
  report->add_option("RUN", report_dir, "run folder written by heli sim or heli monitor --record")->required()->check(CLI::ExistingDirectory);

  auto* keys = app.add_subcommand("keys", "DDS Security files (dds.security.dir)");
  keys->require_subcommand(1);
  auto* keys_init = keys->add_subcommand("init", "make a CA, the signed governance, and per node an identity and its signed permissions");
  std::string keys_dir;
  int keys_days = 365;
  keys_init->add_option("DIR", keys_dir, "new (or empty) folder for the files")->required();
  keys_init->add_option("--days", keys_days, "validity of the certificates and permissions (default 365)")->check(CLI::Range(1, 36500));
  auto* export_cmd = app.add_subcommand("export", "merge a run's CSV files on one time column (PlotJuggler, spreadsheets)");
  std::string export_dir, export_file;
  export_cmd->add_option("RUN", export_dir, "run folder written by heli sim or heli monitor --record")->required()->check(CLI::ExistingDirectory);
  export_cmd->add_option("--wide", export_file, "the merged CSV file to write: time, then <topic>/<column> ...")->required();
  auto* tune = app.add_subcommand("tune", "fly a grid or list of tunings over the scenario (lockstep heli sim runs, in parallel) and tabulate their step figures");
  heli::TuneOptions tune_options;
  tune->add_option("--config", tune_options.config_path, "base config (YAML) every tuning starts from")->check(CLI::ExistingFile);
  tune->add_option("--scenario", tune_options.scenario_path, "set-point schedule (YAML); default: the two-step test")->check(CLI::ExistingFile);
  tune->add_option("--grid", tune_options.grid, "KEY=V1,V2,... (repeatable; the tunings are the product); KEY a config key or Q R p m preview wn zeta rise_time cutoff; a pair key takes a (both) or a:b");
  tune->add_option("--list", tune_options.list_path, "YAML sequence of config subsets, one tuning each")->check(CLI::ExistingFile);
  tune->add_option("--spec", tune_options.spec, "e.g. rise<=4,overshoot<=20 (metrics rise, overshoot, settling, sse, du, active; worst step)");
  tune->add_option("--sort", tune_options.sort, "metric to sort by, those meeting the spec first (default settling)");
  tune->add_option("--jobs", tune_options.jobs, "runs at once (default: one per CPU)")->check(CLI::Range(1, 64));
  tune->add_option("--out", tune_options.out_dir, "folder for the runs, tune.csv, tune.txt, tune.png (default heli-runs/tune-<date-time>)");
  tune->add_option("--domain", tune_options.domain, "first DDS domain; --jobs consecutive ones are used (default dds.domain of --config)")->check(CLI::Range(0, 232));

  auto* check = app.add_subcommand("check", "re-check every recorded decision of a run: rebuild its QP, verify KKT to 1e-9");
  std::string check_dir, check_config;
  check->add_option("RUN", check_dir, "run folder written by heli sim (actuator_command.csv, config.yaml)")
      ->required()
      ->check(CLI::ExistingDirectory);
  check->add_option("--config", check_config, "the run's configuration (default RUN/config.yaml)")->check(CLI::ExistingFile);

  auto* config = app.add_subcommand("config", "print the effective configuration with units and ranges");
  add_common(config, common);

  // CLI11 would only say "A subcommand is required" for a mistyped one.
  if (argc > 1 && argv[1][0] != '-') {
    std::string known;
    bool found = false;
    for (const CLI::App* c : app.get_subcommands({})) {
      known += (known.empty() ? "" : ", ") + c->get_name();
      found = found || c->get_name() == argv[1];
    }
    if (!found) {
      std::cerr << "heli: unknown command '" << argv[1] << "' (one of " << known << ")\n";
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints its message (or the help); its own codes (104-109) would hide that this is
    // bad input: every command-line error is exit code 2, as for a bad config.
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (*qp) return heli::run_qp_tool(qp_file, qp_out);
    if (*report) return heli::write_report(report_dir, true);
    if (*check) return heli::run_check(check_dir, check_config);
    if (*keys_init) return heli::init_keys(keys_dir, keys_days);
    if (*export_cmd) return heli::export_wide(export_dir, export_file);
    if (*tune) return heli::run_tune(tune_options);
    const heli::Config c = load(common);
    if (*config) {
      std::cout << heli::describe_config(c);
      return 0;
    }
    if ((*sim && !baud_accepted(sim_options.baud)) || (*gateway && !baud_accepted(gateway_options.baud)) ||
        (*board_check && !baud_accepted(check_options.baud)))
      return 2;
    if (*sim) {
      const heli::Scenario scenario = scenario_of(scenario_path, c);  // refused before the folder is made
      sim_options.config_path = common.config_path;
      sim_options.lockstep = !*realtime;
      sim_options.plot = !*no_plot;
      sim_options.rig = rig == "sim" ? heli::Rig::sim : rig == "virtual" ? heli::Rig::virtual_board : heli::Rig::board;
      sim_options.onboard_mpc = sim_mode == "onboard";
      if (sim_options.rig == heli::Rig::board && sim_options.port.empty()) {
        std::cerr << "heli: sim --rig board needs --port DEVICE\n";
        return 2;
      }
      if (sim_options.rig == heli::Rig::board) {
        // The rig is to fly now: a device that is not there is a mistake, not one to wait for.
        const std::string why = std::filesystem::exists(sim_options.port) ? heli::serial_device_problem(sim_options.port)
                                                                          : "no such device";
        if (!why.empty()) return refuse("--port " + sim_options.port, why);
      }
      for (const std::string& text : fault_texts) {
        heli::Fault fault;
        std::string why;
        if (!heli::parse_fault(text, fault, why)) {
          std::cerr << "heli: " << why << "\n";
          return 2;
        }
        sim_options.faults.push_back(fault);
      }
      if (const std::string why = heli::fault_problem(sim_options); !why.empty()) {
        std::cerr << "heli: " << why << "\n";
        return 2;
      }
      if (const std::string why = heli::record_folder_problem(sim_options.record_dir, sim_overwrite); !why.empty())
        return refuse("--record " + sim_options.record_dir, why);
      if (sim_options.rig == heli::Rig::sim && sim_mode == "onboard") {
        std::cerr << "heli: --mode onboard needs a board (--rig virtual or board)\n";
        return 2;
      }
      if (sim_options.standby && sim_mode == "onboard") {
        std::cerr << "heli: --standby needs the MPC on the host (--mode host): the board runs the MPC itself\n";
        return 2;
      }
      heli::schedule_as_batch_work(sim_options.lockstep);
      return heli::run_sim(sim_options, c, scenario);
    }
    if (*setpoint) return heli::send_setpoint(c, theta, psi, at, setpoint_timeout);
    if (*arm || *disarm) return heli::send_arm_request(c, bool(*arm), arm_timeout);
    if (*gateway && gateway->count("--wait-for") == 0 && gateway_mode == "host") gateway_wait = "estimator,controller";
    const char* controller_name = controller_options.standby ? "standby" : "controller";
    for (auto [cmd, self, text, nodes] : {std::tuple{plant, "plant", &plant_wait, &plant_options.wait_for},
                                          {estimator, "estimator", &estimator_wait, &estimator_options.wait_for},
                                          {controller, controller_name, &controller_wait, &controller_options.wait_for},
                                          {gateway, "gateway", &gateway_wait, &gateway_options.wait_for}})
      if (*cmd) {
        *nodes = heli::split_list(*text, ',', true);
        if (const std::string why = heli::unknown_node(*nodes, self); !why.empty()) return refuse("--wait-for " + *text, why);
      }
    heli::install_stop_handlers();
    for (auto [cmd, node] : {std::pair{plant, "plant"}, {estimator, "estimator"}, {controller, "controller"},
                             {gateway, "gateway"}, {board_sim, "board"}})
      if (*cmd) {
        const bool lockstep = (cmd == plant && !*plant_realtime) || (cmd == estimator && estimator_options.lockstep) ||
                              (cmd == controller && controller_options.lockstep);
        schedule_node(c.realtime, cmd == controller ? controller_name : node, !lockstep);
      }
    if (*plant) {
      plant_options.lockstep = !*plant_realtime;
      if (plant->count("--duration") == 0) plant_options.duration = c.duration;
      return heli::run_plant_node(c, plant_options);
    }
    if (*estimator) return heli::run_estimator_node(c, estimator_options);
    if (*controller) return heli::run_controller_node(c, controller_options);
    if (*scenario) return heli::run_scenario_source(c, scenario_of(scenario_path, c));
    if (*replay) return heli::run_replay(c, replay_options);
    if (*board_sim) return heli::run_board_sim(c, board_options);
    if (*board_check) return heli::run_board_check(c, check_options);
    if (*bridge) {
      if (const std::string why = heli::bind_address_problem(bridge_options.bind); !why.empty())
        return refuse("--bind " + bridge_options.bind, why);
      return heli::run_foxglove_bridge(c, bridge_options);
    }
    if (*gateway) {
      gateway_options.mode = gateway_mode == "onboard" ? heli::proto::Mode::onboard_mpc : heli::proto::Mode::host_control;
      return heli::run_gateway(c, gateway_options);
    }
    if (*topics) return heli::run_topics(c, topics_wait);
    if (*echo || *hz) {
      std::string& topic = *echo ? echo_options.topic : hz_options.topic;
      const std::string named = heli::data_topic_named(topic);
      if (named.empty()) return refuse("TOPIC " + topic, "no such topic (one of " + heli::data_topic_list() + ")");
      topic = named;
      echo_options.format = *echo_csv ? heli::EchoFormat::csv : *echo_json ? heli::EchoFormat::json : heli::EchoFormat::yaml;
      return *echo ? heli::run_echo(c, echo_options) : heli::run_hz(c, hz_options);
    }
    if (*monitor) {
      monitor_options.live = !quiet;
      monitor_options.log_time = monitor_log_time == "sim" ? heli::LogTime::sim : heli::LogTime::wall;
      monitor_options.wait_for_topics = heli::split_list(wait_topics, ',', true);
      if (const std::string why = heli::unknown_topic(monitor_options.wait_for_topics); !why.empty())
        return refuse("--wait-for-topics " + wait_topics, why);
      if (const std::string why = heli::record_folder_problem(monitor_options.record_dir, monitor_overwrite || monitor_options.append);
          !why.empty())
        return refuse("--record " + monitor_options.record_dir, why);
      return heli::run_monitor_node(c, monitor_options);
    }
  } catch (const heli::ConfigError& e) {
    std::cerr << "heli: " << e.what() << "\n";
    return 2;
  } catch (const heli::DdsSettingsError& e) {
    std::cerr << "heli: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "heli: error: " << e.what() << "\n";
    return 1;
  }
  return 1;
}

}  // namespace
