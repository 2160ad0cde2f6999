// The portable firmware core on a scripted board: its state machine, the link timeout, the
// clamp and rate limit on every motor output, the plan flown while commands are missing, the
// on-board MPC's telemetry, and garbage, corrupted and forged frames on the UART.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "frame_support.hpp"
#include "heli/firmware/fault_record.hpp"
#include "heli/firmware/firmware.hpp"

namespace heli::fw {
namespace {

class ScriptedBoard : public Board {
 public:
  void read_encoders(std::int32_t& pitch, std::int32_t& yaw) override {
    pitch = pitch_counts;
    yaw = yaw_counts;
  }
  void set_motors(float pitch, float yaw) override {
    motors[0] = pitch;
    motors[1] = yaw;
  }
  std::size_t uart_read(std::uint8_t* data, std::size_t capacity) override {
    std::size_t n = 0;
    while (n < capacity && !rx.empty()) {
      data[n++] = rx.front();
      rx.erase(rx.begin());
    }
    return n;
  }
  std::size_t uart_write(const std::uint8_t* data, std::size_t length) override {
    if (refuse_writes) return 0;  // a full transmit buffer
    tx.insert(tx.end(), data, data + length);
    proto::Message m;
    for (std::size_t i = 0; i < length; ++i)
      if (tap.push(data[i], m) && m.id == proto::MsgId::measurement) last_measured_k = m.measurement.k;
    return length;
  }
  Counters counters() override { return board_counters; }
  std::uint32_t cycles() override { return clock += 1000; }
  std::uint32_t cycles_per_second() override { return 120000000; }
  void kick_watchdog() override { ++kicks; }

  void send(proto::Message m) {
    m.seq = seq++;
    std::uint8_t frame[proto::kMaxFrame];
    const std::size_t n = proto::encode_frame(m, frame, sizeof frame);
    rx.insert(rx.end(), frame, frame + n);
  }
  void arm(proto::Mode mode) {
    proto::Message m;
    m.id = proto::MsgId::arm;
    m.arm.mode = mode;
    send(m);
  }
  void simple(proto::MsgId id) {
    proto::Message m;
    m.id = id;
    send(m);
  }
  // A host command answers the board's latest measurement, as the gateway's do. Unless given
  // one, its plan holds u(k) (a host MPC at rest plans no move).
  void command(float pitch, float yaw) { command_for(last_measured_k, pitch, yaw); }
  void command_for(std::uint32_t k, float pitch, float yaw) {
    std::vector<float> hold;
    for (int j = 0; j < proto::kMaxPlan; ++j) hold.insert(hold.end(), {pitch, yaw});
    planned_command(k, pitch, yaw, hold);
  }
  // plan: pitch then yaw of u(k+1|k), u(k+2|k), ...
  void planned_command(std::uint32_t k, float pitch, float yaw, const std::vector<float>& plan) {
    send(planned(k, pitch, yaw, plan));
  }
  static proto::Message planned(std::uint32_t k, float pitch, float yaw, const std::vector<float>& plan) {
    proto::Message m;
    m.id = proto::MsgId::motor_command;
    m.seq = 0;
    m.motor_command = {k, pitch, yaw, std::uint8_t(plan.size() / 2), {}};
    std::copy(plan.begin(), plan.end(), m.motor_command.plan);
    return m;
  }
  // Every message the board sent since the last call.
  std::vector<proto::Message> sent() {
    std::vector<proto::Message> out;
    proto::Message m;
    for (std::uint8_t b : tx)
      if (decoder.push(b, m)) out.push_back(m);
    tx.clear();
    return out;
  }

