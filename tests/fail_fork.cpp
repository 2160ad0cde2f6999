// LD_PRELOAD library for the launcher's tests: the HELI_FAIL_FORK_AT-th fork() of a process
// fails with EAGAIN, as it does when the user's process limit is reached.
#include <dlfcn.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>

extern "C" pid_t fork() {
  static int calls = 0;
  static const auto real_fork = reinterpret_cast<pid_t (*)()>(dlsym(RTLD_NEXT, "fork"));
  const char* fail_at = std::getenv("HELI_FAIL_FORK_AT");
  if (fail_at != nullptr && ++calls == std::atoi(fail_at)) {
    errno = EAGAIN;
    return -1;
  }
  return real_fork();
}
