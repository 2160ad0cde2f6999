// Safety by freshness and recovery, end to end over real processes: forged samples during a
// flight are ignored and counted while the loop keeps tracking, and the failsafe still trips
// when the real controller stops; a restarted controller, `heli arm` after the failsafe and a
// restarted plant each resume with no move larger than the rate limit.
#include <gtest/gtest.h>

#include <signal.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "e2e_support.hpp"
#include "heli/common/dds.hpp"
#include "heli/monitor/csv_table.hpp"

namespace heli {
namespace {

using test::at;
using test::domain_config;
using test::Process;

constexpr double kTs = 0.05;

const std::string kSetpoints = "duration: 60\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 0.5, theta: 0.2, psi: 0.1}\n";

// The index of the first row of `truth` at or after which `failsafe` is set, or -1.
long first_failsafe(const CsvTable& truth, std::size_t from = 0) {
  for (std::size_t i = from; i < truth.rows(); ++i)
    if (truth.column("failsafe")[i] != 0) return long(i);
  return -1;
}

// A participant that is not part of heli: it learns the plant's epoch from a real measurement,
// then floods the loop with samples whose k lie far in the future (a forged measurement and a
// forged full-throttle command every 10 ms) until stopped.
class Forger {
 public:
  explicit Forger(int domain)
      : dds_(on_domain(domain), "forger"),
        measurements_(dds_.reader<msg::Measurement>(ReaderHistory::latest)),
        forged_measurements_(dds_.writer<msg::Measurement>()),
        forged_commands_(dds_.writer<msg::ActuatorCommand>()) {}

  void start() {
    thread_ = std::thread([this] { run(); });
  }
  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  ~Forger() { stop(); }
  int sent() const { return sent_; }

