#include "spawn.hpp"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <filesystem>

#include "heli/common/realtime.hpp"

namespace heli {
namespace {

struct Parent {
  pid_t pid;
  int open_max;
};

// `standard` becomes `output`, open across the exec (dup2 of a descriptor onto itself keeps its
// close-on-exec flag: `output` may be 1 or 2 if the parent had those closed).
int redirect(int output, int standard) {
  return output == standard ? fcntl(standard, F_SETFD, 0) : dup2(output, standard);
}

// The parent's handler would run in the child if the signal came before the exec; an ignored
// signal stays ignored, as an exec keeps it (nohup).
void default_unless_ignored(int sig) {
  struct sigaction was {};
  if (sigaction(sig, nullptr, &was) == 0 && was.sa_handler != SIG_IGN) std::signal(sig, SIG_DFL);
}

// In the new child, before the exec: only async-signal-safe calls.
[[noreturn]] void exec_child(const char* exe, char* const* argv, const ChildSetup& setup, Parent parent,
                             const sigset_t& mask) {
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (getppid() != parent.pid) _exit(127);  // the parent died before the line above
  if (setup.output >= 0)
    for (int standard : {STDOUT_FILENO, STDERR_FILENO})
      if (redirect(setup.output, standard) < 0) _exit(127);
  // close_range needs Linux 5.9 and may be refused by a container's seccomp filter.
  if (close_range(3, ~0U, 0) != 0)
    for (int fd = 3; fd < parent.open_max; ++fd) close(fd);
  if (setup.session_nice) {
    setsid();
    set_session_nice(*setup.session_nice);
    setpriority(PRIO_PROCESS, 0, *setup.session_nice);
  }
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) default_unless_ignored(sig);
  pthread_sigmask(SIG_SETMASK, &mask, nullptr);
  execv(exe, argv);
  _exit(127);
}

}  // namespace

std::string self_executable() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

pid_t spawn(const std::string& exe, const std::vector<std::string>& args, const ChildSetup& setup) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(exe.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const Parent parent{getpid(), int(sysconf(_SC_OPEN_MAX))};
  sigset_t all, before;
  sigfillset(&all);
  pthread_sigmask(SIG_BLOCK, &all, &before);
  const pid_t pid = fork();
  const int fork_error = errno;
  if (pid == 0) exec_child(exe.c_str(), argv.data(), setup, parent, before);
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
  errno = fork_error;
  return pid;
}

}  // namespace heli
