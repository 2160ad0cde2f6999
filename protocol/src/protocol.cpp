// The serial protocol: COBS framing, CRC-16/CCITT-FALSE, explicit little-endian serialization of
// every message (byte by byte, independent of host endianness and struct layout). Layouts and an
// example frame: protocol/PROTOCOL.md. No heap, no exceptions, no I/O.
#include "heli/protocol/protocol.hpp"

#include <cstring>
#include <initializer_list>

namespace heli::proto {
namespace {

constexpr std::size_t kHeader = 4;  // version, id, seq (u16)
constexpr std::size_t kCrc = 2;
constexpr std::size_t kMaxRaw = kHeader + kMaxPayload + kCrc;

// Payload length of every message id; -1 for unknown ids.
int payload_length(std::uint8_t id) {
  switch (static_cast<MsgId>(id)) {
    case MsgId::arm: return 1;
    case MsgId::disarm: return 0;
    case MsgId::motor_command: return 4 + 2 * 4 + 1 + 2 * kMaxPlan * 4;
    case MsgId::setpoint: return 2 * 4;
    case MsgId::heartbeat: return 0;
    case MsgId::measurement: return 4 + 4 * 4;
    case MsgId::telemetry: return 4 + 8 * 4 + 1 + 1 + 4;
    case MsgId::status: return 3 + 3 * 4;
    case MsgId::fault_report: return 1 + 8 * 4;
    case MsgId::diagnostics: return 5 * 4;
  }
  return -1;
}

bool valid(Mode m) { return static_cast<std::uint8_t>(m) <= static_cast<std::uint8_t>(Mode::motor_test); }
bool valid(BoardState s) {
  return static_cast<std::uint8_t>(s) <= static_cast<std::uint8_t>(BoardState::failsafe);
}
bool valid(Fault f) { return static_cast<std::uint8_t>(f) <= static_cast<std::uint8_t>(Fault::watchdog); }
bool valid_plan_length(std::uint8_t n) { return n <= kMaxPlan; }

std::uint32_t float_bits(float f) {
  static_assert(sizeof(float) == 4, "IEEE-754 binary32 expected");
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);  // the bit pattern, NaN payloads included
  return u;
}
float bits_float(std::uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

class Writer {
 public:
  explicit Writer(std::uint8_t* p) : p_(p) {}
  void u8(std::uint8_t v) { p_[n_++] = v; }
  void u16(std::uint16_t v) {
    u8(static_cast<std::uint8_t>(v));
    u8(static_cast<std::uint8_t>(v >> 8));
  }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) u8(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void f32(float v) { u32(float_bits(v)); }
  std::size_t size() const { return n_; }

 private:
  std::uint8_t* p_;
  std::size_t n_ = 0;
};

class Reader {
 public:
  explicit Reader(const std::uint8_t* p) : p_(p) {}
  std::uint8_t u8() { return p_[n_++]; }
  std::uint16_t u16() {
    const std::uint16_t lo = u8();
    return static_cast<std::uint16_t>(lo | (std::uint16_t(u8()) << 8));
  }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= std::uint32_t(u8()) << (8 * i);
    return v;
  }
  float f32() { return bits_float(u32()); }

 private:
  const std::uint8_t* p_;
  std::size_t n_ = 0;
};

// Serializes the payload of `m` into w; false if an enum field is out of range.
bool write_payload(const Message& m, Writer& w) {
  switch (m.id) {
    case MsgId::arm:
      if (!valid(m.arm.mode)) return false;
      w.u8(static_cast<std::uint8_t>(m.arm.mode));
      return true;
    case MsgId::disarm:
    case MsgId::heartbeat:
      return true;
    case MsgId::motor_command: {
      const MotorCommand& c = m.motor_command;
      if (!valid_plan_length(c.plan_length)) return false;
      w.u32(c.k);
      w.f32(c.vm_pitch);
      w.f32(c.vm_yaw);
      w.u8(c.plan_length);
      for (const float u : c.plan) w.f32(u);
      return true;
    }
    case MsgId::setpoint:
      w.f32(m.setpoint.theta);
      w.f32(m.setpoint.psi);
      return true;
    case MsgId::measurement:
      w.u32(m.measurement.k);
      w.f32(m.measurement.theta);
      w.f32(m.measurement.psi);
      w.f32(m.measurement.vm_pitch);
      w.f32(m.measurement.vm_yaw);
      return true;
    case MsgId::telemetry: {
      const Telemetry& t = m.telemetry;
      w.u32(t.k);
      w.f32(t.theta);
      w.f32(t.psi);
      w.f32(t.theta_dot);
      w.f32(t.psi_dot);
      w.f32(t.vm_pitch);
      w.f32(t.vm_yaw);
      w.f32(t.du_pitch);
      w.f32(t.du_yaw);
      w.u8(t.qp_status);
      w.u8(t.iterations);
      w.u32(t.solve_cycles);
      return true;
    }
    case MsgId::status: {
      const Status& s = m.status;
      if (!valid(s.state) || !valid(s.mode) || !valid(s.fault)) return false;
      w.u8(static_cast<std::uint8_t>(s.state));
      w.u8(static_cast<std::uint8_t>(s.mode));
      w.u8(static_cast<std::uint8_t>(s.fault));
      w.u32(s.frames_ok);
      w.u32(s.frames_bad);
      w.u32(s.sequence_gaps);
      return true;
    }
    case MsgId::fault_report: {
      const FaultReport& f = m.fault_report;
      w.u8(f.exception);
      for (const std::uint32_t v : {f.cfsr, f.hfsr, f.mmfar, f.bfar, f.pc, f.lr, f.xpsr, f.faults}) w.u32(v);
      return true;
    }
    case MsgId::diagnostics: {
      const Diagnostics& d = m.diagnostics;
      for (const std::uint32_t v : {d.encoder_errors, d.tick_overruns, d.rx_dropped, d.tx_dropped, d.plan_samples}) w.u32(v);
      return true;
    }
  }
  return false;
}

// Parses a payload whose length has already been checked against the id; false if an enum field
// or the plan length is out of range (out is then left untouched).
bool read_payload(MsgId id, const std::uint8_t* p, Message& out) {
  Reader r(p);
  switch (id) {
    case MsgId::arm: {
      const Mode mode = static_cast<Mode>(r.u8());
      if (!valid(mode)) return false;
      out.arm.mode = mode;
      return true;
    }
    case MsgId::disarm:
    case MsgId::heartbeat:
      return true;
    case MsgId::motor_command: {
      MotorCommand c;
      c.k = r.u32();
      c.vm_pitch = r.f32();
      c.vm_yaw = r.f32();
      c.plan_length = r.u8();
      if (!valid_plan_length(c.plan_length)) return false;
      for (float& u : c.plan) u = r.f32();
      out.motor_command = c;
      return true;
    }
    case MsgId::setpoint:
      out.setpoint.theta = r.f32();
      out.setpoint.psi = r.f32();
      return true;
    case MsgId::measurement:
      out.measurement.k = r.u32();
      out.measurement.theta = r.f32();
      out.measurement.psi = r.f32();
      out.measurement.vm_pitch = r.f32();
      out.measurement.vm_yaw = r.f32();
      return true;
    case MsgId::telemetry: {
      Telemetry& t = out.telemetry;
      t.k = r.u32();
      t.theta = r.f32();
      t.psi = r.f32();
      t.theta_dot = r.f32();
      t.psi_dot = r.f32();
      t.vm_pitch = r.f32();
      t.vm_yaw = r.f32();
      t.du_pitch = r.f32();
      t.du_yaw = r.f32();
      t.qp_status = r.u8();
      t.iterations = r.u8();
      t.solve_cycles = r.u32();
      return true;
    }
    case MsgId::status: {
      const BoardState state = static_cast<BoardState>(r.u8());
      const Mode mode = static_cast<Mode>(r.u8());
      const Fault fault = static_cast<Fault>(r.u8());
      if (!valid(state) || !valid(mode) || !valid(fault)) return false;
      Status& s = out.status;
      s.state = state;
      s.mode = mode;
      s.fault = fault;
      s.frames_ok = r.u32();
      s.frames_bad = r.u32();
      s.sequence_gaps = r.u32();
      return true;
    }
    case MsgId::fault_report: {
      FaultReport& f = out.fault_report;
      f.exception = r.u8();
      for (std::uint32_t* v : {&f.cfsr, &f.hfsr, &f.mmfar, &f.bfar, &f.pc, &f.lr, &f.xpsr, &f.faults}) *v = r.u32();
      return true;
    }
    case MsgId::diagnostics: {
      Diagnostics& d = out.diagnostics;
      for (std::uint32_t* v : {&d.encoder_errors, &d.tick_overruns, &d.rx_dropped, &d.tx_dropped, &d.plan_samples})
        *v = r.u32();
      return true;
    }
  }
  return false;
}

// COBS-encodes in[0, n) into out (which holds at least n + n / 254 + 1 bytes); returns the length.
std::size_t cobs_encode(const std::uint8_t* in, std::size_t n, std::uint8_t* out) {
  std::size_t code_at = 0, o = 1;
  std::uint8_t code = 1;
  for (std::size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      if (++code == 0xFF) {
        out[code_at] = code;
        code_at = o++;
        code = 1;
      }
    }
  }
  out[code_at] = code;
  return o;
}