 private:
  void run() {
    msg::Measurement real;
    while (!stop_ && !measurements_.take(real)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    for (std::uint32_t i = 0; !stop_; ++i) {
      msg::Measurement m = real;
      m.k(1000000 + i);
      m.theta(0.5);
      forged_measurements_.write(m);
      msg::ActuatorCommand c;
      c.k(2000000000u + i);
      c.epoch(real.epoch());
      c.vm_pitch(100);
      c.vm_yaw(100);
      forged_commands_.write(c);
      ++sent_;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  Participant dds_;
  Reader<msg::Measurement> measurements_;
  Writer<msg::Measurement> forged_measurements_;
  Writer<msg::ActuatorCommand> forged_commands_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> sent_{0};
};

TEST(Recovery, ForgedSamplesAreIgnoredAndTheFailsafeStillTripsWhenTheControllerStops) {
  const std::string dir = test::make_test_dir("forged");
  const std::string config = domain_config(dir, 81);
  const std::string scenario = test::write_file(dir + "/scenario.yaml", kSetpoints);
  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process setpoints({"scenario", "--config", config, "--scenario", scenario}, dir, "setpoints");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config, "--wait-setpoints"}, dir, "controller");
  Process plant({"plant", "--config", config, "--realtime", "--duration", "10", "--wait-for",
                 "estimator,controller,recorder,setpoints"},
                dir, "plant");
  auto forger = std::make_unique<Forger>(81);
  forger->start();
  ASSERT_TRUE(test::when_logged(plant, "info: running:", 60)) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(7200));
  controller.signal(SIGKILL);  // the forger goes on: its commands must not keep the motors running
  ASSERT_TRUE(plant.wait(30));
  forger->stop();
  const int forged = forger->sent();
  // Gone while its readers still live: a Fast DDS 2.9 writer whose history holds unacknowledged
  // samples of departed readers was once seen to livelock in its destructor.
  forger.reset();
  EXPECT_EQ(plant.exit_code(), 0) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  for (Process* p : {&recorder, &estimator, &setpoints}) p->signal(SIGTERM);
  ASSERT_TRUE(recorder.wait(10));
  ASSERT_GT(forged, 300);

  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  const CsvTable commands = CsvTable::read(dir + "/run/actuator_command.csv");
  // The forged commands never reached the motors, and every one of them was counted.
  for (double v : truth.column("vm_pitch")) ASSERT_LT(v, 60.0);
  EXPECT_GE(truth.column("commands_rejected").back(), 300.0);
  // Some forged measurement (k >= 1e6) was seen and ignored; the first ones may precede the match.
  EXPECT_NE(estimator.err().find("ignored measurement k=1000"), std::string::npos) << estimator.err();
  // The loop tracked the set-point all along, blind neither to its plant nor to its estimates.
  EXPECT_LT(std::abs(at(truth, "theta", 7.0) - 0.2), 0.01);
  EXPECT_LT(std::abs(at(truth, "psi", 7.0) - 0.1), 0.01);
  // The recording holds the forged commands (k >= 2e9) beside the controller's; none of the
  // controller's answers a forged estimate (k >= 1e6).
  for (double k : commands.column("k")) EXPECT_TRUE(k < 1000.0 || k >= 2e9) << "the controller answered k = " << k;
  // The real controller stopped: motors off within the command timeout, forged commands or not.
  const long off = first_failsafe(truth);
  ASSERT_GE(off, 0) << "the failsafe never tripped";
  double last_command = 0;
  for (std::size_t i = 0; i < commands.rows(); ++i)
    if (commands.column("k")[i] < 1000.0) last_command = std::max(last_command, commands.column("stamp")[i]);
  EXPECT_GT(last_command, 6.0);
  EXPECT_LE(truth.column("stamp")[off] - last_command, 0.2 + 1e-9);
  for (std::size_t i = off; i < truth.rows(); ++i) EXPECT_EQ(truth.column("vm_pitch")[i], 0.0);
}

// Every sample's motor signal within the rate limit of the previous one, except where the
// failsafe cuts the motors (the one move allowed to be large: to 0).
void expect_no_bump(const CsvTable& truth, double du_max = 5) {
  for (std::size_t i = 1; i < truth.rows(); ++i) {
    if (truth.column("epoch")[i] != truth.column("epoch")[i - 1]) continue;  // another plant
    if (truth.column("failsafe")[i] != 0) continue;
    for (const char* u : {"vm_pitch", "vm_yaw"})
      EXPECT_LE(std::abs(truth.column(u)[i] - truth.column(u)[i - 1]), du_max)
          << u << " at t = " << truth.column("stamp")[i];
  }
}

TEST(Recovery, ARestartedControllerArmAfterTheFailsafeAndARestartedPlantResumeWithoutABump) {
  const std::string dir = test::make_test_dir("restart");
  const std::string config = domain_config(dir, 82);
  const std::string scenario = test::write_file(dir + "/scenario.yaml", kSetpoints);
  const std::vector<std::string> plant_args = {"plant", "--config", config, "--realtime", "--duration", "8",
                                               "--wait-for", "estimator,controller,recorder,setpoints"};
  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process setpoints({"scenario", "--config", config, "--scenario", scenario}, dir, "setpoints");
  // --stay: both serve the second plant too.
  Process estimator({"estimator", "--config", config, "--stay"}, dir, "estimator");
  auto controller = std::make_unique<Process>(std::vector<std::string>{"controller", "--config", config, "--stay"}, dir, "controller");
  Process plant(plant_args, dir, "plant");
  ASSERT_TRUE(test::when_logged(plant, "info: running:", 60)) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  // The controller dies and comes back after 1 s: the plant failed safe meanwhile and stays off.
  controller.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  controller = std::make_unique<Process>(std::vector<std::string>{"controller", "--config", config, "--stay"}, dir, "controller2");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  Process arm({"arm", "--config", config}, dir, "arm");
  ASSERT_TRUE(arm.wait(10));
  EXPECT_EQ(arm.exit_code(), 0) << arm.err();
  EXPECT_NE(arm.err().find("plant accepted: armed"), std::string::npos) << arm.err();
  ASSERT_TRUE(plant.wait(30));
  EXPECT_EQ(plant.exit_code(), 0) << plant.err();
  // A new plant (a new epoch, k from 0): the estimator and controller follow it.
  Process plant2({"plant", "--config", config, "--realtime", "--duration", "4", "--wait-for",
                  "estimator,controller,recorder,setpoints"},
                 dir, "plant2");
  ASSERT_TRUE(plant2.wait(40));
  EXPECT_EQ(plant2.exit_code(), 0) << plant2.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  for (Process* p : {&recorder, &estimator, &setpoints, controller.get()}) p->signal(SIGTERM);
  ASSERT_TRUE(recorder.wait(10));

  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  expect_no_bump(truth);
  // First plant: failsafe after the controller died, cleared by `heli arm`, flying again.
  const long off = first_failsafe(truth);
  ASSERT_GE(off, 0) << "the failsafe never tripped";
  long back = off;
  while (back < long(truth.rows()) && truth.column("failsafe")[back] != 0) ++back;
  ASSERT_LT(back, long(truth.rows())) << "never re-armed";
  const double first_epoch = truth.column("epoch")[0];
  EXPECT_EQ(truth.column("epoch")[back], first_epoch);
  long second = back;
  while (second < long(truth.rows()) && truth.column("epoch")[second] == first_epoch) ++second;
  EXPECT_EQ(first_failsafe(truth, back), -1L) << "a failsafe after the re-arm";
  // Flying again: after the re-arm the motors climb back from 0 (within the rate limit) to hover.
  EXPECT_GT(truth.column("vm_pitch")[second - 1], 15.0);
  // Second plant: its own epoch, flown from its first sample without a failsafe.
  ASSERT_LT(second, long(truth.rows())) << "the second plant was not recorded";
  EXPECT_NE(truth.column("epoch")[second], first_epoch);
  EXPECT_EQ(truth.column("k")[second], 0.0);
  EXPECT_GT(truth.rows() - second, 60u);
  EXPECT_EQ(truth.column("commands_rejected").back(), 0.0);
  test::expect_commands_within_limits(CsvTable::read(dir + "/run/actuator_command.csv"));
}

// The rig time from the last sample whose command came from `from` to the first taken from
// `to` (truth's `controller` column), for every such takeover.
std::vector<double> takeovers(const CsvTable& truth, double from, double to) {
  std::vector<double> times;
  const auto& by = truth.column("controller");
  double last_from = NAN;
  for (std::size_t i = 20; i < truth.rows(); ++i) {  // after the start, where the first command wins
    const bool arrived = truth.column("command_latency")[i] >= 0;  // else the command in force is held
    if (by[i] == from && arrived) last_from = truth.column("stamp")[i];
    if (by[i] == to && !std::isnan(last_from)) {
      times.push_back(truth.column("stamp")[i] - last_from);
      last_from = NAN;
    }
  }
  return times;
}

TEST(Recovery, AHotStandbyTakesOverFromAKilledAndFromAFrozenPrimaryWithoutFailsafeOrBump) {
  const std::string dir = test::make_test_dir("standby");
  const std::string config = domain_config(dir, 83);
  const std::string scenario = test::write_file(dir + "/scenario.yaml", kSetpoints);
  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process setpoints({"scenario", "--config", config, "--scenario", scenario}, dir, "setpoints");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process standby({"controller", "--config", config, "--standby"}, dir, "standby");
  const std::vector<std::string> primary_args = {"controller", "--config", config};
  auto primary = std::make_unique<Process>(primary_args, dir, "primary");
  Process plant({"plant", "--config", config, "--realtime", "--duration", "11", "--wait-for",
                 "estimator,controller,standby,recorder,setpoints"},
                dir, "plant");
  ASSERT_TRUE(test::when_logged(plant, "info: running:", 60)) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  primary.reset();  // SIGKILL: the standby takes over
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  // A new primary takes the output back, then freezes: the standby takes over again.
  primary = std::make_unique<Process>(primary_args, dir, "primary2");
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  primary->signal(SIGSTOP);
  ASSERT_TRUE(plant.wait(30));
  EXPECT_EQ(plant.exit_code(), 0) << plant.err();
  primary->signal(SIGCONT);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  for (Process* p : {&recorder, &estimator, &setpoints, &standby, primary.get()}) p->signal(SIGTERM);
  ASSERT_TRUE(recorder.wait(10));

  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_EQ(first_failsafe(truth), -1L) << "a failsafe sample at a takeover";
  expect_no_bump(truth);
  const std::vector<double> to_standby = takeovers(truth, 1, 2), back = takeovers(truth, 2, 1);
  // At least the two forced takeovers (a primary command late by two samples under load hands
  // the output to the standby for a sample too, as it should).
  ASSERT_GE(to_standby.size(), 2u) << "the standby did not take over twice";
  ASSERT_GE(back.size(), 1u) << "the new primary did not take the output back";
  for (double t : to_standby) {
    EXPECT_LT(t, 0.2) << "takeover slower than the failsafe window";
    std::printf("takeover by the standby after %.0f ms of rig time\n", t * 1e3);
  }
  // (A resumed primary's first commands answer samples long gone: refused as stale and counted.)
  EXPECT_LT(std::abs(at(truth, "theta", 11.0) - 0.2), 0.01);
}

TEST(Recovery, TwoPrimaryControllersAreReported) {
  const std::string dir = test::make_test_dir("rival");
  const std::string config = domain_config(dir, 84);
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process first({"controller", "--config", config}, dir, "first");
  Process second({"controller", "--config", config}, dir, "second");
  // Both on the domain before the flight, and a flight long enough for them to see each other: the
  // plant waits for one controller (a controller is ready only once a plant is there). A lockstep
  // flight of 3 s was once over 0.2 s after the second one had joined, and one of 10 s, 0.26 s of
  // wall time beside two CPU hogs, 0.19 s after the second was ready. 300 s take 1-3 s.
  ASSERT_TRUE(test::when_logged(first, "info: DDS domain", 60)) << first.err();
  ASSERT_TRUE(test::when_logged(second, "info: DDS domain", 60)) << second.err();
  Process plant({"plant", "--config", config, "--lockstep", "--duration", "300", "--wait-for", "estimator,controller"}, dir,
                "plant");
  ASSERT_TRUE(plant.wait(30));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  for (Process* p : {&estimator, &first, &second}) p->signal(SIGTERM);
  ASSERT_TRUE(first.wait(10) && second.wait(10));
  const std::string logs = first.err() + second.err();
  EXPECT_NE(logs.find("another primary controller commands on domain"), std::string::npos) << logs;
}

TEST(Recovery, DisarmTurnsTheMotorsOffAndArmBringsThemBackAndBothNeedAPlantToAnswer) {
  const std::string dir = test::make_test_dir("arm");
  const std::string config = domain_config(dir, 85);
  Process lonely({"disarm", "--config", config, "--timeout", "1"}, dir, "lonely");
  ASSERT_TRUE(lonely.wait(10));
  EXPECT_EQ(lonely.exit_code(), 1);
  EXPECT_NE(lonely.err().find("no plant or gateway on domain 85 answered within 1 s"), std::string::npos) << lonely.err();

  Process recorder({"monitor", "--config", config, "--record", dir + "/run", "--quiet"}, dir, "recorder");
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config}, dir, "controller");
  // Long enough that `heli disarm` and `heli arm` (each discovering the plant, up to ~3 s on a
  // busy machine) both find it flying.
  Process plant({"plant", "--config", config, "--realtime", "--duration", "12", "--wait-for", "estimator,controller,recorder"},
                dir, "plant");
  ASSERT_TRUE(test::when_logged(plant, "info: running:", 60)) << plant.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  Process disarm({"disarm", "--config", config}, dir, "disarm");
  ASSERT_TRUE(disarm.wait(10));
  EXPECT_EQ(disarm.exit_code(), 0) << disarm.err();
  EXPECT_NE(disarm.err().find("plant accepted: disarmed at t = "), std::string::npos) << disarm.err();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  Process arm({"arm", "--config", config}, dir, "arm");
  ASSERT_TRUE(arm.wait(10));
  EXPECT_EQ(arm.exit_code(), 0) << arm.err();
  ASSERT_TRUE(plant.wait(30));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  for (Process* p : {&recorder, &estimator, &controller}) p->signal(SIGTERM);
  ASSERT_TRUE(recorder.wait(10));

  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  const long off = first_failsafe(truth);
  ASSERT_GE(off, 0) << "disarm did not turn the motors off";
  long back = off;
  while (back < long(truth.rows()) && truth.column("failsafe")[back] != 0) {
    EXPECT_EQ(truth.column("vm_pitch")[back], 0.0);
    ++back;
  }
  ASSERT_LT(back, long(truth.rows())) << "arm did not bring the motors back";
  EXPECT_GT(truth.column("stamp")[back] - truth.column("stamp")[off], 0.5);
  expect_no_bump(truth);
  EXPECT_GT(truth.column("vm_pitch").back(), 5.0) << "the motors did not start again";
}

