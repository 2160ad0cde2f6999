// A participant's deletion is bounded where the process asks for it (heli's main does): one that
// Fast DDS cannot finish (here a reader's callback that never returns, which the deletion waits
// for) is left running after kTeardownPatience, with its thread's stack in the log, so a node
// still stops within heli sim's grace.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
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

// What the reader's callback shares with the test: on the heap and never freed, since a callback
// left running outlives the test's frame.
struct Callback {
  std::promise<void> entered;
  std::promise<void> never;
  bool first = true;
};

struct Deletion {
  double seconds = -1;  // -1: no sample arrived
  bool participant_gone = false;
};

// Deletes a participant whose reader took a sample, with this process's stderr in `log_path`;
// when `hold_the_callback`, that reader's callback is running and never returns.
Deletion delete_participant(int domain, bool hold_the_callback, const std::string& log_path) {
  const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ::dup2(log, STDERR_FILENO);
  abandon_hung_participant_deletions();
  const DdsSettings settings = on_domain(domain);
  const pid_t sender = start_sender(settings);
  auto receiver = std::make_unique<Participant>(settings, "teardown_receiver");
  Reader<msg::SetPoint> reader = receiver->reader<msg::SetPoint>(ReaderHistory::all);
  auto* shared = new Callback;
  reader.on_data([shared, hold_the_callback] {
    if (!shared->first) return;
    shared->first = false;
    shared->entered.set_value();
    if (hold_the_callback) shared->never.get_future().wait();
  });
  Deletion d;
  if (shared->entered.get_future().wait_for(std::chrono::seconds(30)) != std::future_status::ready) return d;
  const auto start = Clock::now();
  receiver.reset();
  d.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  d.participant_gone = fdds::DomainParticipantFactory::get_instance()->lookup_participant(domain) == nullptr;
  kill(sender, SIGKILL);
  return d;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(ParticipantTeardown, AHungDeletionIsLeftAfterThePatienceWithItsStackInTheLog) {
  const int domain = test::claim_domain(192);
  const std::string log = test::make_test_dir("teardown-hung") + "/receiver.log";
  EXPECT_TRUE(test::in_child([&] {
    const Deletion d = delete_participant(domain, true, log);
    return d.seconds >= kTeardownPatience && d.seconds < kTeardownPatience + kStackDumpWait + 0.5 &&
           !d.participant_gone;
  }));
  const std::string text = read_file(log);
  EXPECT_NE(text.find("[teardown_receiver] error: Fast DDS did not finish deleting the participant within 1.5 s"),
            std::string::npos)
      << text;
  // backtrace_symbols_fd's frames: the thread waits inside Fast DDS's deletion.
  EXPECT_NE(text.find("libfastrtps.so"), std::string::npos) << text;
  EXPECT_NE(text.find("delete_contained_entities"), std::string::npos) << text;
}

TEST(ParticipantTeardown, ADeletionThatFinishesIsWaitedForAndNotReported) {
  const int domain = test::claim_domain(193);
  const std::string log = test::make_test_dir("teardown-clean") + "/receiver.log";
  EXPECT_TRUE(test::in_child([&] {
    const Deletion d = delete_participant(domain, false, log);
    return d.seconds >= 0 && d.seconds < kTeardownPatience && d.participant_gone;
  }));
  EXPECT_EQ(read_file(log).find("did not finish"), std::string::npos) << read_file(log);
}

}  // namespace
}  // namespace heli
