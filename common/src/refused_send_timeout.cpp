// setsockopt() that refuses, without a system call, a send timeout the kernel always refuses;
// every other option is handed on to the C library's setsockopt().
//
// Before each datagram it sends, Fast DDS 2.9's UDP transport sets the socket's SO_SNDTIMEO to
// what is left of its writer's blocking time, all of it in the microseconds field: about 86 400 s
// (a day) with heli's QoS. The kernel refuses any microseconds outside 0..999 999 (EDOM), so the
// call never changes the socket, and Fast DDS ignores its result. That was one system call per
// datagram, 9 of a lockstep sample's 37, at about 1 us each on the virtual machines heli is
// tested on (README, the lockstep benchmark). Answered here, the caller sees the kernel's own
// answer for every socket; only for a descriptor that is no socket, where the kernel would have
// said EBADF or ENOTSOCK first, it gets EDOM. This definition takes the place of the C library's
// in every executable linked with it.
#include <dlfcn.h>
#include <sys/socket.h>
#include <sys/time.h>

#include <cerrno>
#include <cstring>

namespace {

using SetsockoptFunction = int (*)(int, int, int, const void*, socklen_t);

SetsockoptFunction c_library_setsockopt() {
  static const auto next = reinterpret_cast<SetsockoptFunction>(dlsym(RTLD_NEXT, "setsockopt"));
  return next;
}

// The kernel's check of a SO_SNDTIMEO value (sock_set_timeout: EDOM).
bool always_refused(int level, int name, const void* value, socklen_t size) {
  if (level != SOL_SOCKET || name != SO_SNDTIMEO || value == nullptr || size != sizeof(timeval)) return false;
  timeval timeout;
  std::memcpy(&timeout, value, sizeof timeout);
  return timeout.tv_usec < 0 || timeout.tv_usec >= 1000000;
}

}  // namespace

extern "C" int setsockopt(int socket, int level, int name, const void* value, socklen_t size) noexcept {
  if (always_refused(level, name, value, size)) {
    errno = EDOM;
    return -1;
  }
  return c_library_setsockopt()(socket, level, name, value, size);
}
