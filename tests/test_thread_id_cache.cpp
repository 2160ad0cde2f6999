// syscall() with heli's thread id cache (common/src/thread_id_cache.cpp): each thread gets its own
// id, asked of the kernel once; a forked child gets its own; every other system call reaches the
// kernel with all of its arguments and its error.
#include <dlfcn.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <set>
#include <thread>
#include <vector>

#include "child_process.hpp"

namespace {

long cached_gettid() { return syscall(SYS_gettid); }

// Shared libraries (Fast DDS) bind to the executable's syscall(), not the C library's.
TEST(ThreadIdCache, TakesThePlaceOfTheCLibrarysForTheLibraries) {
  EXPECT_EQ(dlsym(RTLD_DEFAULT, "syscall"), reinterpret_cast<void*>(&syscall));
  EXPECT_NE(dlsym(RTLD_NEXT, "syscall"), reinterpret_cast<void*>(&syscall));
}

TEST(ThreadIdCache, EachThreadGetsItsOwnId) {
  EXPECT_EQ(cached_gettid(), gettid());
  EXPECT_EQ(cached_gettid(), gettid());
  std::vector<long> ids(4, 0), kernel_ids(4, 0);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < ids.size(); ++i)
    threads.emplace_back([&, i] {
      ids[i] = cached_gettid();
      kernel_ids[i] = gettid();
    });
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(ids, kernel_ids);
  std::set<long> distinct(ids.begin(), ids.end());
  distinct.insert(gettid());
  EXPECT_EQ(distinct.size(), ids.size() + 1);
}

// The kernel is asked once per thread: after it refuses gettid, a thread that asked before still
// gets its id, and a thread that had not asked gets the kernel's refusal, not another's id.
TEST(ThreadIdCache, AThreadAsksTheKernelOnce) {
  EXPECT_TRUE(heli::test::in_child([] {
    const long id = cached_gettid();
    if (id != getpid() || !heli::test::refuse_system_call(SYS_gettid)) return false;
    if (gettid() != -EPERM) return false;  // the filter holds (glibc's gettid() returns the raw result)
    long fresh = 0;
    std::thread([&] { fresh = cached_gettid(); }).join();
    return cached_gettid() == id && fresh == -1;
  }));
}

TEST(ThreadIdCache, AForkedChildGetsItsOwnId) {
  const long parent = cached_gettid();
  EXPECT_TRUE(heli::test::in_child([parent] { return cached_gettid() == getpid() && cached_gettid() != parent; }));
}

TEST(ThreadIdCache, OtherCallsReachTheKernelWithAllTheirArgumentsAndTheirError) {
  EXPECT_EQ(syscall(SYS_getpid), getpid());
  errno = 0;
  EXPECT_EQ(syscall(SYS_close, -1), -1);
  EXPECT_EQ(errno, EBADF);
  // Six arguments: an anonymous mapping needs fd -1 and offset 0 to arrive as given.
  const long page = syscall(SYS_mmap, nullptr, 4096, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(reinterpret_cast<void*>(page), MAP_FAILED);
  static_cast<char*>(reinterpret_cast<void*>(page))[4095] = 1;
  EXPECT_EQ(syscall(SYS_munmap, page, 4096), 0);
  errno = 0;
  EXPECT_EQ(syscall(SYS_mmap, nullptr, 4096, PROT_READ, MAP_PRIVATE, -1, 0), -1);  // not anonymous: no file
  EXPECT_EQ(errno, EBADF);
}

}  // namespace
