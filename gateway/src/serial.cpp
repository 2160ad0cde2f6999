// The serial device of the board link: raw 8N1 at any accepted rate. Linux's termios has no B250000
// (nor constants for other non-standard rates), so the rate goes through termios2 with BOTHER;
// glibc's <termios.h> and the kernel's <asm/termbits.h> cannot share a file, hence this one.
#include <asm/termbits.h>
#include <fcntl.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "heli/gateway/gateway.hpp"
#include "heli/protocol/link_rate.hpp"

namespace heli {

std::string baud_refusal() {
  return std::string("not a rate the board's USB-serial bridge (OpenSDA) reproduces: it divides 48 MHz by 16 x baud with "
                     "no fraction, so 460800 and 921600 come out 8.5 % off; use ") +
         proto::kBaudRatesText;
}

int open_serial(const std::string& port, int baud, std::string& error) {
  if (!proto::supported_baud(baud)) {
    error = "baud rate " + std::to_string(baud) + ": " + baud_refusal();
    return -1;
  }
  const int fd = ::open(port.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) {
    error = std::strerror(errno);
    return -1;
  }
  termios2 t{};
  if (ioctl(fd, TCGETS2, &t) != 0) {
    error = std::string("not a serial device: ") + std::strerror(errno);
    ::close(fd);
    return -1;
  }
  // Raw mode (what cfmakeraw does), 8N1, receiver on, modem lines ignored.
  t.c_iflag &= ~tcflag_t(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
  t.c_oflag &= ~tcflag_t(OPOST);
  t.c_lflag &= ~tcflag_t(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
  t.c_cflag &= ~tcflag_t(CSIZE | PARENB | CSTOPB | CBAUD | (CBAUD << IBSHIFT));
  t.c_cflag |= CS8 | CLOCAL | CREAD | BOTHER | (BOTHER << IBSHIFT);
  t.c_ispeed = speed_t(baud);
  t.c_ospeed = speed_t(baud);
  t.c_cc[VMIN] = 1;
  t.c_cc[VTIME] = 0;
  if (ioctl(fd, TCSETS2, &t) != 0) {
    error = std::string("cannot configure: ") + std::strerror(errno);
    ::close(fd);
    return -1;
  }
  return fd;
}

}  // namespace heli