TEST(Recovery, TheLaunchersStandbyTakesOverFromAKilledPrimaryInLockstep) {
  const std::string dir = test::make_test_dir("sim-standby");
  const std::string config = domain_config(dir, 86);
  Process sim({"sim", "--standby", "--fault", "controller:kill@20", "--config", config, "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(120));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_EQ(first_failsafe(truth), -1L);
  expect_no_bump(truth);
  // Lockstep runs ahead of the launcher's kill by a few seconds of rig time; by the end the
  // standby has flown for long.
  EXPECT_EQ(at(truth, "controller", 40.0), 2.0);
  EXPECT_EQ(truth.column("controller").back(), 2.0);
  EXPECT_LT(std::abs(at(truth, "psi", 46.95) - 0.3), 0.005);  // the standby flies the rest of the two-step test
  test::expect_decisions_certified(dir + "/run", config);
}

// The pid of the running process whose command line holds every one of `words` and not `except`
// (-1 if none): a node that `heli sim` started.
pid_t find_process(const std::vector<std::string>& words, const std::string& except) {
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(entry.path() / "cmdline");
    std::string line((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (char& ch : line) ch = ch == '\0' ? ' ' : ch;
    bool all = line.find(except) == std::string::npos;
    for (const std::string& w : words) all = all && line.find(w) != std::string::npos;
    if (all) return pid_t(std::stol(name));
  }
  return -1;
}

TEST(Recovery, TheLaunchersStandbyTakesOverFromAPrimaryThatFreezesByItselfInRealTime) {
  const std::string dir = test::make_test_dir("sim-standby-frozen");
  const std::string config = domain_config(dir, 87);
  const std::string scenario =
      test::write_file(dir + "/scenario.yaml", "duration: 12\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 0.5, theta: 0.2, psi: 0.1}\n");
  Process sim({"sim", "--standby", "--realtime", "--config", config, "--scenario", scenario, "--record", dir + "/run"}, dir, "sim");
  // Not through --fault: the launcher learns of it from the missing heartbeat alone.
  const std::vector<std::string> primary = {"controller", dir + "/run/config.yaml", "--wait-setpoints"};
  pid_t pid = -1;
  for (int i = 0; i < 300 && pid < 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    pid = find_process(primary, "--standby");
  }
  ASSERT_GT(pid, 0) << "no primary controller started";
  ASSERT_TRUE(test::when_logged(sim, "[plant] info: running:", 60)) << sim.err();
  std::this_thread::sleep_for(std::chrono::seconds(4));  // a few seconds of flight
  kill(pid, SIGSTOP);
  ASSERT_TRUE(sim.wait(120));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
  EXPECT_NE(sim.err().find("the controller (pid " + std::to_string(pid) + ") is frozen"), std::string::npos) << sim.err();
  EXPECT_NE(sim.err().find("the standby controller flies on alone"), std::string::npos) << sim.err();
  EXPECT_LT(find_process(primary, "--standby"), 0) << "the frozen primary was left behind";
  const CsvTable truth = CsvTable::read(dir + "/run/plant_truth.csv");
  EXPECT_EQ(first_failsafe(truth), -1L);
  expect_no_bump(truth);
  EXPECT_EQ(truth.column("controller").back(), 2.0);
  EXPECT_LT(std::abs(truth.column("theta").back() - 0.2), 0.01);
}

}  // namespace
}  // namespace heli
