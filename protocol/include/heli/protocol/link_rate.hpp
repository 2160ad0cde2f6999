// The UART rates of the link and what each control tick needs of them. Shared by the firmware
// (which rate it may run) and the host (which --baud it accepts). No heap, no I/O.
//
// The FRDM-K64F's UART reaches the host through OpenSDA's USB-serial bridge (DAPLink, k20dx), which
// divides 48 MHz by 16 x baud with no fractional part: 115200 and 230400 come out +0.16 %,
// 250000, 500000 and 1000000 exactly, while 460800 and 921600 land 8.5 % off and fail. Only the
// rates below are accepted anywhere.
#pragma once

#include <cstddef>
#include <cstdint>

#include "heli/protocol/protocol.hpp"

namespace heli::proto {

constexpr std::uint32_t kBaudRates[] = {115200, 230400, 250000, 500000, 1000000};
constexpr std::uint32_t kDefaultBaud = 115200;
constexpr const char* kBaudRatesText = "115200, 230400, 250000, 500000 or 1000000";

constexpr bool supported_baud(long baud) {
  for (const std::uint32_t b : kBaudRates)
    if (long(b) == baud) return true;
  return false;
}

// Bytes on the wire of a frame with `payload` bytes: header 4 + CRC 2, one COBS byte (frames are
// shorter than 254 bytes) and the delimiter.
constexpr std::size_t wire_bytes(std::size_t payload) { return payload + 8; }

// What the board sends every tick: a Measurement, plus a Telemetry in on-board MPC mode.
constexpr std::size_t bytes_from_board_per_tick(Mode mode) {
  return wire_bytes(20) + (mode == Mode::onboard_mpc ? wire_bytes(42) : 0);
}

// What the host sends every tick: a MotorCommand with its plan (45 bytes), or in on-board MPC mode
// a SetPoint.
constexpr std::size_t bytes_to_board_per_tick(Mode mode) {
  return mode == Mode::onboard_mpc ? wire_bytes(8) : wire_bytes(45);
}

// Fraction of the busier direction (8N1: 10 bits a byte) used at tick Ts: the line is full duplex.
constexpr double link_load(std::uint32_t baud, double Ts, Mode mode) {
  const std::size_t from = bytes_from_board_per_tick(mode), to = bytes_to_board_per_tick(mode);
  return double(from > to ? from : to) * 10.0 / (Ts * double(baud));
}

// At most half the line is planned for the per-tick frames: the rest absorbs the Status frame
// (once a second and on changes), the fault report, and the bridge's batching of bytes into USB
// transfers, so that the transmit ring never fills and drops frames.
constexpr double kMaxLinkLoad = 0.5;

// The slowest accepted rate that carries tick Ts in `mode`, or 0 if none does.
constexpr std::uint32_t required_baud(double Ts, Mode mode) {
  for (const std::uint32_t b : kBaudRates)
    if (link_load(b, Ts, mode) <= kMaxLinkLoad) return b;
  return 0;
}

}  // namespace heli::proto
