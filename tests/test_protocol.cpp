// The serial protocol of protocol/PROTOCOL.md: round trips of every message, the document's
// example frame byte for byte, streams, garbage, truncation, bit flips, and every rejection path
// of the decoder with the counter it increments.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "frame_support.hpp"
#include "heli/protocol/protocol.hpp"

namespace heli::proto {
namespace {

using test::Bytes;
using test::cobs;
using test::raw_frame;

float from_bits(std::uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}
std::uint32_t bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

Message blank(MsgId id, std::uint16_t seq) {
  Message m;
  std::memset(static_cast<void*>(&m), 0, sizeof m);
  m.id = id;
  m.seq = seq;
  return m;
}

// Field-by-field equality; floats by bit pattern (NaN payloads, signed zeros).
::testing::AssertionResult same(const Message& a, const Message& b) {
  auto fail = [&](const char* what) {
    return ::testing::AssertionFailure() << what << " differs (id 0x" << std::hex
                                         << unsigned(static_cast<std::uint8_t>(a.id)) << ")";
  };
  if (a.id != b.id) return fail("id");
  if (a.seq != b.seq) return fail("seq");
  auto f = [](float x, float y) { return bits(x) == bits(y); };
  switch (a.id) {
    case MsgId::arm:
      if (a.arm.mode != b.arm.mode) return fail("mode");
      break;
    case MsgId::disarm:
    case MsgId::heartbeat:
      break;
    case MsgId::motor_command: {
      const MotorCommand &x = a.motor_command, &y = b.motor_command;
      if (x.k != y.k) return fail("k");
      if (!f(x.vm_pitch, y.vm_pitch)) return fail("vm_pitch");
      if (!f(x.vm_yaw, y.vm_yaw)) return fail("vm_yaw");
      if (x.plan_length != y.plan_length) return fail("plan_length");
      for (int i = 0; i < 2 * kMaxPlan; ++i)
        if (!f(x.plan[i], y.plan[i])) return fail("plan");
      break;
    }
    case MsgId::setpoint:
      if (!f(a.setpoint.theta, b.setpoint.theta)) return fail("theta");
      if (!f(a.setpoint.psi, b.setpoint.psi)) return fail("psi");
      break;
    case MsgId::measurement: {
      const Measurement &x = a.measurement, &y = b.measurement;
      if (x.k != y.k) return fail("k");
      if (!f(x.theta, y.theta) || !f(x.psi, y.psi)) return fail("angles");
      if (!f(x.vm_pitch, y.vm_pitch) || !f(x.vm_yaw, y.vm_yaw)) return fail("motor signals");
      break;
    }
    case MsgId::telemetry: {
      const Telemetry &x = a.telemetry, &y = b.telemetry;
      if (x.k != y.k) return fail("k");
      if (!f(x.theta, y.theta) || !f(x.psi, y.psi) || !f(x.theta_dot, y.theta_dot) ||
          !f(x.psi_dot, y.psi_dot))
        return fail("estimate");
      if (!f(x.vm_pitch, y.vm_pitch) || !f(x.vm_yaw, y.vm_yaw)) return fail("u");
      if (!f(x.du_pitch, y.du_pitch) || !f(x.du_yaw, y.du_yaw)) return fail("du");
      if (x.qp_status != y.qp_status || x.iterations != y.iterations) return fail("qp");
      if (x.solve_cycles != y.solve_cycles) return fail("solve_cycles");
      break;
    }
    case MsgId::status: {
      const Status &x = a.status, &y = b.status;
      if (x.state != y.state || x.mode != y.mode || x.fault != y.fault) return fail("enums");
      if (x.frames_ok != y.frames_ok || x.frames_bad != y.frames_bad ||
          x.sequence_gaps != y.sequence_gaps)
        return fail("counters");
      break;
    }
    case MsgId::fault_report: {
      const FaultReport &x = a.fault_report, &y = b.fault_report;
      if (x.exception != y.exception) return fail("exception");
      if (x.cfsr != y.cfsr || x.hfsr != y.hfsr || x.mmfar != y.mmfar || x.bfar != y.bfar) return fail("status registers");
      if (x.pc != y.pc || x.lr != y.lr || x.xpsr != y.xpsr) return fail("stacked registers");
      if (x.faults != y.faults) return fail("faults");
      break;
    }
    case MsgId::diagnostics: {
      const Diagnostics &x = a.diagnostics, &y = b.diagnostics;
      if (x.encoder_errors != y.encoder_errors || x.tick_overruns != y.tick_overruns || x.rx_dropped != y.rx_dropped ||
          x.tx_dropped != y.tx_dropped || x.plan_samples != y.plan_samples)
        return fail("counters");
      break;
    }
    default:
      return fail("unknown id");
  }
  return ::testing::AssertionSuccess();
}

Bytes encode(const Message& m) {
  std::uint8_t buf[kMaxFrame];
  const std::size_t n = encode_frame(m, buf, sizeof buf);
  EXPECT_GT(n, 0u);
  return Bytes(buf, buf + n);
}

std::vector<Message> decode_all(FrameDecoder& d, const Bytes& bytes) {
  std::vector<Message> out;
  for (std::uint8_t b : bytes) {
    Message m = blank(MsgId::heartbeat, 0);
    if (d.push(b, m)) out.push_back(m);
  }
  return out;
}

std::vector<Message> decode_all(const Bytes& bytes) {
  FrameDecoder d;
  return decode_all(d, bytes);
}

const float kNan = std::numeric_limits<float>::quiet_NaN();
const float kInf = std::numeric_limits<float>::infinity();

// One message of every type, with extreme values in every field.
std::vector<Message> every_message() {
  std::vector<Message> v;
  Message m = blank(MsgId::arm, 0);
  m.arm.mode = Mode::host_control;
  v.push_back(m);
  m = blank(MsgId::arm, 1);
  m.arm.mode = Mode::onboard_mpc;
  v.push_back(m);
  m = blank(MsgId::arm, 2);
  m.arm.mode = Mode::motor_test;
  v.push_back(m);
  v.push_back(blank(MsgId::disarm, 0xFFFF));
  v.push_back(blank(MsgId::heartbeat, 0x8000));
  m = blank(MsgId::motor_command, 7);
  m.motor_command = {0xFFFFFFFFu, std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(), kMaxPlan,
                     {100.f, 0.f, -0.0f, kInf, std::numeric_limits<float>::denorm_min(), 1.f, 2.f, 3.f}};
  v.push_back(m);
  m = blank(MsgId::motor_command, 0);
  m.motor_command = {0, from_bits(0x7FC00001u), from_bits(0x7F800001u), 0, {}};  // quiet / signalling NaN payloads
  v.push_back(m);
  m = blank(MsgId::motor_command, 1);
  m.motor_command = {5, 27.f, 3.f, 1, {from_bits(0xFFC12345u), 28.f, 29.f, 30.f, 0, 0, 0, 0}};  // slots beyond the plan kept
  v.push_back(m);
  m = blank(MsgId::setpoint, 0xFFFE);
  m.setpoint = {std::numeric_limits<float>::denorm_min(), -0.0f};
  v.push_back(m);
  m = blank(MsgId::setpoint, 2);
  m.setpoint = {kInf, -kInf};
  v.push_back(m);
  m = blank(MsgId::measurement, 0x1234);
  m.measurement = {0xFFFFFFFFu, std::numeric_limits<float>::min(), from_bits(0xFFFFFFFFu), 27.16f, -3.57f};
  v.push_back(m);
  m = blank(MsgId::telemetry, 0xABCD);
  m.telemetry = {0x80000001u, 1.0f,  -1.0f,       kNan, from_bits(0xFFC12345u), 100.0f, -100.0f,
                 std::numeric_limits<float>::epsilon(), -0.0f, 0xFF, 0xFF, 0xFFFFFFFFu};
  v.push_back(m);
  m = blank(MsgId::telemetry, 0x0100);
  m.telemetry = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};  // all zeros: the longest COBS expansion
  v.push_back(m);
  const BoardState states[] = {BoardState::disarmed, BoardState::armed, BoardState::running, BoardState::failsafe};
  const Fault faults[] = {Fault::none,   Fault::link_lost,   Fault::nonfinite_state,
                          Fault::solver, Fault::host_disarm, Fault::watchdog};
  std::uint16_t seq = 100;
  for (BoardState s : states)
    for (Fault f : faults) {
      m = blank(MsgId::status, seq++);
      m.status = {s, seq % 2 ? Mode::onboard_mpc : Mode::host_control, f, 0xFFFFFFFFu, seq, 0x01020304u};
      v.push_back(m);
    }
  m = blank(MsgId::fault_report, 0x0400);
  m.fault_report = {3, 0x00000400u, 0x40000000u, 0xE000EDF8u, 0xFFFFFFFFu, 0x00001235u, 0xFFFFFFF9u, 0x61000000u, 1};
  v.push_back(m);
  m = blank(MsgId::fault_report, 0x0401);
  m.fault_report = {0xFF, 0, 0, 0, 0, 0, 0, 0, 0xFFFFFFFFu};  // zeros: the longest COBS expansion
  v.push_back(m);
  m = blank(MsgId::diagnostics, 0x0500);
  m.diagnostics = {0xFFFFFFFFu, 1, 0x01020304u, 0, 0xFFFFFFFEu};
  v.push_back(m);
  return v;
}

TEST(Protocol, CrcCheckValue) {
  const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc16(check, sizeof check), 0x29B1);
  EXPECT_EQ(crc16(check, 0), 0xFFFF);
}

