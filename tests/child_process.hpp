// Test helpers that change a process for good, so they run in a forked child: in_child, and a
// kernel made to refuse one system call (seccomp).
#pragma once

#include <linux/filter.h>
#include <linux/seccomp.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstddef>
#include <iterator>

namespace heli::test {

// Runs `child` (an exit code) in a forked process; its exit code, or -1 if a signal ended it
// (SIGALRM after 60 s: a child that hangs does not hold the test for ctest's whole timeout).
template <class F>
int exit_code_in_child(F child) {
  const pid_t pid = fork();
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    alarm(60);
    _exit(child());
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Runs `child` in a forked process; true if it returned true.
template <class F>
bool in_child(F child) {
  return exit_code_in_child([&] { return child() ? 0 : 1; }) == 0;
}

// From now on the kernel refuses system call `number` to this process (EPERM).
inline bool refuse_system_call(long number) {
  sock_filter filter[] = {
      BPF_STMT(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, nr)),
      BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, static_cast<unsigned>(number), 0, 1),
      BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_ERRNO | EPERM),
      BPF_STMT(BPF_RET | BPF_K, SECCOMP_RET_ALLOW),
  };
  sock_fprog program{static_cast<unsigned short>(std::size(filter)), filter};
  return prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) == 0 && prctl(PR_SET_SECCOMP, SECCOMP_MODE_FILTER, &program) == 0;
}

}  // namespace heli::test
