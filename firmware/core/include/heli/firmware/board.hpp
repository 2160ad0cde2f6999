// What the portable firmware core needs from a board. Implemented by the K64F port, the QEMU
// mps2-an386 port and the virtual board (the core built for the host, wired to a plant model).
#pragma once

#include <cstddef>
#include <cstdint>

namespace heli::fw {

class Board {
 public:
  virtual ~Board() = default;
  // Encoder positions in counts since start-up (quadrature x4), pitch and yaw.
  virtual void read_encoders(std::int32_t& pitch, std::int32_t& yaw) = 0;
  // Motor signals in % (already clamped to 0..100 by the core); 0 means stopped.
  virtual void set_motors(float pitch, float yaw) = 0;
  // Non-blocking UART: read up to `capacity` received bytes; queue bytes for sending (returns
  // how many were queued, fewer when the transmit buffer is full).
  virtual std::size_t uart_read(std::uint8_t* data, std::size_t capacity) = 0;
  virtual std::size_t uart_write(const std::uint8_t* data, std::size_t length) = 0;
  // Free-running cycle counter and its frequency (for solve-time telemetry).
  virtual std::uint32_t cycles() = 0;
  virtual std::uint32_t cycles_per_second() = 0;
  virtual void kick_watchdog() = 0;
  // The board's own error counters since boot (proto::Diagnostics without tx_dropped, which the
  // core counts); a board that cannot lose anything keeps the zeros.
  struct Counters {
    std::uint32_t encoder_errors = 0, tick_overruns = 0, rx_dropped = 0;
  };
  virtual Counters counters() { return {}; }
};

}  // namespace heli::fw