  std::int32_t pitch_counts = 0, yaw_counts = 0;
  float motors[2] = {-1, -1};
  std::vector<std::uint8_t> rx, tx;
  std::uint16_t seq = 0;
  std::uint32_t clock = 0;
  int kicks = 0;
  bool refuse_writes = false;
  Counters board_counters;
  proto::FrameDecoder decoder;
  proto::FrameDecoder tap;  // what the board wrote, for the k of its latest measurement
  std::uint32_t last_measured_k = 0;
};

class FirmwareCore : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(firmware.configure(FirmwareConfig{})); }
  // Arms host control and flies the first command, u = (30, 4) % with `plan`, at its own sample.
  void fly_first_command(const std::vector<float>& plan) {
    board.arm(proto::Mode::host_control);
    firmware.step(board);
    board.planned_command(board.last_measured_k, 30, 4, plan);
    firmware.step(board);
  }
  void expect_link_lost_with_motors_off() {
    EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
    EXPECT_EQ(firmware.fault(), proto::Fault::link_lost);
    EXPECT_EQ(board.motors[0], 0.0f);
    EXPECT_EQ(board.motors[1], 0.0f);
  }
  Firmware firmware;
  ScriptedBoard board;
};

TEST_F(FirmwareCore, DisarmedKeepsTheMotorsOffAndStreamsMeasurements) {
  for (int i = 0; i < 5; ++i) firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::disarmed);
  EXPECT_EQ(board.motors[0], 0.0f);
  EXPECT_EQ(board.motors[1], 0.0f);
  EXPECT_EQ(board.kicks, 5);
  int measurements = 0;
  for (const auto& m : board.sent()) measurements += m.id == proto::MsgId::measurement;
  EXPECT_EQ(measurements, 5);
}

TEST_F(FirmwareCore, HostCommandsAreRateLimitedAndClamped) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  const float trim_pitch = board.motors[0];
  EXPECT_NEAR(trim_pitch, 27.16f, 0.01f);
  board.command(90, -20);  // far above the rate limit, and below 0 %
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], trim_pitch + 5, 1e-4);
  for (int i = 0; i < 30; ++i) {
    const float before[2] = {board.motors[0], board.motors[1]};
    board.command(150, -20);
    firmware.step(board);
    EXPECT_LE(std::abs(board.motors[0] - before[0]), 5 + 1e-4);
    EXPECT_LE(std::abs(board.motors[1] - before[1]), 5 + 1e-4);
    EXPECT_LE(board.motors[0], 100.0f);
    EXPECT_GE(board.motors[1], 0.0f);
  }
  EXPECT_EQ(board.motors[0], 100.0f);
  EXPECT_EQ(board.motors[1], 0.0f);
}

TEST_F(FirmwareCore, MotorTestStartsAtZeroAndHoldsEachMotorAtItsLimit) {
  board.arm(proto::Mode::motor_test);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  EXPECT_EQ(firmware.mode(), proto::Mode::motor_test);
  EXPECT_EQ(board.motors[0], 0.0f);  // not the trim (27 %)
  EXPECT_EQ(board.motors[1], 0.0f);
  float highest = 0;
  for (int i = 0; i < 20; ++i) {
    const float before = board.motors[0];
    board.command(90, 0);  // the host asks for far more than a motor test allows
    firmware.step(board);
    EXPECT_LE(board.motors[0] - before, 5 + 1e-4);
    EXPECT_LE(board.motors[0], 15.0f);
    EXPECT_EQ(board.motors[1], 0.0f);
    highest = std::max(highest, board.motors[0]);
  }
  EXPECT_EQ(highest, 15.0f);
  for (int tick = 1; tick <= 4; ++tick) firmware.step(board);  // commands stop: the link times out
  EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
  EXPECT_EQ(board.motors[0], 0.0f);
}

TEST_F(FirmwareCore, StaleAndFutureCommandsAreRefusedAndDoNotKeepTheLinkAlive) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  const std::uint32_t answered = board.last_measured_k;
  board.command(30, 4);
  firmware.step(board);
  const float applied = board.motors[0];
  // A flood of commands with forged k: far in the future, long past, and repeating the one in
  // force. None moves the motors, and none holds off the link timeout.
  for (int tick = 1; tick <= 4; ++tick) {
    board.command_for(board.last_measured_k + 1000000, 90, 90);
    board.command_for(2000000000u, 90, 90);
    board.command_for(answered, 90, 90);
    firmware.step(board);
    EXPECT_EQ(board.motors[0], tick < 4 ? applied : 0.0f) << "tick " << tick;
  }
  EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
  EXPECT_EQ(firmware.fault(), proto::Fault::link_lost);
  EXPECT_EQ(firmware.commands_refused(), 12u);
}

