// mps2-an386 reset and vector table (16 exceptions + 32 IRQs; UART0 interrupts are IRQ 0/1, the
// pin-interrupt stand-in of the pitch encoder is IRQ 20).
#include <cstdint>

#include "../common/runtime.hpp"
#include "mps2.hpp"

extern "C" {
extern std::uint32_t __stack_top[];
int main();
void Reset_Handler();
void Fault_Handler();
void Fatal_Fault();
void Default_Handler();
void SysTick_Handler() __attribute__((weak, alias("Default_Handler")));
void UART0_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void PinEdge_IRQHandler() __attribute__((weak, alias("Default_Handler")));
}

using Handler = void (*)();
struct VectorTable {
  std::uint32_t* initial_sp;
  Handler exceptions[15];
  Handler irqs[32];
};

constexpr VectorTable make_vectors() {
  VectorTable v{__stack_top, {}, {}};
  for (auto& h : v.exceptions) h = Default_Handler;
  v.exceptions[0] = Reset_Handler;
  for (int i = 1; i <= 5; ++i) v.exceptions[i] = Fault_Handler;  // NMI, HardFault, MemManage, BusFault, UsageFault
  v.exceptions[14] = SysTick_Handler;
  for (auto& h : v.irqs) h = Default_Handler;
  v.irqs[0] = UART0_IRQHandler;  // UART0 RX and TX (QEMU: TX = 2n, RX = 2n + 1; either way)
  v.irqs[1] = UART0_IRQHandler;
  v.irqs[12] = UART0_IRQHandler;  // combined overflow
  v.irqs[heli::mps2::kPinEdgeIrq] = PinEdge_IRQHandler;
  return v;
}

__attribute__((section(".isr_vector"), used)) const VectorTable g_vectors = make_vectors();

extern "C" void Reset_Handler() {
  heli::rt::init();
  heli::mps2::exit(main());
}

// A semihosting call (BKPT 0xAB) without -semihosting-config arrives here as a HardFault: make it
// return -1 (r0) and continue after the BKPT, so images also run without semihosting.
extern "C" __attribute__((naked)) void Fault_Handler() {
  __asm volatile(
      "tst lr, #4\n"
      "ite eq\n"
      "mrseq r0, msp\n"
      "mrsne r0, psp\n"
      "ldr r1, [r0, #24]\n"   // stacked PC
      "ldrh r2, [r1]\n"
      "movw r3, #0xBEAB\n"    // BKPT 0xAB
      "cmp r2, r3\n"
      "bne Fatal_Fault\n"
      "adds r1, r1, #2\n"
      "str r1, [r0, #24]\n"
      "mov r2, #-1\n"
      "str r2, [r0]\n"        // stacked r0 = -1
      "ldr r1, =0xE000ED2C\n" // HFSR: clear DEBUGEVT
      "ldr r2, [r1]\n"
      "str r2, [r1]\n"
      "bx lr\n");
}

extern "C" void Fatal_Fault() {
  heli::mps2::uart_init(false);
  heli::mps2::uart_puts("\r\nFAULT\r\n");
  heli::mps2::exit(3);
}

extern "C" void Default_Handler() {
  heli::mps2::uart_init(false);
  heli::mps2::uart_puts("\r\nunexpected interrupt\r\n");
  heli::mps2::exit(4);
}
