#include "bounded_deletion.hpp"

#include <execinfo.h>
#include <pthread.h>
#include <sys/time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <string>
#include <thread>

#include "heli/common/dds.hpp"
#include "heli/common/node.hpp"

namespace heli {
namespace {

std::atomic<bool> deletions_bounded{false};

void exit_hung(int) { _exit(kDeletionHungExit); }

// The signal handler that a hung deletion's thread runs: its stack to stderr (the node's log),
// and the process's end.
void write_stack_and_exit(int) {
  void* frames[64];
  backtrace_symbols_fd(frames, backtrace(frames, 64), STDERR_FILENO);
  _exit(kDeletionHungExit);
}

void on_signal(int signal, void (*handler)(int)) {
  struct sigaction action {};
  action.sa_handler = handler;
  sigaction(signal, &action, nullptr);
}

// Ends the process within kStackDumpWait, whatever blocks: its buffered output and the log line
// first, then the deleting thread's stack, if that thread takes the signal in time.
[[noreturn]] void exit_with_stack_of(std::thread& thread, const std::string& name) {
  on_signal(SIGALRM, exit_hung);
  sigset_t timer_signal;
  sigemptyset(&timer_signal);
  sigaddset(&timer_signal, SIGALRM);
  pthread_sigmask(SIG_UNBLOCK, &timer_signal, nullptr);  // this thread at least takes it
  const itimerval bound{{0, 0}, {0, long(kStackDumpWait * 1e6)}};
  setitimer(ITIMER_REAL, &bound, nullptr);
  std::fflush(nullptr);  // stdout to a file or pipe (heli tune's runs) is buffered
  try {
    node_logger(name)->error("Fast DDS did not finish deleting the participant within {:g} s: exiting with code {}. "
                             "The deleting thread's stack:",
                             kTeardownPatience, kDeletionHungExit);
  } catch (...) {
    static const char line[] = "heli: Fast DDS did not finish deleting a participant: exiting with code 70\n";
    [[maybe_unused]] const ssize_t written = ::write(STDERR_FILENO, line, sizeof line - 1);
  }
  void* warm_up[1];
  backtrace(warm_up, 1);  // loads libgcc's unwinder here, not in the signal handler
  on_signal(SIGUSR2, write_stack_and_exit);
  pthread_kill(thread.native_handle(), SIGUSR2);
  std::this_thread::sleep_for(std::chrono::duration<double>(kStackDumpWait));  // the handler or the timer ends it
  std::_Exit(kDeletionHungExit);
}

}  // namespace

void bound_participant_deletions() { deletions_bounded = true; }

void delete_within_patience(const std::function<void()>& deletion, const std::string& name) {
  if (!deletions_bounded) return deletion();
  std::future<void> finished;
  std::thread deleting;
  try {
    std::promise<void> done;
    finished = done.get_future();
    deleting = std::thread([deletion, done = std::move(done)]() mutable {
      sigset_t dump;
      sigemptyset(&dump);
      sigaddset(&dump, SIGUSR2);
      pthread_sigmask(SIG_UNBLOCK, &dump, nullptr);
      deletion();
      done.set_value();
    });
  } catch (...) {  // no memory or thread to be had (the process limit): here, unbounded
    return deletion();
  }
  if (finished.wait_for(std::chrono::duration<double>(kTeardownPatience)) == std::future_status::ready) {
    deleting.join();
    return;
  }
  exit_with_stack_of(deleting, name);
}

}  // namespace heli
