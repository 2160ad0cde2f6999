// The serial protocol between the host (gateway) and the board (K64F firmware, virtual board,
// QEMU image). Shared by both sides: no heap, no exceptions, no I/O. Byte layouts, framing and an
// example frame are in protocol/PROTOCOL.md.
//
// A frame on the wire is COBS(header | payload | crc16) followed by one 0x00 delimiter:
//   header = version (u8, kVersion) | message id (u8) | sequence number (u16 LE)
//   crc16  = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of header | payload, LE
// Multi-byte fields are little-endian; reals are IEEE-754 binary32.
#pragma once

#include <cstddef>
#include <cstdint>

namespace heli::proto {

// Version 2: MotorCommand carries the MPC's plan (version 1 had the current input only). A frame
// of another version is refused whole (FrameDecoder::Counters::version_errors), never read as a
// command of this one.
constexpr std::uint8_t kVersion = 2;
constexpr std::size_t kMaxPayload = 48;
// Planned inputs u(k+1|k) .. u(k+kMaxPlan|k) a MotorCommand carries: m - 1 for the paper's control
// horizon m = 5, and as many as fit kMaxPayload.
constexpr int kMaxPlan = 4;
constexpr std::size_t kMaxFrame = 64;  // encoded, delimiter included

enum class MsgId : std::uint8_t {
  // host -> board
  arm = 0x01,            // Arm: leave disarmed, in the given mode
  disarm = 0x02,         // motors off, back to disarmed
  motor_command = 0x03,  // MotorCommand: host-control mode
  setpoint = 0x04,       // SetPoint: on-board MPC mode
  heartbeat = 0x05,      // keeps the link alive when nothing else is sent
  // board -> host
  measurement = 0x81,    // Measurement: every sample
  telemetry = 0x82,      // Telemetry: every sample in on-board MPC mode
  status = 0x83,         // Status: on every state change and once a second
  fault_report = 0x84,   // FaultReport: the fault that last reset the board, after every Status
  diagnostics = 0x85,    // Diagnostics: the board's error counters, after every Status
};

// motor_test: the bring-up of heli board check. Host commands as in host_control, but the motors
// start from 0 % (not the trim) and the board holds each one at or below its motor-test limit.
enum class Mode : std::uint8_t { host_control = 0, onboard_mpc = 1, motor_test = 2 };
enum class BoardState : std::uint8_t { disarmed = 0, armed = 1, running = 2, failsafe = 3 };
enum class Fault : std::uint8_t {
  none = 0,
  link_lost = 1,        // no frame from the host within the link timeout
  nonfinite_state = 2,  // the estimate or a command was not finite
  solver = 3,           // the on-board QP was not optimal and u(k-1) could not be held safely
  host_disarm = 4,      // the host asked for it
  watchdog = 5,         // the board reset from its watchdog
};

// Names for logs ("board state failsafe (fault link lost)").
constexpr const char* to_string(BoardState s) {
  constexpr const char* names[] = {"disarmed", "armed", "running", "failsafe"};
  return unsigned(s) < 4 ? names[unsigned(s)] : "unknown";
}
constexpr const char* to_string(Fault f) {
  constexpr const char* names[] = {"none", "link lost", "not finite", "solver", "host disarm", "watchdog"};
  return unsigned(f) < 6 ? names[unsigned(f)] : "unknown";
}

struct Arm {
  Mode mode;
};
// u(k) and, for packetized predictive control, the rest of the MPC's plan: the board flies
// plan[j - 1] = u(k+j|k) at a sample whose command is missing (firmware.hpp).
struct MotorCommand {
  std::uint32_t k;
  float vm_pitch, vm_yaw;      // %, u(k)
  std::uint8_t plan_length;    // 0..kMaxPlan planned inputs that follow u(k)
  float plan[2 * kMaxPlan];    // %, pitch then yaw of u(k+1|k), u(k+2|k), ...; unused ones 0
};
struct SetPoint {
  float theta, psi;  // rad
};
struct Measurement {
  std::uint32_t k;
  float theta, psi;         // rad, from the encoders
  float vm_pitch, vm_yaw;   // %, applied over the sample that ended here
};
struct Telemetry {
  std::uint32_t k;
  float theta, psi, theta_dot, psi_dot;  // the board's estimate
  float vm_pitch, vm_yaw;                // %, u(k)
  float du_pitch, du_yaw;                // %
  std::uint8_t qp_status;                // heli::QpStatus
  std::uint8_t iterations;
  std::uint32_t solve_cycles;            // CPU cycles of the MPC step
};
struct Status {
  BoardState state;
  Mode mode;
  Fault fault;
  std::uint32_t frames_ok, frames_bad, sequence_gaps;  // what the board received
};

// What a fault handler recorded before it reset the board (Cortex-M exception number and the
// System Control Block's fault registers, ARMv7-M ARM B3.2): kept in RAM that survives the reset.
struct FaultReport {
  std::uint8_t exception;          // 2 NMI, 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault, 16+n IRQ n
  std::uint32_t cfsr, hfsr;        // Configurable / HardFault Status Registers
  std::uint32_t mmfar, bfar;       // MemManage / BusFault Address Registers
  std::uint32_t pc, lr, xpsr;      // stacked by the exception entry; 0 if the stack was unusable
  std::uint32_t faults;            // faults since power-on (this one included)
};

// Counters since boot of what a board can lose without failing: they tell wiring and load problems
// apart during bring-up (heli board check) and flights.
struct Diagnostics {
  std::uint32_t encoder_errors;  // illegal transitions of the software quadrature decoder (pitch)
  std::uint32_t tick_overruns;   // control ticks that started late because a step took longer than Ts
  std::uint32_t rx_dropped;      // received bytes lost to a full receive buffer
  std::uint32_t tx_dropped;      // frames not sent because the transmit buffer was full
  std::uint32_t plan_samples;    // samples flown on a command's plan because their own command was missing
};

struct Message {
  MsgId id;
  std::uint16_t seq;
  union {
    Arm arm;
    MotorCommand motor_command;
    SetPoint setpoint;
    Measurement measurement;
    Telemetry telemetry;
    Status status;
    FaultReport fault_report;
    Diagnostics diagnostics;
  };
};

// Encodes a complete frame (delimiter included) into out; returns its length, or 0 if `capacity`
// is too small, the message id is unknown or an enum field (mode, state, fault) or the plan
// length is out of range (such a frame would be dropped by the receiver anyway).
std::size_t encode_frame(const Message& message, std::uint8_t* out, std::size_t capacity);

std::uint16_t crc16(const std::uint8_t* data, std::size_t length);

// Turns a byte stream into messages. Survives any input: garbage, truncated frames and bit flips
// are counted and dropped, and decoding resynchronises at the next delimiter. Never reads or
// writes outside its fixed buffer.
class FrameDecoder {
 public:
  // Feeds one byte; true when it completed a valid frame, which is then in `out`.
  bool push(std::uint8_t byte, Message& out);