TEST(Protocol, EveryMessageRoundTrips) {
  for (const Message& m : every_message()) {
    const Bytes frame = encode(m);
    ASSERT_LE(frame.size(), kMaxFrame);
    EXPECT_EQ(frame.back(), 0x00);
    for (std::size_t i = 0; i + 1 < frame.size(); ++i) EXPECT_NE(frame[i], 0x00);  // one delimiter
    FrameDecoder d;
    Message out = blank(MsgId::heartbeat, 0);
    for (std::size_t i = 0; i < frame.size(); ++i) {
      const bool done = d.push(frame[i], out);
      ASSERT_EQ(done, i + 1 == frame.size());
    }
    EXPECT_TRUE(same(m, out));
    EXPECT_EQ(d.counters().frames_ok, 1u);
    EXPECT_EQ(d.counters().bad(), 0u);
  }
}

TEST(Protocol, FrameLengthsFollowThePayloadTable) {
  // COBS adds one byte per frame here (< 254 bytes), plus the delimiter: 4 + payload + 2 + 2.
  const struct { MsgId id; std::size_t payload; } table[] = {
      {MsgId::arm, 1},          {MsgId::disarm, 0},       {MsgId::motor_command, 45},
      {MsgId::setpoint, 8},     {MsgId::heartbeat, 0},    {MsgId::measurement, 20},
      {MsgId::telemetry, 42},   {MsgId::status, 15},      {MsgId::fault_report, 33},
      {MsgId::diagnostics, 20}};
  for (const auto& row : table) {
    Message m = blank(row.id, 0x0101);
    if (row.id == MsgId::status) m.status.state = BoardState::running;
    EXPECT_EQ(encode(m).size(), 4 + row.payload + 2 + 2) << unsigned(static_cast<std::uint8_t>(row.id));
    EXPECT_LE(4 + row.payload, 4 + kMaxPayload);
  }
}