TEST_F(FirmwareCore, LinkLossInHostControlEndsInFailsafeAfterExactlyTheTimeout) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  board.command(30, 4);
  firmware.step(board);  // the last command arrives at this tick
  for (int tick = 1; tick <= 3; ++tick) {
    board.simple(proto::MsgId::heartbeat);  // heartbeats do not stand in for commands
    firmware.step(board);
    EXPECT_EQ(firmware.state(), proto::BoardState::running) << "tick " << tick;
  }
  firmware.step(board);  // 4 ticks = 200 ms without a command
  expect_link_lost_with_motors_off();
  // Failsafe is latched: commands and arming do nothing until a disarm.
  board.command(30, 4);
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
  EXPECT_EQ(board.motors[0], 0.0f);
  board.simple(proto::MsgId::disarm);
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
}

TEST_F(FirmwareCore, ANonFiniteCommandIsAFault) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  board.command(NAN, 3);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
  EXPECT_EQ(firmware.fault(), proto::Fault::nonfinite_state);
  EXPECT_EQ(board.motors[0], 0.0f);
}

// Packetized predictive control: a tick whose command is missing flies the newest command's plan
// input for that sample, and counts it; once the plan has no input left for a tick the board fails
// safe, here 150 ms after the last command, before the 200 ms link timeout.
TEST_F(FirmwareCore, AMissingCommandFliesThePlanInputOfItsSampleUntilThePlanIsUsedUp) {
  fly_first_command({31, 5, 33, 6});
  EXPECT_NEAR(board.motors[0], 30.0f, 1e-4);
  EXPECT_NEAR(board.motors[1], 4.0f, 1e-4);
  firmware.step(board);  // the next command is missing: u(k+1|k)
  EXPECT_NEAR(board.motors[0], 31.0f, 1e-4);
  EXPECT_NEAR(board.motors[1], 5.0f, 1e-4);
  firmware.step(board);  // and the next: u(k+2|k)
  EXPECT_NEAR(board.motors[0], 33.0f, 1e-4);
  EXPECT_NEAR(board.motors[1], 6.0f, 1e-4);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  EXPECT_EQ(firmware.plan_samples(), 2u);
  board.sent();
  firmware.step(board);  // no input left for this sample
  expect_link_lost_with_motors_off();
  EXPECT_EQ(firmware.plan_samples(), 2u);
  int diagnostics = 0;
  for (const auto& m : board.sent()) {  // the failsafe's Status, then the counters
    if (m.id != proto::MsgId::diagnostics) continue;
    ++diagnostics;
    EXPECT_EQ(m.diagnostics.plan_samples, 2u);
  }
  EXPECT_EQ(diagnostics, 1);
}

// A command without a plan (the host's QP was not optimal) covers its own sample only.
TEST_F(FirmwareCore, ACommandWithoutAPlanFailsSafeAtTheFirstMissingCommand) {
  fly_first_command({});
  EXPECT_NEAR(board.motors[0], 30.0f, 1e-4);
  firmware.step(board);
  expect_link_lost_with_motors_off();
  EXPECT_EQ(firmware.plan_samples(), 0u);
}

// The plan is not flown past the link timeout: after 3 planned samples (200 ms since the last
// command arrived) the board fails safe although u(k+4|k) is left.
TEST_F(FirmwareCore, APlanOlderThanTheLinkTimeoutIsNotFlown) {
  fly_first_command({31, 4, 32, 4, 33, 4, 34, 4});
  for (int j = 1; j <= 3; ++j) {
    firmware.step(board);
    EXPECT_EQ(firmware.state(), proto::BoardState::running) << j;
    EXPECT_NEAR(board.motors[0], 30.0f + j, 1e-4) << j;
  }
  firmware.step(board);
  expect_link_lost_with_motors_off();
  EXPECT_EQ(firmware.plan_samples(), 3u);
}