  struct Counters {
    std::uint32_t frames_ok = 0;
    std::uint32_t crc_errors = 0;      // checksum mismatch
    std::uint32_t framing_errors = 0;  // invalid COBS, oversize or empty frame
    std::uint32_t version_errors = 0;  // another protocol version
    std::uint32_t unknown_ids = 0;
    std::uint32_t length_errors = 0;   // payload does not fit the message id: wrong length, or
                                       // an enum field (mode, state, fault) or the plan length
                                       // out of range
    std::uint32_t bad() const { return crc_errors + framing_errors + version_errors + unknown_ids + length_errors; }
  };
  const Counters& counters() const { return counters_; }
  // The version byte of the last frame refused as another version (0: none yet), for saying
  // which side needs the update.
  std::uint8_t foreign_version() const { return foreign_version_; }

 private:
  std::uint8_t buffer_[kMaxFrame] = {};
  std::size_t size_ = 0;
  bool overflow_ = false;
  Counters counters_;
  std::uint8_t foreign_version_ = 0;
};

// Counts missing sequence numbers (wrap-around at 2^16 included). A step forward by d counts d - 1
// gaps; a repeated or backward sequence number (a duplicate, or the sender restarted) is not a gap:
// the tracker resynchronises on it. "Backward" means more than 2^15 ahead modulo 2^16.
class SequenceTracker {
 public:
  void observe(std::uint16_t seq) {
    if (started_) {
      const std::uint16_t missing = std::uint16_t(seq - last_ - 1);
      if (missing < 0x8000u) gaps_ += missing;
    }
    last_ = seq;
    started_ = true;
  }
  std::uint32_t gaps() const { return gaps_; }

 private:
  std::uint16_t last_ = 0;
  bool started_ = false;
  std::uint32_t gaps_ = 0;
};

}  // namespace heli::proto
