// The link's baud rates: every accepted rate within 1 % on the K64F (UART0 at 120 MHz) and on
// OpenSDA's bridge (48 MHz / 16 x baud, no fraction); the rates that bridge cannot make are refused;
// the rate each control tick needs (the table of firmware/README.md).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "heli/firmware/uart_divisor.hpp"
#include "heli/protocol/link_rate.hpp"

namespace heli {
namespace {

constexpr std::uint32_t kK64fCoreClockHz = 120'000'000;  // UART0's clock (firmware/k64f/config.hpp)

// DAPLink's k20dx UART: divisor = 48 MHz / (16 baud), truncated.
double opensda_error(std::uint32_t baud) {
  const std::uint32_t divisor = 48'000'000u / (16u * baud);
  return 48e6 / (16.0 * divisor) / baud - 1.0;
}

TEST(LinkRate, EveryAcceptedRateIsWithinOnePercentOnTheK64f) {
  for (const std::uint32_t baud : proto::kBaudRates) {
    const fw::UartDivisor d = fw::uart_divisor(kK64fCoreClockHz, baud);
    std::printf("%7u baud: SBR %4u BRFA %2u, K64F %+.3f %%, OpenSDA %+.3f %%\n", baud, d.sbr, d.brfa,
                d.error_ppm * 1e-4, opensda_error(baud) * 100);
    EXPECT_TRUE(d.ok) << baud;
    EXPECT_LT(std::abs(d.error_ppm), fw::kMaxBaudErrorPpm) << baud;
    const double actual = kK64fCoreClockHz / (16.0 * (d.sbr + d.brfa / 32.0));
    EXPECT_NEAR(actual / baud - 1.0, d.error_ppm * 1e-6, 2e-6) << baud;
    EXPECT_LT(std::abs(opensda_error(baud)), 0.01) << baud;
  }
}

TEST(LinkRate, TheDefaultIs115200WithTheDivisorOfTheReferenceManual) {
  EXPECT_EQ(proto::kDefaultBaud, 115200u);
  const fw::UartDivisor d = fw::uart_divisor(kK64fCoreClockHz, 115200);
  EXPECT_EQ(d.sbr, 65u);
  EXPECT_EQ(d.brfa, 3u);
  static_assert(fw::uart_divisor(kK64fCoreClockHz, 115200).ok, "computed at compile time too");
}

TEST(LinkRate, RatesTheBridgeCannotMakeAreRefused) {
  for (const long baud : {460800L, 921600L}) {
    EXPECT_GT(std::abs(opensda_error(std::uint32_t(baud))), 0.08) << baud;  // 8.5 % off
    EXPECT_FALSE(proto::supported_baud(baud)) << baud;
  }
  for (const long baud : {0L, -115200L, 9600L, 57600L, 1500000L, 3000000L, 115201L}) EXPECT_FALSE(proto::supported_baud(baud)) << baud;
  EXPECT_FALSE(fw::uart_divisor(kK64fCoreClockHz, 0).ok);
  EXPECT_FALSE(fw::uart_divisor(kK64fCoreClockHz, 100).ok);  // SBR beyond 13 bits
}

TEST(LinkRate, EachTickNeedsTheRateOfTheReadmeTable) {
  struct Row {
    double Ts;
    std::uint32_t host, onboard;
  };
  const Row table[] = {{0.050, 115200, 115200}, {0.020, 115200, 115200}, {0.010, 115200, 230400},
                       {0.005, 230400, 500000}, {0.002, 1000000, 1000000}};
  for (const Row& r : table) {
    EXPECT_EQ(proto::required_baud(r.Ts, proto::Mode::host_control), r.host) << r.Ts;
    EXPECT_EQ(proto::required_baud(r.Ts, proto::Mode::onboard_mpc), r.onboard) << r.Ts;
    std::printf("Ts %2.0f ms: host %7u baud (%2.0f %%), on-board %7u baud (%2.0f %%)\n", r.Ts * 1e3, r.host,
                100 * proto::link_load(r.host, r.Ts, proto::Mode::host_control), r.onboard,
                100 * proto::link_load(r.onboard, r.Ts, proto::Mode::onboard_mpc));
  }
  EXPECT_EQ(proto::bytes_from_board_per_tick(proto::Mode::host_control), 28u);  // Measurement
  EXPECT_EQ(proto::bytes_from_board_per_tick(proto::Mode::onboard_mpc), 78u);   // + Telemetry (PROTOCOL.md: 50 bytes)
  EXPECT_EQ(proto::bytes_to_board_per_tick(proto::Mode::host_control), 53u);    // MotorCommand with its plan
  EXPECT_EQ(proto::bytes_to_board_per_tick(proto::Mode::onboard_mpc), 16u);     // SetPoint
  EXPECT_EQ(proto::required_baud(0.001, proto::Mode::onboard_mpc), 0u);  // 1 ms fits no accepted rate
}

TEST(LinkRate, WireBytesAreThoseOfTheEncoder) {
  proto::Message m{};
  m.id = proto::MsgId::measurement;
  m.measurement = {1, 0.5f, 0.25f, 27.0f, 3.0f};
  std::uint8_t frame[proto::kMaxFrame];
  EXPECT_EQ(proto::encode_frame(m, frame, sizeof frame), proto::wire_bytes(20));
  m.id = proto::MsgId::telemetry;
  m.telemetry = {1, 0.1f, 0.2f, 0.3f, 0.4f, 27.f, 3.f, 0.5f, -0.5f, 0, 7, 123456};
  EXPECT_EQ(proto::encode_frame(m, frame, sizeof frame), proto::wire_bytes(42));
  m.id = proto::MsgId::motor_command;
  m.motor_command = {1, 27.f, 3.f, 4, {28.f, 3.f, 29.f, 3.f, 30.f, 3.f, 31.f, 3.f}};
  EXPECT_EQ(proto::encode_frame(m, frame, sizeof frame), proto::bytes_to_board_per_tick(proto::Mode::host_control));
}

}  // namespace
}  // namespace heli