// The input for a sample is the one planned for it: a command that arrives a tick late is flown
// from its plan (u(k+1|k) at sample k + 2), and the plan before it stood in for its own sample.
TEST_F(FirmwareCore, ALateCommandIsFlownFromItsPlanAtTheSampleItArrivesFor) {
  fly_first_command({31, 4, 32, 4});
  const std::uint32_t late = board.last_measured_k;  // its command comes a tick late
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], 31.0f, 1e-4);  // u(k+1|k) of the first command
  board.planned_command(late, 40, 4, {34, 4, 35, 4});
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], 34.0f, 1e-4);  // not its u(k) = 40
  board.command(35, 4);  // on time again
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], 35.0f, 1e-4);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  EXPECT_EQ(firmware.plan_samples(), 2u);
}

// Planned inputs go through the bounds and the rate limit like any command (MODEL.md: 0..100 %,
// |du| <= 5 %/sample), and count as clipped.
TEST_F(FirmwareCore, PlannedInputsAreRateLimitedAndClamped) {
  fly_first_command({90, -20, 150, -20, 150, -20});
  const std::uint32_t clipped = firmware.commands_clipped();
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], 35.0f, 1e-4);
  EXPECT_EQ(board.motors[1], 0.0f);
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], 40.0f, 1e-4);
  EXPECT_EQ(board.motors[1], 0.0f);
  EXPECT_EQ(firmware.commands_clipped(), clipped + 2);
}

TEST_F(FirmwareCore, ANonFinitePlannedInputIsAFaultAtOnceAndOneBeyondThePlanIgnored) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  proto::Message m = ScriptedBoard::planned(board.last_measured_k, 30, 4, {31, 4});
  m.motor_command.plan[2] = NAN;
  board.send(m);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  EXPECT_NEAR(board.motors[0], 30.0f, 1e-4);
  board.planned_command(board.last_measured_k, 30, 4, {31, 4, 32, NAN});
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
  EXPECT_EQ(firmware.fault(), proto::Fault::nonfinite_state);
  EXPECT_EQ(board.motors[0], 0.0f);
}

// What a command frame with a fresh k would do if taken: 60 % where the plan holds 30 %.
test::Bytes command_payload(std::uint32_t k, std::uint8_t plan_length) {
  test::Bytes p;
  const auto u32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) p.push_back(std::uint8_t(v >> (8 * i)));
  };
  const auto f32 = [&](float f) {
    std::uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    u32(u);
  };
  u32(k);
  f32(60);
  f32(60);
  p.push_back(plan_length);
  for (int i = 0; i < 2 * proto::kMaxPlan; ++i) f32(60);
  return p;
}