TEST(Protocol, PayloadIsLittleEndianInDeclarationOrder) {
  Message m = blank(MsgId::telemetry, 0x0201);
  m.telemetry = {0x04030201u,         from_bits(0x08070605u), from_bits(0x0C0B0A09u),
                 from_bits(0x100F0E0Du), from_bits(0x14131211u), from_bits(0x18171615u),
                 from_bits(0x1C1B1A19u), from_bits(0x201F1E1Du), from_bits(0x24232221u),
                 0x25, 0x26, 0x2A292827u};
  // No zero byte in header | payload | crc, so COBS is a single block: code, then the raw bytes.
  const Bytes frame = encode(m);
  ASSERT_EQ(frame.size(), 4u + 42 + 2 + 2);
  EXPECT_EQ(frame[0], frame.size() - 1);
  EXPECT_EQ(frame[1], kVersion);
  EXPECT_EQ(frame[2], 0x82);
  EXPECT_EQ(frame[3], 0x01);
  EXPECT_EQ(frame[4], 0x02);
  for (int i = 0; i < 42; ++i) EXPECT_EQ(frame[5 + i], 0x01 + i) << "payload byte " << i;
}

TEST(Protocol, FaultReportFollowsItsTableOfProtocolMd) {
  Message m = blank(MsgId::fault_report, 0x0301);
  m.fault_report = {0x01,        0x05040302u, 0x09080706u, 0x0D0C0B0Au, 0x11100F0Eu,
                    0x15141312u, 0x19181716u, 0x1D1C1B1Au, 0x21201F1Eu};
  const Bytes frame = encode(m);
  ASSERT_EQ(frame.size(), 4u + 33 + 2 + 2);
  EXPECT_EQ(frame[2], 0x84);
  for (int i = 0; i < 33; ++i) EXPECT_EQ(frame[5 + i], 0x01 + i) << "payload byte " << i;  // exception at 0, faults at 29
}

