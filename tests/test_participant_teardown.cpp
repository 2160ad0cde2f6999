// A participant's deletion is bounded where the process asks for it (heli's main does): one that
// Fast DDS cannot finish (here a reader's callback that never returns, which the deletion waits
// for) ends the process after kTeardownPatience with kDeletionHungExit and the deleting thread's
// stack in its log, so a node always stops within heli sim's grace.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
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
  std::promise<void> deleting;  // set as the deletion starts
  std::promise<void> never;
  bool first = true;
};

// Deletes a participant whose reader took a sample, with this process's stderr in `log_path`,
// while that reader's callback holds on for `hold_s` (< 0: for ever). The seconds the deletion
// took (-1: no sample came, -2: the participant is still there).
double delete_participant(int domain, double hold_s, const std::string& log_path) {
  const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ::dup2(log, STDERR_FILENO);
  bound_participant_deletions();
  const DdsSettings settings = on_domain(domain);
  const pid_t sender = start_sender(settings);
  auto receiver = std::make_unique<Participant>(settings, "teardown_receiver");
  Reader<msg::SetPoint> reader = receiver->reader<msg::SetPoint>(ReaderHistory::all);
  auto* shared = new Callback;
  reader.on_data([shared, hold_s] {
    if (!shared->first) return;
    shared->first = false;
    shared->entered.set_value();
    if (hold_s < 0) shared->never.get_future().wait();
    shared->deleting.get_future().wait();
    std::this_thread::sleep_for(std::chrono::duration<double>(hold_s));
  });
  if (shared->entered.get_future().wait_for(std::chrono::seconds(30)) != std::future_status::ready) return -1;
  const auto start = Clock::now();
  std::fprintf(stderr, "deleting at %lld ns\n", static_cast<long long>(start.time_since_epoch().count()));
  shared->deleting.set_value();
  receiver.reset();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const bool gone = fdds::DomainParticipantFactory::get_instance()->lookup_participant(domain) == nullptr;
  kill(sender, SIGKILL);
  return gone ? seconds : -2;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(ParticipantTeardown, AHungDeletionEndsTheProcessAfterThePatienceWithItsStackInTheLog) {
  const int domain = test::claim_domain(192);
  const std::string log = test::make_test_dir("teardown-hung") + "/receiver.log";
  EXPECT_EQ(test::exit_code_in_child([&] { return int(delete_participant(domain, -1, log)); }), kDeletionHungExit);
  const double ended = Clock::now().time_since_epoch().count() * 1e-9;  // steady_clock: the system's monotonic clock
  const std::string text = read_file(log);
  const std::size_t at = text.find("deleting at ");
  ASSERT_NE(at, std::string::npos) << text;
  const double deleting = std::stod(text.substr(at + 12)) * 1e-9;
  EXPECT_GE(ended - deleting, kTeardownPatience) << text;
  EXPECT_LT(ended - deleting, kTeardownPatience + kStackDumpWait + 0.5) << text;
  EXPECT_NE(text.find("[teardown_receiver] error: Fast DDS did not finish deleting the participant within 1.5 s: "
                      "exiting with code 70"),
            std::string::npos)
      << text;
  // backtrace_symbols_fd's frames: the thread waits inside Fast DDS's deletion.
  EXPECT_NE(text.find("libfastrtps.so"), std::string::npos) << text;
  EXPECT_NE(text.find("delete_contained_entities"), std::string::npos) << text;
}

// The deletion waits for a callback that returns after 0.3 s: the destructor waits for the
// deletion, which removes the participant.
TEST(ParticipantTeardown, ADeletionThatFinishesWithinThePatienceIsWaitedForAndNotReported) {
  const int domain = test::claim_domain(193);
  const std::string log = test::make_test_dir("teardown-clean") + "/receiver.log";
  EXPECT_TRUE(test::in_child([&] {
    const double seconds = delete_participant(domain, 0.3, log);
    return seconds >= 0.3 && seconds < kTeardownPatience;
  }));
  EXPECT_EQ(read_file(log).find("did not finish"), std::string::npos) << read_file(log);
}

}  // namespace
}  // namespace heli