// COBS-decodes buf[0, n) in place (the output never overtakes the input); returns the decoded
// length, or -1 if the structure is invalid (a zero byte, or a code running past the end).
long cobs_decode_in_place(std::uint8_t* buf, std::size_t n) {
  std::size_t i = 0, o = 0;
  while (i < n) {
    const std::uint8_t code = buf[i++];
    if (code == 0 || i + (code - 1u) > n) return -1;
    for (std::uint8_t k = 1; k < code; ++k) {
      if (buf[i] == 0) return -1;
      buf[o++] = buf[i++];
    }
    if (code != 0xFF && i < n) buf[o++] = 0;
  }
  return static_cast<long>(o);
}

}  // namespace

std::uint16_t crc16(const std::uint8_t* data, std::size_t length) {
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 0; i < length; ++i) {
    crc = static_cast<std::uint16_t>(crc ^ (std::uint16_t(data[i]) << 8));
    for (int b = 0; b < 8; ++b)
      crc = (crc & 0x8000u) ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021u)
                            : static_cast<std::uint16_t>(crc << 1);
  }
  return crc;
}

std::size_t encode_frame(const Message& message, std::uint8_t* out, std::size_t capacity) {
  const int expected = payload_length(static_cast<std::uint8_t>(message.id));
  if (expected < 0 || out == nullptr) return 0;
  std::uint8_t raw[kMaxRaw];
  Writer w(raw);
  w.u8(kVersion);
  w.u8(static_cast<std::uint8_t>(message.id));
  w.u16(message.seq);
  if (!write_payload(message, w)) return 0;
  const std::uint16_t crc = crc16(raw, w.size());
  w.u16(crc);
  std::uint8_t encoded[kMaxRaw + kMaxRaw / 254 + 1];
  const std::size_t n = cobs_encode(raw, w.size(), encoded);
  if (n + 1 > capacity || n + 1 > kMaxFrame) return 0;
  for (std::size_t i = 0; i < n; ++i) out[i] = encoded[i];
  out[n] = 0x00;
  return n + 1;
}

