// LD_PRELOAD library for the launcher's tests, each fault off unless its variable is set:
// - HELI_FAIL_FORK_AT=N: the N-th fork() of a process fails with EAGAIN, as at the user's
//   process limit;
// - HELI_IGNORE_SIGTERM_IN=ROLE: a `heli ROLE` process ignores SIGTERM (its stop handler, set
//   with signal(), becomes SIG_IGN), as a node that hangs on its way out would.
#include <dlfcn.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>

namespace {

template <class F>
F real(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}

// Whether this process is `heli ROLE ...`: its second argument is ROLE.
bool has_role(const char* role) {
  std::ifstream cmdline("/proc/self/cmdline");
  const std::string args((std::istreambuf_iterator<char>(cmdline)), std::istreambuf_iterator<char>());
  const std::size_t second = args.find('\0');
  return second != std::string::npos && args.compare(second + 1, std::strlen(role) + 1, std::string(role) + '\0') == 0;
}

}  // namespace

extern "C" pid_t fork() {
  static int calls = 0;
  static const auto real_fork = real<pid_t (*)()>("fork");
  const char* fail_at = std::getenv("HELI_FAIL_FORK_AT");
  if (fail_at != nullptr && ++calls == std::atoi(fail_at)) {
    errno = EAGAIN;
    return -1;
  }
  return real_fork();
}

extern "C" sighandler_t signal(int sig, sighandler_t handler) {
  static const auto real_signal = real<sighandler_t (*)(int, sighandler_t)>("signal");
  const char* role = std::getenv("HELI_IGNORE_SIGTERM_IN");
  if (sig == SIGTERM && role != nullptr && has_role(role)) handler = SIG_IGN;
  return real_signal(sig, handler);
}
