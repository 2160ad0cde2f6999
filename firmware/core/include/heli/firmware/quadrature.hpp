// x4 quadrature decoding in software: the pitch encoder of the K64F port (no second hardware
// decoder reaches the FRDM-K64F headers) and the pin-interrupt stand-in of the QEMU port.
//
// update() runs in the both-edge pin interrupt of either channel and gets both pin levels as read
// there. The state is (A << 1) | B; with A leading B (the +1 direction) the pins go
//   00 -> 10 -> 11 -> 01 -> 00   (states 0 -> 2 -> 3 -> 1 -> 0)
// A table gives each (previous, current) pair its step: +1, -1, 0 (no change: a glitch shorter
// than the interrupt latency, or two edges of one pin, which cancel), or illegal (both pins
// changed: an edge was missed because two came within one interrupt latency, or noise). An
// illegal transition leaves the count alone (its direction is unknown) and is counted, so a
// wiring or noise problem shows up as a number instead of a drifting angle.
#pragma once

#include <cstdint>

namespace heli::fw {

class QuadratureDecoder {
 public:
  // Starts from the pins' current levels (count 0).
  void reset(bool a, bool b) {
    state_ = state_of(a, b);
    count_ = 0;
    illegal_ = 0;
  }

  void update(bool a, bool b) {
    const std::uint8_t now = state_of(a, b);
    const std::int8_t step = kStep[(state_ << 2) | now];
    state_ = now;
    if (step == kIllegal) {
      ++illegal_;
      return;
    }
    count_ += step;
  }

  std::int32_t count() const { return count_; }
  std::uint32_t illegal_transitions() const { return illegal_; }

 private:
  static constexpr std::int8_t kIllegal = 2;
  // Index (previous << 2) | current.
  static constexpr std::int8_t kStep[16] = {
      0,  -1, +1, kIllegal,   // from 00
      +1, 0,  kIllegal, -1,   // from 01
      -1, kIllegal, 0,  +1,   // from 10
      kIllegal, +1, -1, 0,    // from 11
  };
  static std::uint8_t state_of(bool a, bool b) { return std::uint8_t((a ? 2u : 0u) | (b ? 1u : 0u)); }

  std::uint8_t state_ = 0;
  std::int32_t count_ = 0;
  std::uint32_t illegal_ = 0;
};

}  // namespace heli::fw
