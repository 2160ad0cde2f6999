// Every board constant of the K64F port in one place (clock tree, UART, ESC pulses, pins).
#pragma once

#include <cstddef>
#include <cstdint>

namespace heli::k64f {

// Clock tree after clock_init(): 50 MHz external reference (FRDM-K64F: the ENET PHY's 50 MHz
// oscillator drives EXTAL0/PTA18) -> PLL /20 x48 = 120 MHz.
constexpr std::uint32_t kExternalClockHz = 50'000'000;
constexpr std::uint32_t kCoreClockHz = 120'000'000;  // OUTDIV1 = /1 (UART0 runs from this)
constexpr std::uint32_t kBusClockHz = 60'000'000;    // OUTDIV2 = /2 (FTM, PIT)
constexpr std::uint8_t kPllPrdiv = 19;               // 50 MHz / (19 + 1) = 2.5 MHz (2..4 MHz)
constexpr std::uint8_t kPllVdiv = 24;                // 2.5 MHz x (24 + 24) = 120 MHz
constexpr std::uint8_t kFllFrdiv = 7;                // 50 MHz / 1536 = 32.6 kHz (31.25..39 kHz)

// UART0 on PTB16 (RX) / PTB17 (TX), ALT3: the OpenSDA virtual COM port.
constexpr std::uint32_t kBaud = 115200;
constexpr std::size_t kRxBufferSize = 256;  // powers of two
constexpr std::size_t kTxBufferSize = 512;

// ESCs: FTM0 edge-aligned PWM at 50 Hz, pulse 1000 us (0 %, stopped) .. 2000 us (100 %).
constexpr std::uint32_t kPwmHz = 50;
constexpr std::uint32_t kPwmPrescalerShift = 5;  // bus / 32 = 1.875 MHz -> MOD = 37499
constexpr float kPulseMinUs = 1000.0f;
constexpr float kPulseMaxUs = 2000.0f;
constexpr int kPitchEscChannel = 1;  // FTM0_CH1 on PTC2 (ALT4), Arduino D6
constexpr int kYawEscChannel = 2;    // FTM0_CH2 on PTC3 (ALT4), Arduino D7

// Encoders (quadrature x4): pitch on FTM1 (PTB0 = PHA, PTB1 = PHB, ALT6), yaw on FTM2
// (PTB18 = PHA, PTB19 = PHB, ALT6). Signs map the wiring to +theta nose-up, +psi counter-clockwise.
constexpr int kPitchEncoderSign = +1;
constexpr int kYawEncoderSign = +1;
constexpr std::uint32_t kEncoderFilter = 4;  // inputs stable for 4 x 4 bus clocks (0.27 us)

// Watchdog: disabled at reset, re-enabled by main() once configured with this timeout on the
// 1 kHz LPO; Firmware::step() kicks it every control tick.
constexpr std::uint32_t kWatchdogMinTimeoutMs = 100;
constexpr std::uint32_t kWatchdogTicks = 10;  // timeout = max(100 ms, 10 control periods)

}  // namespace heli::k64f
