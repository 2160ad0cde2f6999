// Every board constant of the K64F port in one place (clock tree, pins, UART, ESC pulses).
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

// --- Pin map (FRDM-K64F, MK64FN1M0VLL12 LQFP-100): the one place pins are chosen -----------------
// Header positions, signals and wiring: the table in firmware/README.md, checked against NXP's
// FRDM-K64F pin labels and Zephyr's MK64FN1M0VLL12 pin control data (sources cited there).
// Every pin is 3.3 V and not 5 V tolerant.
struct PinMux {
  int pin;  // n of PTxn
  int mux;  // PORTx_PCRn MUX (ALT) value
};
// UART0 on PTB16 (RX) / PTB17 (TX), ALT3: wired to the OpenSDA virtual COM port, not to a header.
constexpr PinMux kUartRx{16, 3}, kUartTx{17, 3};
// Yaw encoder (turns freely, counts fastest): the hardware decoder FTM2 on PTB18 = PHA (J1-1) and
// PTB19 = PHB (J1-3), ALT6; CAN0's pins, free on this board (no CAN transceiver fitted).
constexpr PinMux kYawPha{18, 6}, kYawPhb{19, 6};
// Pitch encoder: both-edge pin interrupts of PORTC decoded in software (fw::QuadratureDecoder),
// PTC8 = A (J1-7) and PTC9 = B (J1-9) as GPIO (ALT1). FTM1's decoder pins on this package are
// PTB0/PTB1 (Ethernet MDIO/MDC) and PTA12/PTA13 (Ethernet RXD): none reaches a header.
constexpr PinMux kPitchA{8, 1}, kPitchB{9, 1};
// ESCs on FTM0: CH1 on PTC2 (J1-14, Arduino D6) and CH2 on PTC3 (J1-16, Arduino D7), ALT4.
constexpr PinMux kPitchEsc{2, 4}, kYawEsc{3, 4};
constexpr int kPitchEscChannel = 1;
constexpr int kYawEscChannel = 2;
// SW3 on PTA4: made a GPIO (ALT1) at reset so that pressing it cannot raise an NMI (ALT7 is NMI_b;
// FOPT's NMI_DIS bit is cleared as well).
constexpr PinMux kSw3{4, 1};

// UART0, 8N1: the build's rate (cmake -DHELI_BAUD=N; one of proto::kBaudRates, the rates OpenSDA
// passes), its FIFOs on from kFifoBaud up (a byte every 20 us or less: the FIFO rides out
// interrupt latency).
#ifndef HELI_BAUD
#define HELI_BAUD 115200
#endif
constexpr std::uint32_t kBaud = HELI_BAUD;
constexpr std::uint32_t kFifoBaud = 500000;
constexpr std::size_t kRxBufferSize = 256;  // powers of two
constexpr std::size_t kTxBufferSize = 512;

// ESCs: FTM0 edge-aligned PWM at 50 Hz, pulse 1000 us (0 %, stopped) .. 2000 us (100 %).
constexpr std::uint32_t kPwmHz = 50;
constexpr std::uint32_t kPwmPrescalerShift = 5;  // bus / 32 = 1.875 MHz -> MOD = 37499
constexpr float kPulseMinUs = 1000.0f;
constexpr float kPulseMaxUs = 2000.0f;

// Signs map the wiring to +theta nose-up, +psi counter-clockwise (A leading B counts up).
constexpr int kPitchEncoderSign = +1;
constexpr int kYawEncoderSign = +1;
constexpr std::uint32_t kEncoderFilter = 4;  // FTM2 inputs stable for 4 x 4 bus clocks (0.27 us)

// Watchdog on the 1 kHz LPO: started first thing in Reset_Handler with the start-up timeout, set to
// the flying timeout by main() once configured; Firmware::step() kicks it every control tick.
constexpr std::uint32_t kWatchdogStartupTimeoutMs = 2000;
constexpr std::uint32_t kWatchdogMinTimeoutMs = 100;
constexpr std::uint32_t kWatchdogTicks = 10;  // timeout = max(100 ms, 10 control periods)

}  // namespace heli::k64f
