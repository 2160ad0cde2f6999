// K64F reset and vector table: initial SP, the 16 Cortex-M4 exceptions and the 86 K64F IRQs
// (reference manual 3.2.2.3), then the Flash Configuration Field at 0x400 (unsecured). The table's
// layout is checked after linking (cmake/check_vectors.cmake).
#include <cstdint>

#include "../common/fault.hpp"
#include "../common/runtime.hpp"
#include "../common/vectors.hpp"
#include "board_k64f.hpp"
#include "config.hpp"
#include "mk64f12.hpp"

extern "C" {
int main();
// Every fault and every unexpected interrupt: motors off, record, reset (common/fault.hpp).
void NMI_Handler() noexcept __attribute__((alias("Default_Handler")));
void HardFault_Handler() noexcept __attribute__((alias("Default_Handler")));
void MemManage_Handler() noexcept __attribute__((alias("Default_Handler")));
void BusFault_Handler() noexcept __attribute__((alias("Default_Handler")));
void UsageFault_Handler() noexcept __attribute__((alias("Default_Handler")));
void SVC_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void DebugMon_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler() noexcept __attribute__((weak, alias("Default_Handler")));
void UART0_RX_TX_IRQHandler() noexcept __attribute__((weak, alias("Default_Handler")));
void UART0_ERR_IRQHandler() noexcept __attribute__((weak, alias("Default_Handler")));
void PIT0_IRQHandler() noexcept __attribute__((weak, alias("Default_Handler")));
void PORTC_IRQHandler() noexcept __attribute__((weak, alias("Default_Handler")));
}

using VectorTable = heli::rt::VectorTable<k64::kIrqCount>;

constexpr VectorTable make_vectors() {
  VectorTable v = heli::rt::core_vectors<k64::kIrqCount>();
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

namespace {
// main() never returns; if it did, the watchdog would reset the board.
void main_returned(int) {
  for (;;) heli::rt::wfi();
}
}  // namespace

// A branch that leaves LR (EXC_RETURN) and SP as the exception entry set them.
extern "C" __attribute__((naked)) void Default_Handler() { __asm volatile("b heli_fault_entry"); }

extern "C" void Reset_Handler() {
  // Before anything that can fault: the watchdog with a start-up timeout long enough for
  // clock_init() and Firmware::configure() (main() then sets the flying timeout), SW3 as a GPIO,
  // and separate MemManage/BusFault/UsageFault handlers.
  heli::k64f::watchdog_configure(heli::k64f::kWatchdogStartupTimeoutMs);
  SIM_SCGC5 |= SIM_SCGC5_PORTA;
  PORTA_PCR(heli::k64f::kSw3.pin) = PORT_PCR_MUX(heli::k64f::kSw3.mux) | PORT_PCR_PE | PORT_PCR_PS;
  heli::rt::enable_fault_handlers();
  heli::rt::init();
  heli::rt::heli_run_main(main_returned);
}
