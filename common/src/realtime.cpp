#include "heli/common/realtime.hpp"

#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <sstream>

namespace heli {

// A caller without CAP_SYS_ADMIN may change a session's nice value only 0.1 s after any
// session's last change (EAGAIN): heli sim's nodes, started together, take turns, up to 2.2 s.
constexpr int kSessionNiceTurns = 20;

void set_session_nice(int nice) {
  const int group = ::open("/proc/self/autogroup", O_WRONLY | O_CLOEXEC);
  if (group < 0) return;  // no autogroup scheduling: nice alone decides
  char text[16];
  const char* end = std::to_chars(text, text + sizeof text, nice).ptr;
  // Refused without the right to raise a priority (EPERM): the session keeps its nice value.
  for (int turn = 0; ::write(group, text, std::size_t(end - text)) < 0 && errno == EAGAIN; ++turn) {
    if (turn == kSessionNiceTurns) {
      static const char refused[] = "heli: the kernel did not take this session's nice value within 2.2 s (EAGAIN)\n";
      [[maybe_unused]] const ssize_t said = ::write(STDERR_FILENO, refused, sizeof refused - 1);
      break;
    }
    const timespec wait{0, 110'000'000};
    ::nanosleep(&wait, nullptr);
  }
  ::close(group);
}

void schedule_as_batch_work(bool batch) {
  const sched_param none{};
  if (batch) sched_setscheduler(0, SCHED_BATCH, &none);
  else if (sched_getscheduler(0) == SCHED_BATCH) sched_setscheduler(0, SCHED_OTHER, &none);
}

bool has_terminal() {
  const int tty = ::open("/dev/tty", O_RDONLY | O_NOCTTY);
  if (tty < 0) return false;
  ::close(tty);
  return true;
}

void favour_node_process(int nice) {
  errno = 0;
  const int given = getpriority(PRIO_PROCESS, 0);
  if (given != 0 || errno != 0) return;
  if (setpriority(PRIO_PROCESS, 0, nice) != 0) return;  // refused without the right: stays 0
  if (getsid(0) == getpid() || (!has_terminal() && setsid() != -1)) set_session_nice(nice);
}

int online_cpus() { return int(sysconf(_SC_NPROCESSORS_ONLN)); }

std::optional<std::vector<int>> parse_cpu_list(const std::string& text, int online) {
  std::vector<int> cpus;
  if (text.empty() || text.back() == ',') return std::nullopt;  // getline drops a last empty item
  std::stringstream items(text);
  std::string item;
  while (std::getline(items, item, ',')) {
    int first = -1, last = -1;
    char dash = 0, extra = 0;
    const int n = std::sscanf(item.c_str(), "%d%c%d%c", &first, &dash, &last, &extra);
    if (n == 1) last = first;
    else if (n != 3 || dash != '-') return std::nullopt;
    if (first < 0 || last < first || last >= online) return std::nullopt;
    for (int c = first; c <= last; ++c) cpus.push_back(c);
  }
  if (cpus.empty()) return std::nullopt;
  return cpus;
}

namespace {

std::string why_not(int error) {
  return error == EPERM ? "not permitted (needs root, CAP_SYS_NICE or an rtprio limit)" : std::strerror(error);
}

}  // namespace

RealtimeOutcome apply_realtime(const RealtimeSettings& settings) {
  RealtimeOutcome out;
  std::string applied;
  if (!settings.cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int c : parse_cpu_list(settings.cpus, online_cpus()).value_or(std::vector<int>{})) CPU_SET(c, &set);
    if (sched_setaffinity(0, sizeof set, &set) == 0) applied += "on CPUs " + settings.cpus;
    else out.refused.push_back("CPU affinity " + settings.cpus + ": " + why_not(errno));
  }
  if (settings.priority > 0) {
    sched_param param{};
    param.sched_priority = settings.priority;
    if (sched_setscheduler(0, SCHED_FIFO, &param) == 0)
      applied += std::string(applied.empty() ? "" : ", ") + "SCHED_FIFO priority " + std::to_string(settings.priority);
    else
      out.refused.push_back("SCHED_FIFO priority " + std::to_string(settings.priority) + ": " + why_not(errno));
    // No page fault in the loop: what is mapped now and later stays in RAM.
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) applied += std::string(applied.empty() ? "" : ", ") + "memory locked";
    else out.refused.push_back("memory locking: " + why_not(errno));
  }
  out.applied = applied;
  return out;
}

}  // namespace heli