TEST(Protocol, MotorCommandFollowsItsTableOfProtocolMd) {
  Message m = blank(MsgId::motor_command, 0x0301);
  m.motor_command = {0x04030201u, from_bits(0x08070605u), from_bits(0x0C0B0A09u), 0x04, {}};
  for (int i = 0; i < 2 * kMaxPlan; ++i) {
    const std::uint32_t b = 0x0E + 4u * std::uint32_t(i);  // payload byte 13 + 4 i holds 0x0E + 4 i
    m.motor_command.plan[i] = from_bits(b | (b + 1) << 8 | (b + 2) << 16 | (b + 3) << 24);
  }
  const Bytes frame = encode(m);
  ASSERT_EQ(frame.size(), 4u + 45 + 2 + 2);
  EXPECT_EQ(frame[2], 0x03);
  for (int i = 0; i < 45; ++i) {  // k at 0, u(k) at 4 and 8, plan_length at 12, u(k+j|k) at 13 + 8 (j - 1)
    const int expected = i == 12 ? 0x04 : i < 12 ? 0x01 + i : 0x0E + (i - 13);
    EXPECT_EQ(frame[5 + i], expected) << "payload byte " << i;
  }
}

// The example frame of protocol/PROTOCOL.md ("Example frame"): keep both in sync.
TEST(Protocol, ExampleFrameOfProtocolMd) {
  const Bytes doc = {0x04, 0x02, 0x03, 0x07, 0x02, 0x2A, 0x01, 0x01, 0x01, 0x01, 0x03, 0xDC, 0x41, 0x01,
                     0x04, 0x60, 0x40, 0x02, 0x01, 0x03, 0xE0, 0x41, 0x01, 0x03, 0x60, 0x40, 0x01, 0x03,
                     0xE4, 0x41, 0x01, 0x03, 0x60, 0x40, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
                     0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x03, 0x0A, 0x9D, 0x00};
  Message m = blank(MsgId::motor_command, 7);
  m.motor_command = {42, 27.5f, 3.5f, 2, {28.0f, 3.5f, 28.5f, 3.5f, 0, 0, 0, 0}};
  EXPECT_EQ(encode(m), doc);
  Bytes raw = {0x02, 0x03, 0x07, 0x00, 0x2A, 0x00, 0x00, 0x00, 0x00, 0x00, 0xDC, 0x41, 0x00, 0x00, 0x60, 0x40, 0x02,
               0x00, 0x00, 0xE0, 0x41, 0x00, 0x00, 0x60, 0x40, 0x00, 0x00, 0xE4, 0x41, 0x00, 0x00, 0x60, 0x40};
  raw.resize(raw.size() + 16, 0x00);  // the two unused plan slots
  EXPECT_EQ(crc16(raw.data(), raw.size()), 0x9D0A);
  const std::vector<Message> got = decode_all(doc);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(same(m, got[0]));
  EXPECT_EQ(got[0].motor_command.plan_length, 2);
  EXPECT_EQ(got[0].motor_command.plan[2], 28.5f);
}

// An old host's command (PROTOCOL.md's version-1 example frame, k = 42, 27.5 %, 3.5 %) is refused
// whole and says which version it was: never read as a command of this layout.
TEST(Protocol, AVersionOneCommandIsRefusedWhole) {
  const Bytes v1 = {0x04, 0x01, 0x03, 0x07, 0x02, 0x2A, 0x01, 0x01, 0x01, 0x01,
                    0x03, 0xDC, 0x41, 0x01, 0x05, 0x60, 0x40, 0x6F, 0x75, 0x00};
  FrameDecoder d;
  EXPECT_EQ(d.foreign_version(), 0);
  EXPECT_TRUE(decode_all(d, v1).empty());
  EXPECT_EQ(d.counters().version_errors, 1u);
  EXPECT_EQ(d.counters().bad(), 1u);
  EXPECT_EQ(d.foreign_version(), 1);
  // The same 12-byte payload under this version's header does not fit the id.
  EXPECT_TRUE(decode_all(d, raw_frame(kVersion, 0x03, 8, Bytes{0x2A, 0, 0, 0, 0, 0, 0xDC, 0x41, 0, 0, 0x60, 0x40})).empty());
  EXPECT_EQ(d.counters().length_errors, 1u);
}

