// A participant's deletion is bounded: one that Fast DDS cannot finish (here a reader's callback
// that never returns, which the deletion waits for) is left running after kTeardownPatience, with
// its thread's stack in the log, so a node still exits within heli sim's 5 s after SIGTERM.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <csignal>

#include <chrono>
#include <fstream>
#include <future>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "child_process.hpp"
#include "heli/common/dds.hpp"
#include "process_support.hpp"

namespace heli {
namespace {

using Clock = std::chrono::steady_clock;

// Writes set-points every 20 ms in a process of its own (within one process, Fast DDS would call
// the reader's callback in the writer's thread), until this one ends.
pid_t start_sender(const DdsSettings& settings) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  Participant sender(settings, "teardown_sender");
  Writer<msg::SetPoint> writer = sender.writer<msg::SetPoint>();
  for (;;) {
    writer.write(msg::SetPoint{});
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// The seconds that deleting a participant takes, with this process's stderr in `log`; when
// `hold_a_callback`, a reader's callback of that participant is running and never returns.
double seconds_to_delete(bool hold_a_callback, const std::string& log_path) {
  const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ::dup2(log, STDERR_FILENO);
  const DdsSettings settings = on_domain(test::claim_domain(192));
  const pid_t sender = start_sender(settings);
  auto receiver = std::make_unique<Participant>(settings, "teardown_receiver");
  Reader<msg::SetPoint> reader = receiver->reader<msg::SetPoint>(ReaderHistory::all);
  std::promise<void> entered;
  std::promise<void> never;
  bool first = true;
  reader.on_data([&] {
    if (!first) return;
    first = false;
    entered.set_value();
    if (hold_a_callback) never.get_future().wait();
  });
  entered.get_future().wait();
  const auto start = Clock::now();
  receiver.reset();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  kill(sender, SIGKILL);
  return seconds;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(ParticipantTeardown, AHungDeletionIsLeftAfterThePatienceWithItsStackInTheLog) {
  const std::string log = test::make_test_dir("teardown") + "/hung.log";
  EXPECT_TRUE(test::in_child([&] {
    const double seconds = seconds_to_delete(true, log);
    return seconds >= kTeardownPatience && seconds < kTeardownPatience + 1.0;
  }));
  const std::string text = read_file(log);
  EXPECT_NE(text.find("[teardown_receiver] error: Fast DDS did not finish deleting the participant within 2 s"),
            std::string::npos)
      << text;
  // backtrace_symbols_fd's frames: the thread waits inside Fast DDS's deletion.
  EXPECT_NE(text.find("libfastrtps.so"), std::string::npos) << text;
  EXPECT_NE(text.find("delete_contained_entities"), std::string::npos) << text;
}

TEST(ParticipantTeardown, ADeletionThatFinishesIsWaitedForAndNotReported) {
  const std::string log = test::make_test_dir("teardown") + "/clean.log";
  EXPECT_TRUE(test::in_child([&] { return seconds_to_delete(false, log) < kTeardownPatience; }));
  EXPECT_EQ(read_file(log).find("did not finish"), std::string::npos) << read_file(log);
}

}  // namespace
}  // namespace heli
