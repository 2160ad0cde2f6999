#include "bounded_deletion.hpp"

#include <execinfo.h>
#include <pthread.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <thread>

#include "heli/common/dds.hpp"
#include "heli/common/node.hpp"

namespace heli {
namespace {

std::atomic<bool> deletions_bounded{false};

// The signal handler that a hung deletion's thread runs: its stack to stderr (the node's log),
// and the process's end.
void write_stack_and_exit(int) {
  void* frames[64];
  backtrace_symbols_fd(frames, backtrace(frames, 64), STDERR_FILENO);
  _exit(kDeletionHungExit);
}

[[noreturn]] void exit_with_stack_of(std::thread& thread) {
  void* warm_up[1];
  backtrace(warm_up, 1);  // loads libgcc's unwinder here, not in the signal handler
  struct sigaction action {};
  action.sa_handler = write_stack_and_exit;
  sigaction(SIGUSR2, &action, nullptr);
  pthread_kill(thread.native_handle(), SIGUSR2);
  std::this_thread::sleep_for(std::chrono::duration<double>(kStackDumpWait));
  std::_Exit(kDeletionHungExit);  // the thread did not take the signal in time
}

}  // namespace

void bound_participant_deletions() { deletions_bounded = true; }

void delete_within_patience(const std::function<void()>& deletion, const std::string& name) {
  if (!deletions_bounded) return deletion();
  struct Done {
    std::mutex mutex;
    std::condition_variable changed;
    bool done = false;
  };
  std::shared_ptr<Done> state;
  std::thread deleting;
  try {
    state = std::make_shared<Done>();
    deleting = std::thread([state, deletion] {
      sigset_t dump;
      sigemptyset(&dump);
      sigaddset(&dump, SIGUSR2);
      pthread_sigmask(SIG_UNBLOCK, &dump, nullptr);
      deletion();
      std::lock_guard<std::mutex> lock(state->mutex);
      state->done = true;
      state->changed.notify_all();
    });
  } catch (...) {  // no memory or thread to be had (the process limit): here, unbounded
    return deletion();
  }
  std::unique_lock<std::mutex> lock(state->mutex);
  if (state->changed.wait_for(lock, std::chrono::duration<double>(kTeardownPatience), [&] { return state->done; })) {
    lock.unlock();
    deleting.join();
    return;
  }
  node_logger(name)->error("Fast DDS did not finish deleting the participant within {:g} s: exiting with code {}. "
                           "The deleting thread's stack:",
                           kTeardownPatience, kDeletionHungExit);
  exit_with_stack_of(deleting);
}

}  // namespace heli