TEST(Protocol, APlanLongerThanAFrameCarriesIsRefused) {
  Bytes payload(45, 0x00);
  FrameDecoder d;
  for (int n = 0; n <= 255; ++n) {
    payload[12] = static_cast<std::uint8_t>(n);
    EXPECT_EQ(decode_all(d, raw_frame(kVersion, 0x03, 0, payload)).size(), n <= kMaxPlan ? 1u : 0u) << n;
  }
  EXPECT_EQ(d.counters().frames_ok, std::uint32_t(kMaxPlan + 1));
  EXPECT_EQ(d.counters().length_errors, std::uint32_t(255 - kMaxPlan));
  EXPECT_EQ(d.counters().bad(), d.counters().length_errors);
  Message m = blank(MsgId::motor_command, 0);
  m.motor_command.plan_length = kMaxPlan + 1;
  std::uint8_t buf[kMaxFrame];
  EXPECT_EQ(encode_frame(m, buf, sizeof buf), 0u);  // nor does the encoder send one
}

TEST(Protocol, ConcatenatedStreamDecodesToTheSameMessages) {
  const std::vector<Message> base = every_message();
  std::vector<Message> sent;
  Bytes stream;
  std::uint16_t seq = 0xFF00;  // wraps around during the stream
  for (int round = 0; round < 40; ++round)
    for (Message m : base) {
      m.seq = seq++;
      sent.push_back(m);
      const Bytes f = encode(m);
      stream.insert(stream.end(), f.begin(), f.end());
    }
  FrameDecoder d;
  const std::vector<Message> got = decode_all(d, stream);
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < got.size(); ++i) ASSERT_TRUE(same(sent[i], got[i])) << "frame " << i;
  EXPECT_EQ(d.counters().frames_ok, sent.size());
  EXPECT_EQ(d.counters().bad(), 0u);
}

TEST(Protocol, GarbageBetweenFramesIsCountedAndEveryFrameAfterItDecodes) {
  std::mt19937 rng(20240611);
  std::uniform_int_distribution<int> byte(0, 255), length(1, 200);
  const std::vector<Message> base = every_message();
  std::vector<Message> sent;
  Bytes stream;
  std::size_t garbage_bytes = 0;
  for (int i = 0; i < 100; ++i) {
    // Garbage, always closed by a delimiter (the sender's frame then starts cleanly; otherwise the
    // garbage and the next frame form one bad frame, see TruncatedFrames...).
    const int n = length(rng);
    for (int k = 0; k < n; ++k) stream.push_back(static_cast<std::uint8_t>(byte(rng)));
    stream.push_back(0x00);
    garbage_bytes += n + 1;
    Message m = base[i % base.size()];
    m.seq = static_cast<std::uint16_t>(i);
    sent.push_back(m);
    const Bytes f = encode(m);
    stream.insert(stream.end(), f.begin(), f.end());
  }
  ASSERT_GT(garbage_bytes, 5000u);
  FrameDecoder d;
  const std::vector<Message> got = decode_all(d, stream);
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_TRUE(same(sent[i], got[i])) << "frame " << i;
  std::size_t delimiters = 0;
  for (std::uint8_t b : stream) delimiters += b == 0;
  EXPECT_EQ(d.counters().frames_ok, sent.size());
  EXPECT_EQ(d.counters().bad(), delimiters - sent.size());  // every garbage chunk counted
  EXPECT_GE(d.counters().bad(), 100u);
  EXPECT_GT(d.counters().framing_errors, 0u);
}

TEST(Protocol, TruncatedFramesNeverYieldAMessageAndTheDecoderResyncs) {
  Message a = blank(MsgId::telemetry, 11);
  a.telemetry = {5, 0.1f, 0.2f, 0.0f, 0.4f, 27.f, 3.f, 0.5f, 0.0f, 0, 3, 1000};
  Message b = blank(MsgId::setpoint, 12);
  b.setpoint = {0.2f, -0.3f};
  Message c = blank(MsgId::motor_command, 13);
  c.motor_command = {6, 30.f, 0.f, 1, {31.f, 0.f}};
  const Bytes fa = encode(a), fb = encode(b), fc = encode(c);
  for (std::size_t len = 0; len < fa.size(); ++len) {
    const Bytes prefix(fa.begin(), fa.begin() + len);
    if (len + 1 < fa.size()) {
      // Truncated, then the link delivers a delimiter (e.g. a sender that restarted): the very
      // next frame decodes. (len + 1 == size would be the complete frame again.)
      Bytes s = prefix;
      s.push_back(0x00);
      s.insert(s.end(), fb.begin(), fb.end());
      FrameDecoder d;
      const std::vector<Message> got = decode_all(d, s);
      ASSERT_EQ(got.size(), 1u) << "prefix " << len;
      EXPECT_TRUE(same(b, got[0]));
      EXPECT_EQ(d.counters().bad(), 1u);
    }
    {
      // Truncated, directly followed by the next frames: the prefix merges with the next frame,
      // which is lost with it (one bad frame); decoding resumes at its delimiter.
      Bytes s = prefix;
      s.insert(s.end(), fb.begin(), fb.end());
      s.insert(s.end(), fc.begin(), fc.end());
      FrameDecoder d;
      const std::vector<Message> got = decode_all(d, s);
      if (len == 0) {
        ASSERT_EQ(got.size(), 2u);
        EXPECT_TRUE(same(b, got[0]));
        EXPECT_TRUE(same(c, got[1]));
      } else {
        ASSERT_EQ(got.size(), 1u) << "prefix " << len;
        EXPECT_TRUE(same(c, got[0]));
        EXPECT_EQ(d.counters().bad(), 1u);
      }
    }
    {
      // A truncated frame alone never completes.
      FrameDecoder d;
      EXPECT_TRUE(decode_all(d, prefix).empty());
      EXPECT_EQ(d.counters().frames_ok + d.counters().bad(), 0u);
    }
  }
}