// Every way a command frame can be damaged or forged is refused by its own counter, and the
// board flies on the plan in force instead.
TEST_F(FirmwareCore, CorruptedAndForgedCommandFramesAreRefusedByTheirCounters) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  board.command(30, 4);
  firmware.step(board);
  const std::uint32_t k = board.last_measured_k, ok = firmware.link_counters().frames_ok;
  const test::Bytes good = command_payload(k, 1);
  test::Bytes flipped{proto::kVersion, 0x03, 99, 0};
  flipped.insert(flipped.end(), good.begin(), good.end());
  const std::uint16_t crc = proto::crc16(flipped.data(), flipped.size());
  flipped.insert(flipped.end(), {std::uint8_t(crc), std::uint8_t(crc >> 8)});
  flipped[4 + 6] ^= 0x10;  // one bit of vm_pitch (60 %: 00 00 70 42) flipped on the wire
  const test::Bytes v1(good.begin(), good.begin() + 12);  // the version-1 layout: k, u(k)
  for (const test::Bytes& f : {test::cobs(flipped), test::raw_frame(1, 0x03, 100, v1),
                               test::raw_frame(proto::kVersion, 0x03, 101, v1),
                               test::raw_frame(proto::kVersion, 0x03, 102, command_payload(k, proto::kMaxPlan + 1)),
                               test::raw_frame(proto::kVersion, 0x03, 103, good, 0x0100)})
    board.rx.insert(board.rx.end(), f.begin(), f.end());
  firmware.step(board);
  const proto::FrameDecoder::Counters& c = firmware.link_counters();
  EXPECT_EQ(c.crc_errors, 2u);      // the flipped bit, the forged checksum
  EXPECT_EQ(c.version_errors, 1u);  // an old host's frame
  EXPECT_EQ(c.length_errors, 2u);   // the old layout under the new version, a plan too long
  EXPECT_EQ(c.frames_ok, ok);
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  EXPECT_NEAR(board.motors[0], 30.0f, 1e-4);  // the plan's hold, not 35 % on the way to 60 %
  EXPECT_EQ(firmware.plan_samples(), 1u);
  board.rx = test::raw_frame(proto::kVersion, 0x03, 104, command_payload(board.last_measured_k, 1));  // intact
  firmware.step(board);
  EXPECT_NEAR(board.motors[0], 35.0f, 1e-4);  // taken: on the way to 60 %
  EXPECT_EQ(firmware.link_counters().frames_ok, ok + 1);
}

TEST_F(FirmwareCore, OnBoardMpcStreamsTelemetryAndKeepsTheLinkOnSetpoints) {
  board.arm(proto::Mode::onboard_mpc);
  for (int i = 0; i < 40; ++i) {
    proto::Message sp;
    sp.id = proto::MsgId::setpoint;
    sp.setpoint = {0.2f, 0.0f};
    board.send(sp);
    firmware.step(board);
  }
  EXPECT_EQ(firmware.state(), proto::BoardState::running);
  int telemetry = 0;
  for (const auto& m : board.sent()) {
    if (m.id != proto::MsgId::telemetry) continue;
    ++telemetry;
    EXPECT_EQ(m.telemetry.qp_status, 0);
    EXPECT_GT(m.telemetry.solve_cycles, 0u);
    EXPECT_LE(std::abs(m.telemetry.du_pitch), 5 + 1e-4);
  }
  EXPECT_EQ(telemetry, 40);
  EXPECT_GT(board.motors[0], 27.2f);  // the angles do not move here, so the MPC pushes up
  for (int i = 0; i < 4; ++i) firmware.step(board);  // no set-point, no heartbeat
  EXPECT_EQ(firmware.state(), proto::BoardState::failsafe);
}

TEST_F(FirmwareCore, GarbageOnTheUartIsCountedAndDoesNotDisturbTheLoop) {
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  std::uint32_t x = 12345;
  for (int tick = 0; tick < 20; ++tick) {  // 300 random bytes and one command per tick
    for (int i = 0; i < 300; ++i) {
      x = x * 1664525u + 1013904223u;
      board.rx.push_back(std::uint8_t(x >> 24));
    }
    board.rx.push_back(0);
    board.command(28, 4);
    firmware.step(board);
    EXPECT_EQ(firmware.state(), proto::BoardState::running) << "tick " << tick;
  }
  EXPECT_GT(firmware.link_counters().bad(), 0u);
  EXPECT_GE(firmware.link_counters().frames_ok, 20u);
  EXPECT_NEAR(board.motors[0], 28.0f, 1e-4);
}

