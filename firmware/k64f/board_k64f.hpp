// The FRDM-K64F implementation of heli::fw::Board: register-level, interrupt-driven UART0,
// FTM2 quadrature decoder (yaw), pin-interrupt quadrature decoder (pitch), FTM0 ESC PWM, PIT0 control tick, DWT cycle counter, WDOG.
#pragma once

#include <cstddef>
#include <cstdint>

#include "heli/firmware/board.hpp"

namespace heli::k64f {

// MCG FEI -> FBE -> PBE -> PEE: 120 MHz core, 60 MHz bus, 40 MHz FlexBus, 24 MHz flash.
void clock_init();
// Starts (or re-times) the watchdog on the LPO; usable before .data/.bss exist (constants only).
void watchdog_configure(std::uint32_t timeout_ms);

class K64fBoard final : public fw::Board {
 public:
  // Brings up every peripheral; the PIT ticks every `Ts` seconds (2 ms .. 70 s).
  void init(double Ts);
  // Enables the watchdog (timeout max(100 ms, 10 Ts)); kick_watchdog() must then run every tick.
  void start_watchdog(double Ts);
  // Sleeps (WFI) until the next PIT tick; returns how many ticks elapsed (> 1: overrun).
  std::uint32_t wait_for_tick();

  void read_encoders(std::int32_t& pitch, std::int32_t& yaw) override;
  void set_motors(float pitch, float yaw) override;
  std::size_t uart_read(std::uint8_t* data, std::size_t capacity) override;
  std::size_t uart_write(const std::uint8_t* data, std::size_t length) override;
  std::uint32_t cycles() override;
  std::uint32_t cycles_per_second() override;
  void kick_watchdog() override;
  Counters counters() override;

 private:
  std::uint16_t last_yaw_ = 0;
  std::int32_t yaw_ = 0;
  std::uint32_t overruns_ = 0;
};

}  // namespace heli::k64f
