// mps2-an386 reset and vector table (16 exceptions + 32 IRQs; UART0 interrupts are IRQ 0/1, the
// pin-interrupt stand-in of the pitch encoder is IRQ 20), and the port's side of the fault path:
// the ESC stand-in and a reset that QEMU either performs (then the next boot reports the fault) or,
// with -no-reboot, turns into its exit.
#include <cstdint>

#include "../common/fault.hpp"
#include "../common/format.hpp"
#include "../common/runtime.hpp"
#include "../common/vectors.hpp"
#include "mps2.hpp"

extern "C" {
int main();
void NMI_Handler() noexcept __attribute__((alias("Default_Handler")));
void MemManage_Handler() noexcept __attribute__((alias("Default_Handler")));
void BusFault_Handler() noexcept __attribute__((alias("Default_Handler")));
void UsageFault_Handler() noexcept __attribute__((alias("Default_Handler")));
void SVC_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void DebugMon_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void UART0_IRQHandler() noexcept __attribute__((weak, alias("Default_Handler")));
void PinEdge_IRQHandler() noexcept __attribute__((weak, alias("Default_Handler")));
}

namespace heli::mps2 {
__attribute__((section(".noinit"))) volatile std::uint32_t g_esc_pulse_us[2];
}

using VectorTable = heli::rt::VectorTable<32>;

constexpr VectorTable make_vectors() {
  VectorTable v = heli::rt::core_vectors<32>();
  v.irqs[0] = UART0_IRQHandler;  // UART0 RX and TX (QEMU: TX = 2n, RX = 2n + 1; either way)
  v.irqs[1] = UART0_IRQHandler;
  v.irqs[12] = UART0_IRQHandler;  // combined overflow
  v.irqs[heli::mps2::kPinEdgeIrq] = PinEdge_IRQHandler;
  return v;
}

__attribute__((section(".isr_vector"), used)) const VectorTable g_vectors = make_vectors();

extern "C" void Reset_Handler() {
  heli::rt::enable_fault_handlers();
  heli::rt::init();
  heli::rt::heli_run_main([](int code) { heli::mps2::exit(code); });
}

// A branch that leaves LR (EXC_RETURN) and SP as the exception entry set them.
extern "C" __attribute__((naked)) void Default_Handler() { __asm volatile("b heli_fault_entry"); }

// A semihosting call (BKPT 0xAB) without -semihosting-config arrives here as a HardFault: make it
// return -1 (r0) and continue after the BKPT, so images also run without semihosting. Any other
// HardFault takes the fault path.
extern "C" __attribute__((naked)) void HardFault_Handler() noexcept {
  __asm volatile(
      "tst lr, #4\n"
      "ite eq\n"
      "mrseq r0, msp\n"
      "mrsne r0, psp\n"
      "ldr r1, [r0, #24]\n"   // stacked PC
      "ldrh r2, [r1]\n"
      "movw r3, #0xBEAB\n"    // BKPT 0xAB
      "cmp r2, r3\n"
      "bne heli_fault_entry\n"
      "adds r1, r1, #2\n"
      "str r1, [r0, #24]\n"
      "mov r2, #-1\n"
      "str r2, [r0]\n"        // stacked r0 = -1
      "ldr r1, =0xE000ED2C\n" // HFSR: clear DEBUGEVT
      "ldr r2, [r1]\n"
      "str r2, [r1]\n"
      "bx lr\n");
}

void heli::port::motors_off() {
  for (auto& pulse : heli::mps2::g_esc_pulse_us) pulse = heli::mps2::kEscOffUs;
}

// Says what happened on the console (polled), then resets.
void heli::port::after_fault(const heli::proto::FaultReport& report) {
  char number[24];
  heli::mps2::uart_init(false);
  heli::mps2::uart_puts("\r\nFAULT: exception ");
  heli::rt::format_int(number, report.exception);
  heli::mps2::uart_puts(number);
  heli::mps2::uart_puts(", ESC outputs ");
  heli::rt::format_int(number, heli::mps2::g_esc_pulse_us[0]);
  heli::mps2::uart_puts(number);
  heli::mps2::uart_puts(" us / ");
  heli::rt::format_int(number, heli::mps2::g_esc_pulse_us[1]);
  heli::mps2::uart_puts(number);
  heli::mps2::uart_puts(" us; resetting\r\n");
  heli::rt::system_reset();
}
