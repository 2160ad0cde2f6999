// Real-time scheduling of the loop's nodes (realtime.*, --rt-priority, --cpu): CPU lists, the loop
// clock and stall watch, the scheduler a process really gets, the nice values of real-time and
// lockstep nodes, a real-time run whose nodes say they run SCHED_FIFO with locked memory, and bad
// lists and priorities refused before anything starts.
#include <gtest/gtest.h>
#include <linux/capability.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <sstream>

#include "child_process.hpp"
#include "e2e_support.hpp"
#include "heli/common/realtime.hpp"

namespace heli {
namespace {

using test::Process;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(Realtime, CpuListsAsTasksetWritesThem) {
  EXPECT_EQ(parse_cpu_list("0", 2), (std::vector<int>{0}));
  EXPECT_EQ(parse_cpu_list("0,1", 2), (std::vector<int>{0, 1}));
  EXPECT_EQ(parse_cpu_list("1-3,0", 4), (std::vector<int>{1, 2, 3, 0}));
  for (const char* bad : {"", "2", "0-2", "1-0", "-1", "a", "0,", "0-", "0x", "0,,1", "1.5"})
    EXPECT_FALSE(parse_cpu_list(bad, 2).has_value()) << "'" << bad << "'";
}

// A loop within a period of its slot keeps its clock; one further behind restarts it from now,
// and the slots after follow from there.
TEST(Realtime, AClockMoreThanAPeriodBehindRestartsFromNow) {
  RealTimeClock clock(0.05, 100.0);
  EXPECT_DOUBLE_EQ(clock.slot(3), 100.15);
  EXPECT_EQ(clock.catch_up(3, 100.15 + 0.049), 0.0);  // late, but within a period
  EXPECT_DOUBLE_EQ(clock.slot(4), 100.2);
  EXPECT_NEAR(clock.catch_up(4, 100.2 + 0.3), 0.3, 1e-12);  // frozen for 0.3 s
  EXPECT_DOUBLE_EQ(clock.slot(4), 100.5);
  EXPECT_DOUBLE_EQ(clock.slot(5), 100.55);
  EXPECT_EQ(clock.catch_up(5, 100.55), 0.0);
}

TEST(Realtime, AGapBetweenTurnsLongerThanTheStallIsAStall) {
  StallWatch turns(0.05, 10.0);
  EXPECT_FALSE(turns.turn(10.002));
  EXPECT_FALSE(turns.turn(10.051));  // 49 ms
  EXPECT_TRUE(turns.turn(10.2));
  EXPECT_FALSE(turns.turn(10.201));
}

// As root (CI): the calling process runs SCHED_FIFO at the priority, on the CPU; then back.
TEST(Realtime, ApplyingSetsTheSchedulerAffinityAndLocksMemory) {
  const RealtimeOutcome outcome = apply_realtime({7, "0"});
  ASSERT_TRUE(outcome.refused.empty()) << outcome.refused.front();
  EXPECT_EQ(outcome.applied, "on CPUs 0, SCHED_FIFO priority 7, memory locked");
  EXPECT_EQ(sched_getscheduler(0), SCHED_FIFO);
  sched_param param{};
  ASSERT_EQ(sched_getparam(0, &param), 0);
  EXPECT_EQ(param.sched_priority, 7);
  cpu_set_t set;
  ASSERT_EQ(sched_getaffinity(0, sizeof set, &set), 0);
  EXPECT_EQ(CPU_COUNT(&set), 1);
  EXPECT_TRUE(CPU_ISSET(0, &set));

  sched_param normal{};
  ASSERT_EQ(sched_setscheduler(0, SCHED_OTHER, &normal), 0);
  munlockall();
  CPU_ZERO(&set);
  for (int c = 0; c < online_cpus(); ++c) CPU_SET(c, &set);
  ASSERT_EQ(sched_setaffinity(0, sizeof set, &set), 0);
  EXPECT_TRUE(apply_realtime({}).applied.empty());  // nothing asked, nothing done
}

// Field `n` of /proc/PID/task/TID/stat for each of a process's threads (Fast DDS's among them),
// as one set of values.
std::set<int> thread_stat_values(pid_t pid, int n) {
  std::set<int> values;
  for (const auto& task : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task")) {
    const std::string stat = read_file(task.path().string() + "/stat");
    std::istringstream fields(stat.substr(stat.rfind(')') + 2));
    std::string field;
    for (int i = 3; i <= n && fields >> field; ++i) {}
    values.insert(std::stoi(field));
  }
  return values;
}

std::set<int> nice_of(pid_t pid) { return thread_stat_values(pid, 19); }
std::set<int> policies_of(pid_t pid) { return thread_stat_values(pid, 41); }

// The policies of the launcher and of each of its children (`role`), once the plant flies.
std::map<std::string, std::set<int>> flight_policies(Process& sim) {
  for (int i = 0; i < 1000 && sim.err().find("[plant] info: running") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::map<std::string, std::set<int>> policies = {{"sim", policies_of(sim.pid())}};
  for (const char* role : {"plant", "estimator", "controller", "monitor", "scenario"})
    policies[role] = policies_of(test::child_with_role(sim.pid(), role));
  return policies;
}

// A lockstep flight is batch work, every process and thread (Fast DDS's too): a woken thread does
// not preempt the node that wrote. A real-time flight is not, even when the process that started
// it was (its nodes get the normal scheduler back).
TEST(Realtime, ALockstepFlightIsBatchWorkAndARealTimeOneIsNot) {
  const std::string dir = test::make_test_dir("batch");
  const std::string config = test::domain_config(dir, 177);
  const std::string scenario = test::write_file(dir + "/long.yaml", "duration: 900\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  const std::string rt_scenario = test::write_file(dir + "/short.yaml", "duration: 4\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  const auto only = [](int policy) {
    std::map<std::string, std::set<int>> all;
    for (const char* role : {"sim", "plant", "estimator", "controller", "monitor", "scenario"}) all[role] = {policy};
    return all;
  };
  {
    Process sim({"sim", "--lockstep", "--no-plot", "--config", config, "--scenario", scenario, "--record", dir + "/lockstep"}, dir,
                "lockstep");
    EXPECT_EQ(flight_policies(sim), only(SCHED_BATCH)) << sim.err();
    ASSERT_TRUE(sim.wait(120));
    EXPECT_EQ(sim.exit_code(), 0) << sim.err();
  }
  const sched_param none{};
  ASSERT_EQ(sched_setscheduler(0, SCHED_BATCH, &none), 0);
  Process sim({"sim", "--realtime", "--no-plot", "--config", config, "--scenario", rt_scenario, "--record", dir + "/realtime"}, dir,
              "realtime");
  ASSERT_EQ(sched_setscheduler(0, SCHED_OTHER, &none), 0);
  EXPECT_EQ(flight_policies(sim), only(SCHED_OTHER)) << sim.err();
  ASSERT_TRUE(sim.wait(60));
  EXPECT_EQ(sim.exit_code(), 0) << sim.err();
}

// This process without `capability` (effective), as a user's processes are.
bool without_capability(int capability) {
  __user_cap_header_struct header{_LINUX_CAPABILITY_VERSION_3, 0};
  __user_cap_data_struct data[2]{};
  if (syscall(SYS_capget, &header, data) != 0) return false;
  data[capability / 32].effective &= ~(1u << (capability % 32));
  return syscall(SYS_capset, &header, data) == 0;
}

// The kernel lets a caller without CAP_SYS_ADMIN change a session's nice value only 0.1 s after
// the last change of any session (EAGAIN): the second one here comes at once, and must still hold.
TEST(Realtime, ASessionNiceRefusedForComingTooSoonAfterAnotherIsSetOnItsTurn) {
  if (access("/proc/self/autogroup", F_OK) != 0) GTEST_SKIP() << "no autogroup scheduling on this kernel";
  EXPECT_TRUE(test::in_child([] {
    if (!without_capability(CAP_SYS_ADMIN) || setsid() < 0) return false;
    set_session_nice(3);
    set_session_nice(4);
    return read_file("/proc/self/autogroup").find(" nice 4") != std::string::npos;
  }));
}

// A node started by hand (not by heli sim) at nice 0 takes -10 itself where it may, -5 if it runs
// lockstep (no deadline: below a real-time loop beside it); one started with `nice -n 3` (here:
// the test's own nice, inherited) keeps it. Without a terminal (this test under ctest, or CI) it
// also takes a session of its own at that nice: in the test's session its nice counted only
// against the test's own processes, and a lockstep flight beside it starved it.
TEST(Realtime, ANodeStartedByHandTakesNiceMinus10WhereItMayAndKeepsAGivenOne) {
  const std::string dir = test::make_test_dir("nice");
  const std::string domain = std::to_string(test::claim_domain(173));
  const bool own_session = geteuid() == 0 && !has_terminal();
  const auto nice_once_started = [&](const std::string& name, const char* mode, int expected) {
    Process plant({"plant", "--domain", domain, mode}, dir, name);
    for (int i = 0; i < 500 && plant.err().find("DDS domain") == std::string::npos; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    EXPECT_EQ(nice_of(plant.pid()), std::set<int>{expected}) << name << ": every thread";
    if (!own_session || expected == 3) return;
    EXPECT_EQ(getsid(plant.pid()), plant.pid()) << name;
    const std::string group = Process::slurp("/proc/" + std::to_string(plant.pid()) + "/autogroup");
    EXPECT_NE(group.find("nice " + std::to_string(expected)), std::string::npos) << name << ": " << group;
  };
  ASSERT_EQ(getpriority(PRIO_PROCESS, 0), 0);
  nice_once_started("default", "--realtime", geteuid() == 0 ? -10 : 0);
  nice_once_started("lockstep", "--lockstep", geteuid() == 0 ? -5 : 0);
  ASSERT_EQ(setpriority(PRIO_PROCESS, 0, 3), 0);
  nice_once_started("given", "--realtime", 3);
  if (geteuid() == 0) setpriority(PRIO_PROCESS, 0, 0);
}

TEST(Realtime, ARealTimeRunOnSchedFifoAndItsLatencyHistogram) {
  const std::string dir = test::make_test_dir("rt");
  const std::string config = test::domain_config(dir, 141);
  const std::string scenario =
      test::write_file(dir + "/short.yaml", "duration: 3\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 1, theta: 0.1, psi: 0}\n");
  Process sim({"sim", "--realtime", "--rt-priority", "5", "--cpu", "0", "--config", config, "--scenario", scenario,
               "--record", dir + "/run"},
              dir, "sim");
  ASSERT_TRUE(sim.wait(90));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  for (const char* node : {"plant", "estimator", "controller"})
    EXPECT_NE(sim.err().find(std::string("[") + node + "] info: real time: on CPUs 0, SCHED_FIFO priority 5, memory locked"),
              std::string::npos)
        << node << ":\n" << sim.err();
  EXPECT_NE(sim.out().find("measurement -> command at the plant: median "), std::string::npos) << sim.out();
  EXPECT_NE(sim.out().find(" us, p90 "), std::string::npos) << sim.out();
  EXPECT_NE(sim.out().find(" us, p99.9 "), std::string::npos) << sim.out();
  if (geteuid() == 0) {
    EXPECT_NE(sim.err().find("[plant] info: nice -10\n"), std::string::npos) << sim.err();
  }
  // The run's config carries them, so hand-started nodes of the same run get them too.
  const std::string recorded = read_file(dir + "/run/config.yaml");
  EXPECT_NE(recorded.find("priority: 5"), std::string::npos) << recorded;
}

// A lockstep flight runs flat out and has no deadline: at -10 it starved real-time runs beside it,
// at 0 two CPU hogs starved it.
TEST(Realtime, ALockstepRunsNodesComeBelowRealTimeLoops) {
  const std::string dir = test::make_test_dir("lockstep-nice");
  const std::string config = test::domain_config(dir, 176);
  const std::string scenario = test::write_file(dir + "/short.yaml", "duration: 3\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n");
  Process sim({"sim", "--lockstep", "--no-plot", "--config", config, "--scenario", scenario, "--record", dir + "/run"}, dir, "sim");
  ASSERT_TRUE(sim.wait(90));
  ASSERT_EQ(sim.exit_code(), 0) << sim.err();
  for (const char* node : {"plant", "estimator", "controller"})
    EXPECT_NE(sim.err().find(std::string("[") + node + "] info: nice " + (geteuid() == 0 ? "-5" : "0") + " (lockstep: no deadline, below real-time loops, batch work)"),
              std::string::npos)
        << node << ":\n" << sim.err();
}

TEST(Realtime, BadPrioritiesAndCpuListsAreRefusedBeforeAnythingStarts) {
  const std::string dir = test::make_test_dir("rt-bad");
  const std::string nine = test::write_file(dir + "/nine.yaml", "realtime: {cpus: '0-9'}\n");
  const std::string high = test::write_file(dir + "/high.yaml", "realtime: {priority: 100}\n");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"sim", "--cpu", "9"}, "--cpu"},
      {{"plant", "--cpu", "0-"}, "--cpu"},
      {{"controller", "--rt-priority", "100"}, "--rt-priority"},
      {{"sim", "--config", nine}, "realtime.cpus"},
      {{"estimator", "--config", high}, "realtime.priority"},
  };
  for (const auto& [args, culprit] : cases) {
    Process p(args, dir, "bad");
    ASSERT_TRUE(p.wait(30));
    EXPECT_EQ(p.exit_code(), 2) << args[0] << " " << args[1] << ": " << p.err();
    EXPECT_NE(p.err().find(culprit), std::string::npos) << p.err();
    EXPECT_EQ(p.err().find("starting"), std::string::npos) << "a node started: " << p.err();
  }
}

}  // namespace
}  // namespace heli