TEST(Protocol, EverySingleBitFlipIsRejectedOrResynchronises) {
  const Message next = [] {
    Message m = blank(MsgId::heartbeat, 500);
    return m;
  }();
  Message last = blank(MsgId::arm, 501);
  last.arm.mode = Mode::onboard_mpc;
  const Bytes fn = encode(next), fl = encode(last);
  std::size_t flips = 0;
  for (const Message& m : every_message()) {
    const Bytes f = encode(m);
    for (std::size_t i = 0; i < f.size(); ++i)
      for (int bit = 0; bit < 8; ++bit) {
        Bytes s = f;
        s[i] ^= static_cast<std::uint8_t>(1u << bit);
        s.insert(s.end(), fn.begin(), fn.end());
        s.insert(s.end(), fl.begin(), fl.end());
        FrameDecoder d;
        const std::vector<Message> got = decode_all(d, s);
        ++flips;
        if (i + 1 == f.size()) {
          // The delimiter itself: the damaged frame merges with the next one, both are lost, and
          // the decoder resynchronises at the next delimiter.
          ASSERT_EQ(got.size(), 1u) << "flip " << i << ":" << bit;
          EXPECT_TRUE(same(last, got[0]));
          EXPECT_EQ(d.counters().bad(), 1u);
        } else {
          ASSERT_EQ(got.size(), 2u) << "flip " << i << ":" << bit << " id 0x" << std::hex
                                    << unsigned(static_cast<std::uint8_t>(m.id));
          EXPECT_TRUE(same(next, got[0]));
          EXPECT_TRUE(same(last, got[1]));
          EXPECT_GE(d.counters().bad(), 1u);  // 2 if the flip produced a zero (split frame)
          EXPECT_EQ(d.counters().crc_errors + d.counters().framing_errors, d.counters().bad());
        }
      }
  }
  EXPECT_GT(flips, 3000u);
}

TEST(Protocol, OversizeFramesAreDroppedAndCountedAsFraming) {
  Message m = blank(MsgId::setpoint, 3);
  m.setpoint = {1.f, 2.f};
  const Bytes good = encode(m);
  for (std::size_t n : {kMaxFrame, kMaxFrame + 1, 2 * kMaxFrame, std::size_t(1000)}) {
    Bytes s(n, 0x01);  // n non-zero bytes: the frame plus its delimiter is n + 1 > kMaxFrame
    s.push_back(0x00);
    s.insert(s.end(), good.begin(), good.end());
    FrameDecoder d;
    const std::vector<Message> got = decode_all(d, s);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_TRUE(same(m, got[0]));
    EXPECT_EQ(d.counters().framing_errors, 1u) << n;
    EXPECT_EQ(d.counters().bad(), 1u);
  }
  // A valid-looking frame of exactly kMaxFrame bytes (delimiter included) fits the buffer: it
  // reaches the CRC/length checks instead (here: a payload too long for any id).
  const Bytes big = raw_frame(kVersion, 0x03, 0, Bytes(kMaxFrame - 8, 0x11));
  ASSERT_EQ(big.size(), kMaxFrame);
  FrameDecoder d;
  EXPECT_TRUE(decode_all(d, big).empty());
  EXPECT_EQ(d.counters().length_errors, 1u);
  EXPECT_EQ(d.counters().framing_errors, 0u);
}

