// The topic tools against real nodes: `heli topics`, `heli echo` and `heli hz` on a real-time
// run, each ending cleanly on Ctrl-C (SIGINT); nodes started by hand exit when their run is over
// unless --stay.
#include <gtest/gtest.h>

#include <cstdlib>
#include <regex>

#include "e2e_support.hpp"

namespace heli {
namespace {

using test::Process;
using test::domain_config;

int lines_of(const std::string& text) { return int(std::count(text.begin(), text.end(), '\n')); }

// Waits until `p` printed a line holding `what` on stdout.
bool wait_for_output(const Process& p, const std::string& what, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (p.out().find(what) == std::string::npos) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return true;
}

TEST(TopicTools, TopicsEchoAndHzOnARealTimeRun) {
  const std::string dir = test::make_test_dir("topic_tools");
  const std::string config = domain_config(dir, 131);
  const std::string scenario = test::write_file(dir + "/scenario.yaml",
                                                "duration: 120\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n"
                                                "  - {t: 2, theta: 0.1, psi: 0}\n");
  Process sim({"sim", "--config", config, "--scenario", scenario, "--realtime", "--record", dir + "/run"}, dir, "sim");
  {
    Process first({"echo", "--config", config, "heli/measurement", "--count", "1"}, dir, "first");
    ASSERT_TRUE(first.wait(60)) << "no measurement within 60 s";
    ASSERT_EQ(first.exit_code(), 0) << first.err();
  }

  Process topics({"topics", "--config", config}, dir, "topics");
  ASSERT_TRUE(topics.wait(30));
  ASSERT_EQ(topics.exit_code(), 0) << topics.err();
  const std::string list = topics.out();
  EXPECT_NE(list.find("heli/measurement  heli::msg::Measurement\n  writers 1:\n    plant  [reliable, transient-local, "
                      "deadline 0.2 s"),
            std::string::npos)
      << list;
  EXPECT_NE(list.find("heli/actuator_command  heli::msg::ActuatorCommand\n  writers 1:\n    controller"), std::string::npos) << list;
  EXPECT_TRUE(std::regex_search(list, std::regex("heli/state_estimate[^\\n]*\\n  writers 1:\\n    estimator[^\\n]*\\n"
                                                 "  readers [0-9]+:\\n(    [^\\n]*\\n)*    controller  \\[best-effort, volatile")))
      << list;

  Process json({"echo", "--config", config, "actuator_command", "--count", "3", "--json"}, dir, "json");
  Process csv({"echo", "--config", config, "state_estimate", "--count", "4", "--csv"}, dir, "csv");
  Process yaml({"echo", "--config", config, "measurement", "--count", "2"}, dir, "yaml");
  for (Process* p : {&json, &csv, &yaml}) {
    ASSERT_TRUE(p->wait(30));
    EXPECT_EQ(p->exit_code(), 0) << p->err();
  }
  EXPECT_EQ(lines_of(json.out()), 3) << json.out();
  EXPECT_TRUE(std::regex_search(json.out(), std::regex("^\\{\"k\": [0-9]+, \"epoch\": [0-9]+, \"stamp\": [0-9.e+-]+, \"vm_pitch\": ")))
      << json.out();
  EXPECT_EQ(lines_of(csv.out()), 5) << csv.out();
  EXPECT_EQ(csv.out().rfind("k,epoch,stamp,theta,psi,theta_dot,psi_dot,", 0), 0u) << csv.out();
  EXPECT_EQ(lines_of(yaml.out()), 15) << yaml.out();  // 7 fields twice and one "---"
  EXPECT_NE(yaml.out().find("\nvm_yaw: "), std::string::npos) << yaml.out();
  EXPECT_NE(yaml.out().find("\n---\nk: "), std::string::npos) << yaml.out();

  // Ctrl-C ends echo and hz cleanly, with exit code 0.
  Process echo({"echo", "--config", config, "plant_truth"}, dir, "echo");
  Process hz({"hz", "--config", config, "measurement"}, dir, "hz");
  ASSERT_TRUE(wait_for_output(echo, "failsafe: ", 30)) << echo.err();
  ASSERT_TRUE(wait_for_output(hz, "window 100", 60)) << hz.out() << hz.err();  // a full window
  for (Process* p : {&echo, &hz}) {
    p->signal(SIGINT);
    ASSERT_TRUE(p->wait(10)) << "not stopped by SIGINT";
    EXPECT_EQ(p->exit_code(), 0) << p->err();
  }
  // Ts = 50 ms: 20 Hz on the wall clock; loose bounds, the machine may be busy.
  std::smatch m;
  const std::string rates = hz.out();
  const std::string last = rates.substr(rates.rfind("heli/measurement: "));
  ASSERT_TRUE(std::regex_search(last, m, std::regex("^heli/measurement: ([0-9.]+) Hz  min [0-9.]+ s  max [0-9.]+ s  std dev "
                                                    "[0-9.]+ s  window 100  deadline 200 ms: ([0-9]+) missed")))
      << rates;
  EXPECT_GT(std::stod(m[1]), 12.0) << rates;
  EXPECT_LT(std::stod(m[1]), 28.0) << rates;

  Process unknown({"echo", "--config", config, "heli/nothing"}, dir, "unknown");
  ASSERT_TRUE(unknown.wait(10));
  EXPECT_EQ(unknown.exit_code(), 2);
  EXPECT_NE(unknown.err().find("TOPIC heli/nothing: no such topic (one of measurement, "), std::string::npos) << unknown.err();

  sim.signal(SIGINT);
  ASSERT_TRUE(sim.wait(30));
}

// A lockstep loop follows no clock: its writers offer no deadline (a real-time plant offers the
// estimator's timeout, above), which spares Fast DDS a timer restart at every write.
TEST(TopicTools, LockstepLoopWritersOfferNoDeadline) {
  const std::string dir = test::make_test_dir("lockstep_qos");
  const std::string config = domain_config(dir, 190);
  // The plant waits for a recorder that never comes: the loop's writers are up, and nothing flies.
  Process plant({"plant", "--config", config, "--lockstep", "--wait-for", "estimator,controller,recorder"}, dir, "plant");
  Process estimator({"estimator", "--config", config, "--lockstep"}, dir, "estimator");
  Process controller({"controller", "--config", config, "--lockstep"}, dir, "controller");
  // Until each of the three has announced its writers (a busy machine starts them slowly).
  std::string list;
  for (int tries = 0; tries < 10; ++tries) {
    Process topics({"topics", "--config", config, "--wait", "3"}, dir, "topics");
    ASSERT_TRUE(topics.wait(30));
    ASSERT_EQ(topics.exit_code(), 0) << topics.err();
    list = topics.out();
    if (list.find("writers 1:\n    plant") != std::string::npos && list.find("writers 1:\n    estimator") != std::string::npos &&
        list.find("writers 1:\n    controller") != std::string::npos)
      break;
  }
  for (const char* writer : {"heli/measurement  heli::msg::Measurement\n  writers 1:\n    plant  [reliable, transient-local, liveliness",
                             "heli/state_estimate  heli::msg::StateEstimate\n  writers 1:\n    estimator  [reliable, transient-local, liveliness",
                             "heli/actuator_command  heli::msg::ActuatorCommand\n  writers 1:\n    controller  [reliable, transient-local, liveliness"})
    EXPECT_NE(list.find(writer), std::string::npos) << writer << "\n" << list;
  for (Process* p : {&plant, &estimator, &controller}) {
    p->signal(SIGTERM);
    ASSERT_TRUE(p->wait(10)) << "not stopped by SIGTERM";
  }
  EXPECT_EQ(plant.err().find("running:"), std::string::npos) << plant.err();
}

TEST(TopicTools, NodesStartedByHandExitWhenTheRunIsOverUnlessStay) {
  const std::string dir = test::make_test_dir("stay");
  const std::string config = domain_config(dir, 132);
  Process estimator({"estimator", "--config", config}, dir, "estimator");
  Process controller({"controller", "--config", config, "--stay"}, dir, "controller");
  Process plant({"plant", "--config", config, "--lockstep", "--duration", "2", "--wait-for", "estimator,controller"}, dir, "plant");
  ASSERT_TRUE(plant.wait(60));
  ASSERT_EQ(plant.exit_code(), 0) << plant.err();
  ASSERT_TRUE(estimator.wait(30)) << "the estimator did not exit after the run:\n" << estimator.err();
  EXPECT_EQ(estimator.exit_code(), 0);
  EXPECT_NE(estimator.err().find("finished: the run is over: exiting"), std::string::npos) << estimator.err();
  // --stay: still there, waiting for the next plant.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (controller.err().find("waiting for a plant (--stay)") == std::string::npos && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_NE(controller.err().find("ready: the run is over: waiting for a plant (--stay)"), std::string::npos) << controller.err();
  EXPECT_FALSE(controller.wait(1)) << "exited although --stay";
  controller.signal(SIGTERM);
  ASSERT_TRUE(controller.wait(10));
  EXPECT_EQ(controller.exit_code(), 0);
}

}  // namespace
}  // namespace heli
