#include "bounded_deletion.hpp"

#include <pthread.h>
#include <semaphore.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <ctime>
#include <execinfo.h>
#include <memory>
#include <mutex>
#include <system_error>
#include <thread>

#include "heli/common/dds.hpp"

namespace heli {
namespace {

std::atomic<bool> deletions_bounded{false};

sem_t stack_written;

// The signal handler that a hung deletion's thread runs: its stack, to stderr (the node's log).
void write_stack(int) {
  const int saved = errno;
  void* frames[64];
  backtrace_symbols_fd(frames, backtrace(frames, 64), STDERR_FILENO);
  sem_post(&stack_written);
  errno = saved;
}

// Has `thread` write its stack, and waits for it up to kStackDumpWait.
void write_stack_of(std::thread& thread) {
  void* warm_up[1];
  backtrace(warm_up, 1);  // loads libgcc's unwinder here, not in the signal handler
  sem_init(&stack_written, 0, 0);
  struct sigaction action {}, previous {};
  action.sa_handler = write_stack;
  action.sa_flags = SA_RESTART;
  sigaction(SIGUSR2, &action, &previous);
  if (pthread_kill(thread.native_handle(), SIGUSR2) == 0) {
    timespec until{};
    clock_gettime(CLOCK_REALTIME, &until);
    until.tv_nsec += long(kStackDumpWait * 1e9);
    until.tv_sec += until.tv_nsec / 1000000000;
    until.tv_nsec %= 1000000000;
    while (sem_timedwait(&stack_written, &until) != 0 && errno == EINTR) {
    }
  }
  sigaction(SIGUSR2, &previous, nullptr);
}

}  // namespace

void abandon_hung_participant_deletions() { deletions_bounded = true; }

bool delete_within_patience(const std::function<void()>& deletion, spdlog::logger& log) {
  struct Done {
    std::mutex mutex;
    std::condition_variable changed;
    bool done = false;
  };
  auto state = std::make_shared<Done>();
  std::thread deleting;
  try {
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
  } catch (const std::system_error&) {  // no thread to be had (the process limit): here, then
    deletion();
    return true;
  }
  const auto finished = [&] { return state->done; };
  std::unique_lock<std::mutex> lock(state->mutex);
  if (!deletions_bounded) state->changed.wait(lock, finished);
  if (state->changed.wait_for(lock, std::chrono::duration<double>(kTeardownPatience), finished)) {
    lock.unlock();
    deleting.join();
    return true;
  }
  lock.unlock();
  log.error("Fast DDS did not finish deleting the participant within {:g} s; left running. Its thread's stack:",
            kTeardownPatience);
  write_stack_of(deleting);
  lock.lock();
  if (state->done) {
    lock.unlock();
    deleting.join();
    log.warn("the participant's deletion finished after all");
    return true;
  }
  deleting.detach();
  return false;
}

}  // namespace heli