TEST(Protocol, EmptyAndMalformedFramesAreFramingErrors) {
  FrameDecoder d;
  EXPECT_TRUE(decode_all(d, {0x00, 0x00}).empty());  // two empty frames
  EXPECT_EQ(d.counters().framing_errors, 2u);
  EXPECT_TRUE(decode_all(d, {0x05, 0x01, 0x02, 0x00}).empty());  // code runs past the end
  EXPECT_EQ(d.counters().framing_errors, 3u);
  EXPECT_TRUE(decode_all(d, cobs({0x01, 0x05, 0x00, 0x00, 0xAA})).empty());  // shorter than header + crc
  EXPECT_EQ(d.counters().framing_errors, 4u);
  EXPECT_EQ(d.counters().bad(), 4u);
}

TEST(Protocol, CorruptCrcIsACrcError) {
  FrameDecoder d;
  EXPECT_TRUE(decode_all(d, raw_frame(kVersion, 0x05, 1, {}, 0x0001)).empty());
  EXPECT_TRUE(decode_all(d, raw_frame(kVersion, 0x05, 1, {}, 0x8000)).empty());
  EXPECT_EQ(d.counters().crc_errors, 2u);
  EXPECT_EQ(d.counters().bad(), 2u);
  EXPECT_EQ(decode_all(d, raw_frame(kVersion, 0x05, 1, {})).size(), 1u);  // the control case
}

TEST(Protocol, WrongVersionIsAVersionError) {
  FrameDecoder d;
  for (std::uint8_t v : {0, 1, 3, 0xFF}) {
    EXPECT_TRUE(decode_all(d, raw_frame(v, 0x05, 1, {})).empty());
    EXPECT_EQ(d.foreign_version(), v);
  }
  EXPECT_EQ(d.counters().version_errors, 4u);
  EXPECT_EQ(d.counters().bad(), 4u);
}

TEST(Protocol, UnknownIdsAreCounted) {
  FrameDecoder d;
  int unknown = 0;
  for (int id = 0; id < 256; ++id) {
    const bool known = (id >= 0x01 && id <= 0x05) || (id >= 0x81 && id <= 0x85);
    if (known) continue;
    EXPECT_TRUE(decode_all(d, raw_frame(kVersion, static_cast<std::uint8_t>(id), 0, {})).empty());
    ++unknown;
  }
  EXPECT_EQ(d.counters().unknown_ids, std::uint32_t(unknown));
  EXPECT_EQ(d.counters().bad(), std::uint32_t(unknown));
  Message m = blank(static_cast<MsgId>(0x42), 0);
  std::uint8_t buf[kMaxFrame];
  EXPECT_EQ(encode_frame(m, buf, sizeof buf), 0u);
}

TEST(Protocol, WrongPayloadLengthIsALengthError) {
  const struct { std::uint8_t id; std::size_t length; } table[] = {
      {0x01, 1}, {0x02, 0}, {0x03, 45}, {0x04, 8}, {0x05, 0}, {0x81, 20}, {0x82, 42}, {0x83, 15}, {0x84, 33}, {0x85, 20}};
  for (const auto& row : table) {
    FrameDecoder d;
    int wrong = 0;
    for (std::size_t n = 0; n <= kMaxPayload; ++n) {
      const Bytes f = raw_frame(kVersion, row.id, 9, Bytes(n, 0x00));  // zeros: valid enum values
      const std::vector<Message> got = decode_all(d, f);
      if (n == row.length) {
        EXPECT_EQ(got.size(), 1u) << unsigned(row.id);
      } else {
        EXPECT_TRUE(got.empty()) << unsigned(row.id) << " length " << n;
        ++wrong;
      }
    }
    EXPECT_EQ(d.counters().length_errors, std::uint32_t(wrong));
    EXPECT_EQ(d.counters().bad(), std::uint32_t(wrong));
  }
}

