// setsockopt() with heli's refused send timeout (common/src/refused_send_timeout.cpp): a send
// timeout the kernel always refuses is refused as the kernel does, without asking it, and the
// socket keeps its timeout; every other option reaches the kernel as given, with its error.
#include <dlfcn.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <utility>

#include "child_process.hpp"

namespace {

// A UDP socket, closed at the end of the scope.
struct Socket {
  Socket() : fd(socket(AF_INET, SOCK_DGRAM, 0)) {}
  ~Socket() { close(fd); }
  int fd;
};

timeval send_timeout(int fd) {
  timeval t{-1, -1};
  socklen_t size = sizeof t;
  getsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &t, &size);
  return t;
}

// setsockopt's result and errno.
std::pair<int, int> set_send_timeout(int fd, long seconds, long microseconds) {
  const timeval t{seconds, microseconds};
  errno = 0;
  const int result = setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &t, sizeof t);
  return {result, errno};
}

TEST(RefusedSendTimeout, TakesThePlaceOfTheCLibrarysForTheLibraries) {
  EXPECT_EQ(dlsym(RTLD_DEFAULT, "setsockopt"), reinterpret_cast<void*>(&setsockopt));
  EXPECT_NE(dlsym(RTLD_NEXT, "setsockopt"), reinterpret_cast<void*>(&setsockopt));
}

// Fast DDS 2.9's value (a day, in microseconds) and the two edges of the kernel's range.
TEST(RefusedSendTimeout, IsRefusedAsTheKernelRefusesItAndTheSocketKeepsItsTimeout) {
  const Socket s;
  ASSERT_EQ(set_send_timeout(s.fd, 2, 500000), std::make_pair(0, 0));
  for (long microseconds : {86399999998L, 1000000L, -1L}) {
    EXPECT_EQ(set_send_timeout(s.fd, 0, microseconds), std::make_pair(-1, EDOM)) << microseconds;
    EXPECT_EQ(send_timeout(s.fd).tv_sec, 2);
    EXPECT_EQ(send_timeout(s.fd).tv_usec, 500000);
  }
}

// The kernel keeps a timeout in scheduler ticks, so the values read back are whole ticks.
TEST(RefusedSendTimeout, ATimeoutInRangeIsSet) {
  const Socket s;
  EXPECT_EQ(set_send_timeout(s.fd, 0, 999999), std::make_pair(0, 0));
  EXPECT_GE(send_timeout(s.fd).tv_usec + 1000000 * send_timeout(s.fd).tv_sec, 990000);
  EXPECT_EQ(set_send_timeout(s.fd, 1, 500000), std::make_pair(0, 0));
  EXPECT_EQ(send_timeout(s.fd).tv_sec, 1);
  EXPECT_EQ(send_timeout(s.fd).tv_usec, 500000);
  EXPECT_EQ(set_send_timeout(s.fd, 0, 0), std::make_pair(0, 0));
  EXPECT_EQ(send_timeout(s.fd).tv_sec, 0);
  EXPECT_EQ(send_timeout(s.fd).tv_usec, 0);
}

// The kernel, made to refuse every setsockopt, is not asked for the refused timeout, and is
// asked for the rest.
TEST(RefusedSendTimeout, OnlyTheRefusedTimeoutIsAnsweredWithoutTheKernel) {
  EXPECT_TRUE(heli::test::in_child([] {
    const Socket s;
    const int on = 1;
    if (!heli::test::refuse_system_call(SYS_setsockopt)) return false;
    errno = 0;
    const bool others_reach_it = setsockopt(s.fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on) == -1 && errno == EPERM;
    return others_reach_it && set_send_timeout(s.fd, 0, 999999) == std::make_pair(-1, EPERM) &&
           set_send_timeout(s.fd, 0, 86399999998L) == std::make_pair(-1, EDOM);
  }));
}

TEST(RefusedSendTimeout, OtherOptionsReachTheKernelWithTheirError) {
  const Socket s;
  const int on = 1;
  EXPECT_EQ(setsockopt(s.fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on), 0);
  int got = 0;
  socklen_t size = sizeof got;
  ASSERT_EQ(getsockopt(s.fd, SOL_SOCKET, SO_REUSEADDR, &got, &size), 0);
  EXPECT_EQ(got, 1);
  errno = 0;
  EXPECT_EQ(setsockopt(-1, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on), -1);
  EXPECT_EQ(errno, EBADF);
  const timeval t{0, 1000};
  errno = 0;
  EXPECT_EQ(setsockopt(s.fd, SOL_SOCKET, SO_SNDTIMEO, &t, 4), -1);  // too short: the kernel's EINVAL
  EXPECT_EQ(errno, EINVAL);
}

}  // namespace
