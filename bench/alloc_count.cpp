// Counts a process's heap allocations (malloc, calloc, realloc: every operator new ends in one of
// them), for the allocations section of scripts/bench.sh. Loaded with LD_PRELOAD, each process
// appends "PID COUNT ARGV..." to the file named by HELI_ALLOC_LOG as it exits. heli leaves through
// _Exit (app/src/main.cpp), which skips destructors, so _Exit and _exit report too.
#include <fcntl.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
}

namespace {

std::atomic<unsigned long> g_allocations{0};
std::atomic<bool> g_reported{false};

// Only system calls and the stack: the heap is what is being counted.
void report() {
  if (g_reported.exchange(true)) return;
  const char* path = std::getenv("HELI_ALLOC_LOG");
  if (path == nullptr) return;
  char line[512];
  int length = std::snprintf(line, sizeof line, "%d %lu ", int(getpid()), g_allocations.load());
  const int cmdline = open("/proc/self/cmdline", O_RDONLY);
  char argv[256];
  const ssize_t n = cmdline < 0 ? 0 : read(cmdline, argv, sizeof argv - 1);
  if (cmdline >= 0) close(cmdline);
  for (ssize_t i = 0; i < n && length < int(sizeof line) - 2; ++i) line[length++] = argv[i] == '\0' ? ' ' : argv[i];
  line[length++] = '\n';
  const int out = open(path, O_WRONLY | O_APPEND | O_CREAT, 0644);
  if (out < 0) return;
  if (write(out, line, std::size_t(length)) < 0) {}  // a lost line shows as a missing node
  close(out);
}

struct ReportAtExit {
  ~ReportAtExit() { report(); }
} g_report_at_exit;

}  // namespace

extern "C" {

void* malloc(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}

void* calloc(std::size_t count, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}

void* realloc(void* p, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, size);
}

[[noreturn]] void _Exit(int code) {
  report();
  syscall(SYS_exit_group, code);
  __builtin_unreachable();
}

[[noreturn]] void _exit(int code) {
  report();
  syscall(SYS_exit_group, code);
  __builtin_unreachable();
}

}  // extern "C"
