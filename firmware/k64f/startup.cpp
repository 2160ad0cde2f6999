// K64F reset and vector table: initial SP, the 16 Cortex-M4 exceptions and the 86 K64F IRQs
// (reference manual 3.2.2.3), then the Flash Configuration Field at 0x400 (unsecured).
#include <cstdint>

#include "../common/runtime.hpp"
#include "config.hpp"
#include "mk64f12.hpp"

extern "C" {
extern std::uint32_t __stack_top[];
int main();
void Reset_Handler();
void Default_Handler();
void HardFault_Handler() __attribute__((weak, alias("Default_Handler")));
void NMI_Handler() __attribute__((weak, alias("Default_Handler")));
void SVC_Handler() __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler() __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler() __attribute__((weak, alias("Default_Handler")));
void UART0_RX_TX_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void UART0_ERR_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void PIT0_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void PORTC_IRQHandler() __attribute__((weak, alias("Default_Handler")));
}

using Handler = void (*)();

struct VectorTable {
  std::uint32_t* initial_sp;
  Handler exceptions[15];
  Handler irqs[k64::kIrqCount];
};

constexpr VectorTable make_vectors() {
  VectorTable v{__stack_top, {}, {}};
  v.exceptions[0] = Reset_Handler;
  v.exceptions[1] = NMI_Handler;
  for (int i = 2; i <= 5; ++i) v.exceptions[i] = HardFault_Handler;  // HardFault, MemManage, BusFault, UsageFault
  v.exceptions[10] = SVC_Handler;
  v.exceptions[11] = Default_Handler;  // DebugMon (vector entry 12)
  v.exceptions[13] = PendSV_Handler;
  v.exceptions[14] = SysTick_Handler;
  for (auto& h : v.irqs) h = Default_Handler;
  v.irqs[k64::kIrqUart0RxTx] = UART0_RX_TX_IRQHandler;
  v.irqs[k64::kIrqUart0Err] = UART0_ERR_IRQHandler;
  v.irqs[k64::kIrqPit0] = PIT0_IRQHandler;
  v.irqs[k64::kIrqPortC] = PORTC_IRQHandler;
  return v;
}

__attribute__((section(".isr_vector"), used)) const VectorTable g_vectors = make_vectors();

// 0x400-0x40F: backdoor key, FPROT0-3 (no protection), FSEC = 0xFE (unsecured, mass erase
// allowed), FOPT = 0xFB (NMI_DIS = 0: the NMI pin, SW3 on PTA4, is off from reset; EzPort and the
// normal boot as shipped), FEPROT, FDPROT. A secured part can only be recovered by mass erase.
__attribute__((section(".flash_config"), used)) const std::uint8_t g_flash_config[16] = {
    0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,  // backdoor comparison key
    0xFF, 0xFF, 0xFF, 0xFF,                          // FPROT3..0
    0xFE, 0xFB, 0xFF, 0xFF};                         // FSEC, FOPT, FEPROT, FDPROT

extern "C" void Reset_Handler() {
  // The watchdog runs from reset (about 1 s timeout on the LPO) and must be unlocked within 20
  // bus clocks, then written within the 256-clock window: disable it first (main() re-enables it).
  WDOG_UNLOCK = WDOG_UNLOCK_KEY1;
  WDOG_UNLOCK = WDOG_UNLOCK_KEY2;
  __asm volatile("nop\n nop");
  WDOG_STCTRLH = 0x01D2;  // WDOGEN = 0, ALLOWUPDATE = 1 (so it can be configured later)
  SIM_SCGC5 |= SIM_SCGC5_PORTA;
  PORTA_PCR(heli::k64f::kSw3.pin) = PORT_PCR_MUX(heli::k64f::kSw3.mux) | PORT_PCR_PE | PORT_PCR_PS;  // SW3: GPIO, not NMI
  heli::rt::init();
  main();
  for (;;) heli::rt::wfi();
}

extern "C" void Default_Handler() {
  // An unexpected interrupt or a fault: stop here; the (re-enabled) watchdog resets the board.
  heli::rt::disable_irq();
  for (;;) {
  }
}