bool FrameDecoder::push(std::uint8_t byte, Message& out) {
  if (byte != 0x00) {
    if (overflow_) return false;
    if (size_ >= kMaxFrame - 1) {  // the frame cannot fit kMaxFrame with its delimiter
      overflow_ = true;
      size_ = 0;
      return false;
    }
    buffer_[size_++] = byte;
    return false;
  }

  // A delimiter: the frame collected so far is complete.
  const std::size_t size = size_;
  const bool overflow = overflow_;
  size_ = 0;
  overflow_ = false;
  if (overflow || size == 0) {
    ++counters_.framing_errors;
    return false;
  }
  const long n = cobs_decode_in_place(buffer_, size);
  if (n < static_cast<long>(kHeader + kCrc)) {
    ++counters_.framing_errors;
    return false;
  }
  const std::size_t body = static_cast<std::size_t>(n) - kCrc;
  const std::uint16_t received = static_cast<std::uint16_t>(buffer_[body] | (buffer_[body + 1] << 8));
  if (crc16(buffer_, body) != received) {
    ++counters_.crc_errors;
    return false;
  }
  if (buffer_[0] != kVersion) {
    foreign_version_ = buffer_[0];
    ++counters_.version_errors;
    return false;
  }
  const int expected = payload_length(buffer_[1]);
  if (expected < 0) {
    ++counters_.unknown_ids;
    return false;
  }
  if (body - kHeader != static_cast<std::size_t>(expected)) {
    ++counters_.length_errors;
    return false;
  }
  Message m{};
  m.id = static_cast<MsgId>(buffer_[1]);
  m.seq = static_cast<std::uint16_t>(buffer_[2] | (buffer_[3] << 8));
  if (!read_payload(m.id, buffer_ + kHeader, m)) {
    ++counters_.length_errors;  // an enum field or the plan length out of range: the payload does not fit the id
    return false;
  }
  out = m;
  ++counters_.frames_ok;
  return true;
}

}  // namespace heli::proto
