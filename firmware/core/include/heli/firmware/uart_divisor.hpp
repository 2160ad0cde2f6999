// The baud divisor of a Kinetis UART (K64F UART0: baud = clock / (16 (SBR + BRFA / 32))), with
// its error. constexpr, so the default rate is checked at compile time and any other at run time
// by the same code; the host tests check every accepted rate.
#pragma once

#include <cstdint>

namespace heli::fw {

struct UartDivisor {
  std::uint32_t sbr = 0;   // 13-bit integer part, 1..8191
  std::uint32_t brfa = 0;  // fine adjust, 0..31 (thirty-seconds)
  std::int32_t error_ppm = 0;  // (actual - wanted) / wanted, parts per million
  bool ok = false;         // SBR in range and |error| < 1 %
};

constexpr std::int32_t kMaxBaudErrorPpm = 10000;  // 1 %: 8N1 framing tolerates about 2 % per side

constexpr UartDivisor uart_divisor(std::uint32_t clock_hz, std::uint32_t baud) {
  UartDivisor d;
  if (baud == 0) return d;
  // 32 (SBR + BRFA/32) = 2 clock / baud, rounded to the nearest thirty-second.
  const std::uint64_t x32 = (4ull * clock_hz / baud + 1) / 2;
  d.sbr = std::uint32_t(x32 / 32);
  d.brfa = std::uint32_t(x32 % 32);
  if (x32 == 0) return d;
  const std::int64_t actual_micro = std::int64_t(2ull * clock_hz * 1000000ull / x32);  // baud x 10^6
  d.error_ppm = std::int32_t((actual_micro - std::int64_t(baud) * 1000000) / std::int64_t(baud));
  const std::int32_t magnitude = d.error_ppm < 0 ? -d.error_ppm : d.error_ppm;
  d.ok = d.sbr >= 1 && d.sbr <= 8191 && magnitude < kMaxBaudErrorPpm;
  return d;
}

}  // namespace heli::fw
