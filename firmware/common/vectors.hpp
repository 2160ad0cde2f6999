// The Cortex-M4 vector table both images start from (ARMv7-M ARM B1.5.3): the initial SP (the
// handler stack's top), the 15 core exception entries, then the part's IRQs. Each port's
// startup.cpp defines Reset_Handler and Default_Handler, makes the other handlers aliases of
// Default_Handler (weak where a driver or the port defines its own) and sets its IRQs.
#pragma once

#include <cstdint>

extern "C" {
extern std::uint32_t __handler_stack_top[];
void Reset_Handler();
void Default_Handler();
void NMI_Handler() noexcept;
void HardFault_Handler() noexcept;
void MemManage_Handler() noexcept;
void BusFault_Handler() noexcept;
void UsageFault_Handler() noexcept;
void SVC_Handler() noexcept;
void DebugMon_Handler() noexcept;
void PendSV_Handler() noexcept;
void SysTick_Handler() noexcept;
}

namespace heli::rt {

using Handler = void (*)();

template <int IrqCount>
struct VectorTable {
  std::uint32_t* initial_sp;
  Handler exceptions[15];  // vector entries 1..15
  Handler irqs[IrqCount];
};

// The core's entries, and Default_Handler for every IRQ until the port sets its own. Entry n of
// the table is exceptions[n - 1]; 7..10 and 13 are reserved (0).
template <int IrqCount>
constexpr VectorTable<IrqCount> core_vectors() {
  VectorTable<IrqCount> v{__handler_stack_top, {}, {}};
  v.exceptions[1 - 1] = Reset_Handler;
  v.exceptions[2 - 1] = NMI_Handler;
  v.exceptions[3 - 1] = HardFault_Handler;
  v.exceptions[4 - 1] = MemManage_Handler;
  v.exceptions[5 - 1] = BusFault_Handler;
  v.exceptions[6 - 1] = UsageFault_Handler;
  v.exceptions[11 - 1] = SVC_Handler;
  v.exceptions[12 - 1] = DebugMon_Handler;
  v.exceptions[14 - 1] = PendSV_Handler;
  v.exceptions[15 - 1] = SysTick_Handler;
  for (auto& h : v.irqs) h = Default_Handler;
  return v;
}

}  // namespace heli::rt
