// Child processes of this executable: heli sim's nodes and heli tune's runs.
#pragma once

#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace heli {

// The path of this executable (/proc/self/exe).
std::string self_executable();

struct ChildSetup {
  // A session of its own at this nice value (set_session_nice; the nice only where the machine
  // allows it), so that the terminal's signals do not reach it; none: the parent's session.
  std::optional<int> session_nice;
  int output = -1;  // the descriptor the child's stdout and stderr go to; -1: the parent's
};

// Forks and execs `exe` with `args`; the pid, or -1 with fork's errno.
//
// The child keeps only stdin, stdout and stderr of the parent's descriptors: Fast DDS opens its
// sockets without close-on-exec, and every node held the launcher's participant's ports. It
// outlives no parent: when the parent dies (kill -9, the OOM killer), the kernel sends it
// SIGTERM, and it stops as if its parent had stopped it (a gateway disarms the board). Left
// alone, heli sim's nodes flew the rest of their run unsupervised. The parent must fork from a
// thread that lives as long as the child (PR_SET_PDEATHSIG follows the thread).
//
// Signals stay blocked from the fork until the child has the default handlers back: a SIGTERM
// between fork and exec ran the parent's stop handler in the child and was lost at the exec,
// so a node stopped just after its start ran on until it was killed 5 s later.
pid_t spawn(const std::string& exe, const std::vector<std::string>& args, const ChildSetup& setup);

}  // namespace heli