TEST_F(FirmwareCore, AFaultRecordIsReportedAfterEveryStatusAndOnlyThen) {
  for (int i = 0; i < 25; ++i) firmware.step(board);  // 1.25 s: the first Status and one more
  for (const auto& m : board.sent()) EXPECT_NE(m.id, proto::MsgId::fault_report);
  const proto::FaultReport report{3, 0x00000400u, 0x40000000u, 0, 0, 0x1234u, 0xFFFFFFF9u, 0x61000000u, 2};
  firmware.report_fault(report);
  for (int i = 0; i < 40; ++i) firmware.step(board);  // 2 s
  const std::vector<proto::Message> sent = board.sent();
  int statuses = 0, reports = 0;
  for (std::size_t i = 0; i < sent.size(); ++i) {
    if (sent[i].id == proto::MsgId::status) {
      ++statuses;
      ASSERT_LT(i + 1, sent.size());
      EXPECT_EQ(sent[i + 1].id, proto::MsgId::fault_report);
    }
    if (sent[i].id != proto::MsgId::fault_report) continue;
    ++reports;
    const proto::FaultReport& r = sent[i].fault_report;
    EXPECT_EQ(r.exception, 3);
    EXPECT_EQ(r.cfsr, report.cfsr);
    EXPECT_EQ(r.pc, report.pc);
    EXPECT_EQ(r.faults, 2u);
  }
  EXPECT_EQ(statuses, 2);
  EXPECT_EQ(reports, statuses);
}

TEST_F(FirmwareCore, DiagnosticsFollowEveryStatusWithTheBoardsCountersAndTheDroppedFrames) {
  board.board_counters = {3, 2, 1};
  firmware.step(board);  // the first Status (and its Diagnostics)
  board.refuse_writes = true;
  for (int i = 0; i < 5; ++i) firmware.step(board);  // 5 Measurements lost
  EXPECT_EQ(firmware.tx_dropped(), 5u);
  board.refuse_writes = false;
  for (int i = 0; i < 20; ++i) firmware.step(board);  // the next Status comes at 1 s
  std::vector<proto::Diagnostics> seen;
  const std::vector<proto::Message> sent = board.sent();
  for (std::size_t i = 0; i < sent.size(); ++i) {
    if (sent[i].id == proto::MsgId::status) {
      ASSERT_LT(i + 1, sent.size());
      EXPECT_EQ(sent[i + 1].id, proto::MsgId::diagnostics);  // no fault record: Diagnostics comes next
    }
    if (sent[i].id == proto::MsgId::diagnostics) seen.push_back(sent[i].diagnostics);
  }
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].tx_dropped, 0u);
  EXPECT_EQ(seen[1].tx_dropped, 5u);
  EXPECT_EQ(seen[1].encoder_errors, 3u);
  EXPECT_EQ(seen[1].tick_overruns, 2u);
  EXPECT_EQ(seen[1].rx_dropped, 1u);
}

TEST(FaultRecord, OnlyASealedRecordIsValidAndTheCountGoesOn) {
  FaultRecord r;
  std::memset(static_cast<void*>(&r), 0xA5, sizeof r);  // what power-on may leave
  EXPECT_FALSE(fault_record_valid(r));
  fault_record_store(r, {2, 0, 0, 0, 0, 0x100u, 0, 0, 0});
  EXPECT_TRUE(fault_record_valid(r));
  EXPECT_EQ(r.report.faults, 1u);
  fault_record_store(r, {3, 1, 2, 3, 4, 0x200u, 5, 6, 0});
  EXPECT_EQ(r.report.faults, 2u);
  EXPECT_EQ(r.report.exception, 3);
  r.report.pc ^= 1;  // one flipped bit
  EXPECT_FALSE(fault_record_valid(r));
}

TEST(FirmwareCoreConfig, RejectsAnInvalidConfiguration) {
  Firmware firmware;
  FirmwareConfig config;
  config.mpc.control_horizon = 0;
  EXPECT_FALSE(firmware.configure(config));
  ScriptedBoard board;
  board.arm(proto::Mode::host_control);
  firmware.step(board);
  EXPECT_EQ(firmware.state(), proto::BoardState::disarmed);  // never arms unconfigured
  EXPECT_EQ(board.motors[0], 0.0f);
}

}  // namespace
}  // namespace heli::fw
