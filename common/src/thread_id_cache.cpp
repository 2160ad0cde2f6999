// syscall(SYS_gettid) answered from a per-thread cache; every other system call is handed on to
// the C library's syscall().
//
// Debian builds Fast DDS 2.9 with its assertions on, and its WriterProxy asserts that it holds
// its lock by comparing thread ids that it asks the kernel for: 9 to 42 system calls per loop
// sample in each node. A system call costs about 1 us in the virtual machines heli is tested on,
// so that was up to 42 us of a lockstep sample, most of it on the loop's path (README, the
// lockstep benchmark). A thread's id does not change while it lives, so this definition, which
// takes the place of the C library's in every executable linked with it, asks once per thread.
#include <dlfcn.h>
#include <pthread.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cstdarg>

namespace {

thread_local long cached_thread_id = 0;

using SyscallFunction = long (*)(long, ...);

SyscallFunction c_library_syscall() {
  static const auto next = reinterpret_cast<SyscallFunction>(dlsym(RTLD_NEXT, "syscall"));
  return next;
}

// The one thread of a forked child is a new thread.
void forget_thread_id() { cached_thread_id = 0; }
const int forget_in_child = pthread_atfork(nullptr, nullptr, forget_thread_id);

}  // namespace

extern "C" long syscall(long number, ...) noexcept {
  if (number == SYS_gettid) {
    if (cached_thread_id == 0) cached_thread_id = c_library_syscall()(SYS_gettid);
    return cached_thread_id;
  }
  // As the C library's own: a system call takes at most 6 register-sized arguments.
  va_list list;
  va_start(list, number);
  long a[6];
  for (long& argument : a) argument = va_arg(list, long);
  va_end(list);
  return c_library_syscall()(number, a[0], a[1], a[2], a[3], a[4], a[5]);
}
