// libFuzzer target: any byte stream through a FrameDecoder. Checks, besides the sanitizers:
//  - every delimiter is accounted for exactly once (frames_ok + bad() == number of 0x00 bytes);
//  - every decoded message re-encodes, and the re-encoded frame is byte-identical to the bytes it
//    was decoded from (COBS of frames this short is canonical) and decodes back to an identical
//    message (floats compared by bit pattern).
// Build: clang++-14 -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -Iprotocol/include
//        protocol/fuzz/fuzz_decoder.cpp protocol/src/protocol.cpp -o fuzz_decoder
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "heli/protocol/protocol.hpp"

namespace {

using namespace heli::proto;

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool same(const Message& a, const Message& b) {
  if (a.id != b.id || a.seq != b.seq) return false;
  switch (a.id) {
    case MsgId::arm: return a.arm.mode == b.arm.mode;
    case MsgId::disarm:
    case MsgId::heartbeat: return true;
    case MsgId::motor_command: {
      const MotorCommand &x = a.motor_command, &y = b.motor_command;
      if (x.k != y.k || !same_bits(x.vm_pitch, y.vm_pitch) || !same_bits(x.vm_yaw, y.vm_yaw) ||
          x.plan_length != y.plan_length)
        return false;
      for (int i = 0; i < 2 * kMaxPlan; ++i)
        if (!same_bits(x.plan[i], y.plan[i])) return false;
      return true;
    }
    case MsgId::setpoint:
      return same_bits(a.setpoint.theta, b.setpoint.theta) && same_bits(a.setpoint.psi, b.setpoint.psi);
    case MsgId::measurement: {
      const Measurement &x = a.measurement, &y = b.measurement;
      return x.k == y.k && same_bits(x.theta, y.theta) && same_bits(x.psi, y.psi) &&
             same_bits(x.vm_pitch, y.vm_pitch) && same_bits(x.vm_yaw, y.vm_yaw);
    }
    case MsgId::telemetry: {
      const Telemetry &x = a.telemetry, &y = b.telemetry;
      return x.k == y.k && same_bits(x.theta, y.theta) && same_bits(x.psi, y.psi) &&
             same_bits(x.theta_dot, y.theta_dot) && same_bits(x.psi_dot, y.psi_dot) &&
             same_bits(x.vm_pitch, y.vm_pitch) && same_bits(x.vm_yaw, y.vm_yaw) &&
             same_bits(x.du_pitch, y.du_pitch) && same_bits(x.du_yaw, y.du_yaw) &&
             x.qp_status == y.qp_status && x.iterations == y.iterations &&
             x.solve_cycles == y.solve_cycles;
    }
    case MsgId::status: {
      const Status &x = a.status, &y = b.status;
      return x.state == y.state && x.mode == y.mode && x.fault == y.fault &&
             x.frames_ok == y.frames_ok && x.frames_bad == y.frames_bad &&
             x.sequence_gaps == y.sequence_gaps;
    }
    case MsgId::fault_report: {
      const FaultReport &x = a.fault_report, &y = b.fault_report;
      return x.exception == y.exception && x.cfsr == y.cfsr && x.hfsr == y.hfsr && x.mmfar == y.mmfar &&
             x.bfar == y.bfar && x.pc == y.pc && x.lr == y.lr && x.xpsr == y.xpsr && x.faults == y.faults;
    }
    case MsgId::diagnostics: {
      const Diagnostics &x = a.diagnostics, &y = b.diagnostics;
      return x.encoder_errors == y.encoder_errors && x.tick_overruns == y.tick_overruns && x.rx_dropped == y.rx_dropped &&
             x.tx_dropped == y.tx_dropped && x.plan_samples == y.plan_samples;
    }
  }
  return false;
}

void check_reencodes(const Message& m, const std::uint8_t* original, std::size_t original_size) {
  std::uint8_t frame[kMaxFrame];
  const std::size_t n = encode_frame(m, frame, sizeof frame);
  if (n == 0 || n > kMaxFrame) __builtin_trap();
  if (n != original_size || std::memcmp(frame, original, n) != 0) __builtin_trap();
  FrameDecoder decoder;
  Message back{};
  for (std::size_t i = 0; i < n; ++i) {
    const bool done = decoder.push(frame[i], back);
    if (done != (i + 1 == n)) __builtin_trap();
  }
  if (!same(m, back) || decoder.counters().frames_ok != 1 || decoder.counters().bad() != 0)
    __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FrameDecoder decoder;
  std::size_t delimiters = 0, frame_start = 0;
  for (std::size_t i = 0; i < size; ++i) {
    Message m;
    std::memset(static_cast<void*>(&m), 0, sizeof m);
    if (decoder.push(data[i], m)) check_reencodes(m, data + frame_start, i + 1 - frame_start);
    if (data[i] == 0x00) {
      ++delimiters;
      frame_start = i + 1;
    }
  }
  const FrameDecoder::Counters& c = decoder.counters();
  if (std::size_t(c.frames_ok) + c.bad() != delimiters) __builtin_trap();
  return 0;
}