TEST(Protocol, OutOfRangeEnumsAreRejected) {
  FrameDecoder d;
  EXPECT_EQ(decode_all(d, raw_frame(kVersion, 0x01, 0, {1})).size(), 1u);      // onboard_mpc
  EXPECT_EQ(decode_all(d, raw_frame(kVersion, 0x01, 0, {2})).size(), 1u);      // motor_test
  EXPECT_TRUE(decode_all(d, raw_frame(kVersion, 0x01, 0, {3})).empty());       // mode 3
  EXPECT_TRUE(decode_all(d, raw_frame(kVersion, 0x01, 0, {0xFF})).empty());
  Bytes status(15, 0x00);
  status[0] = 3, status[1] = 2, status[2] = 5;  // failsafe, motor_test, watchdog: the maxima
  EXPECT_EQ(decode_all(d, raw_frame(kVersion, 0x83, 0, status)).size(), 1u);
  for (int field = 0; field < 3; ++field) {
    Bytes bad = status;
    bad[field] = static_cast<std::uint8_t>(bad[field] + 1);
    EXPECT_TRUE(decode_all(d, raw_frame(kVersion, 0x83, 0, bad)).empty()) << field;
  }
  EXPECT_EQ(d.counters().length_errors, 5u);
  EXPECT_EQ(d.counters().bad(), 5u);
  EXPECT_EQ(d.counters().frames_ok, 3u);

  // The encoder refuses to put them on the wire.
  std::uint8_t buf[kMaxFrame];
  Message m = blank(MsgId::arm, 0);
  m.arm.mode = static_cast<Mode>(3);
  EXPECT_EQ(encode_frame(m, buf, sizeof buf), 0u);
  m = blank(MsgId::status, 0);
  m.status.fault = static_cast<Fault>(6);
  EXPECT_EQ(encode_frame(m, buf, sizeof buf), 0u);
  m.status.fault = Fault::none;
  m.status.state = static_cast<BoardState>(4);
  EXPECT_EQ(encode_frame(m, buf, sizeof buf), 0u);
}

TEST(Protocol, EncodeReturnsZeroWhenTheCapacityIsTooSmall) {
  for (const Message& m : every_message()) {
    const Bytes frame = encode(m);
    std::uint8_t buf[kMaxFrame + 8];
    for (std::size_t cap = 0; cap < frame.size(); ++cap) {
      std::memset(buf, 0xEE, sizeof buf);
      EXPECT_EQ(encode_frame(m, buf, cap), 0u) << cap;
      for (std::size_t i = cap; i < sizeof buf; ++i) ASSERT_EQ(buf[i], 0xEE) << "wrote past capacity";
    }
    EXPECT_EQ(encode_frame(m, buf, frame.size()), frame.size());
    EXPECT_EQ(Bytes(buf, buf + frame.size()), frame);
  }
}

TEST(Protocol, DecoderLeavesOutUntouchedOnRejectedFrames) {
  FrameDecoder d;
  Message out = blank(MsgId::setpoint, 77);
  out.setpoint = {1.f, 2.f};
  const Message before = out;
  for (std::uint8_t b : raw_frame(kVersion, 0x01, 0, {9})) EXPECT_FALSE(d.push(b, out));
  EXPECT_TRUE(same(before, out));
}

TEST(SequenceTracker, CountsGapsIncludingWrapAround) {
  SequenceTracker t;
  t.observe(10);  // the first one is never a gap
  EXPECT_EQ(t.gaps(), 0u);
  t.observe(11);
  t.observe(12);
  EXPECT_EQ(t.gaps(), 0u);
  t.observe(15);  // 13, 14 missing
  EXPECT_EQ(t.gaps(), 2u);
  SequenceTracker w;
  w.observe(0xFFFE);
  w.observe(0xFFFF);
  w.observe(0x0000);  // wraps without a gap
  EXPECT_EQ(w.gaps(), 0u);
  w.observe(0x0002);  // 0x0001 missing
  EXPECT_EQ(w.gaps(), 1u);
  SequenceTracker x;
  x.observe(0xFFFD);
  x.observe(0x0001);  // 0xFFFE, 0xFFFF, 0x0000 missing across the wrap
  EXPECT_EQ(x.gaps(), 3u);
  SequenceTracker first;
  first.observe(5000);  // starting anywhere is not a gap
  EXPECT_EQ(first.gaps(), 0u);
}

TEST(SequenceTracker, DuplicatesAndBackwardJumpsResynchroniseWithoutGaps) {
  SequenceTracker t;
  t.observe(100);
  t.observe(100);  // duplicate
  EXPECT_EQ(t.gaps(), 0u);
  t.observe(101);
  EXPECT_EQ(t.gaps(), 0u);
  t.observe(0);  // the sender restarted
  EXPECT_EQ(t.gaps(), 0u);
  t.observe(1);
  t.observe(3);
  EXPECT_EQ(t.gaps(), 1u);
  t.observe(2);  // reordered / late: not counted again
  t.observe(3);
  EXPECT_EQ(t.gaps(), 1u);
  SequenceTracker big;
  big.observe(0);
  big.observe(0x8000);  // the largest forward jump: 0x7FFF missing
  EXPECT_EQ(big.gaps(), 0x7FFFu);
}

}  // namespace
}  // namespace heli::proto
