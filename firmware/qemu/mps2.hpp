// QEMU mps2-an386 (Cortex-M4F): CMSDK APB UART0, SysTick and Arm semihosting.
#pragma once

#include <cstddef>
#include <cstdint>

#include "../common/runtime.hpp"

namespace heli::mps2 {

constexpr std::uint32_t kSysClockHz = 25'000'000;  // SysTick with CLKSOURCE = processor clock
constexpr std::uintptr_t kUart0 = 0x40004000;
constexpr std::uintptr_t kUartData = kUart0 + 0x00, kUartState = kUart0 + 0x04, kUartCtrl = kUart0 + 0x08,
                         kUartIntStatus = kUart0 + 0x0C, kUartBauddiv = kUart0 + 0x10;
constexpr std::uint32_t kStateTxFull = 1u << 0, kStateRxFull = 1u << 1;
// An IRQ no device of the AN386 raises: the pin-interrupt stand-in of the pitch encoder, pended
// by software (NVIC ISPR) for every edge the simulated encoder makes.
constexpr int kPinEdgeIrq = 20;
constexpr std::uintptr_t kNvicIspr = 0xE000E200;
inline void pend_irq(int irq) {
  rt::reg32(kNvicIspr + 4 * (irq / 32)) = 1u << (irq % 32);
  rt::dsb();
  rt::isb();  // taken here, before the next edge is made
}
// The ESC outputs' stand-in: the pulse widths (us) the board drives, as the K64F's FTM0 CnV, kept
// by a reset (.noinit) so that the next boot can tell what the fault handler left on them.
extern volatile std::uint32_t g_esc_pulse_us[2];
constexpr std::uint32_t kEscOffUs = 1000;
constexpr std::uint32_t kCtrlTxEn = 1u << 0, kCtrlRxEn = 1u << 1, kCtrlTxIrq = 1u << 2, kCtrlRxIrq = 1u << 3;

// BAUDDIV first, then enable (writing DATA while TX is disabled latches "TX full" forever).
inline void uart_init(bool interrupts) {
  rt::reg32(kUartBauddiv) = 217;  // 25 MHz / 115200; QEMU ignores the rate
  rt::reg32(kUartCtrl) = kCtrlTxEn | kCtrlRxEn | (interrupts ? (kCtrlTxIrq | kCtrlRxIrq) : 0);
}
inline void uart_putc(char c) {
  while (rt::reg32(kUartState) & kStateTxFull) {
  }
  rt::reg32(kUartData) = std::uint8_t(c);
}
inline void uart_puts(const char* s) {
  while (*s) uart_putc(*s++);
}

// Semihosting (Arm "Semihosting for AArch32 and AArch64", BKPT 0xAB on M-profile).
inline int semihost(int op, const void* arg) {
  register int r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}
[[noreturn]] inline void exit(int code) {
  const std::uint32_t block[2] = {0x20026u /* ADP_Stopped_ApplicationExit */, std::uint32_t(code)};
  semihost(0x20 /* SYS_EXIT_EXTENDED */, block);
  for (;;) {
  }
}
// The command line (QEMU: kernel name + -append text); false when semihosting has none.
inline bool cmdline(char* buffer, std::size_t capacity) {
  struct {
    char* p;
    std::uint32_t n;
  } block{buffer, std::uint32_t(capacity)};
  if (semihost(0x15 /* SYS_GET_CMDLINE */, &block) != 0) return false;
  buffer[block.n < capacity ? block.n : capacity - 1] = 0;
  return true;
}

// SysTick as a free-running 24-bit down counter (no interrupt) or a periodic tick.
inline void systick_free_running() {
  rt::reg32(rt::kSysTickCsr) = 0;
  rt::reg32(rt::kSysTickRvr) = 0xFFFFFF;
  rt::reg32(rt::kSysTickCvr) = 0;
  rt::reg32(rt::kSysTickCsr) = 0x5;  // CLKSOURCE = core, ENABLE
}
inline std::uint32_t systick_now() { return rt::reg32(rt::kSysTickCvr); }
inline std::uint32_t systick_elapsed(std::uint32_t start, std::uint32_t end) { return (start - end) & 0xFFFFFF; }

}  // namespace heli::mps2
