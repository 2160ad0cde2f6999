// Bare-metal C/C++ runtime shared by the K64F and the QEMU images: .data copy, .bss zero, stack
// paint, FPU enable and .init_array (we link with -nostartfiles, so no crt0 does it for us).
#pragma once

#include <cstdint>

namespace heli::rt {

// Call first thing in Reset_Handler (after a watchdog disable), before any float instruction.
void init();
// Runs main() on its own stack (PSP, __stack_bottom..__stack_top) while exceptions keep the
// handler stack (MSP, the initial SP of the vector table), so that a main stack overflow still
// leaves the fault handler a stack. `after` gets main()'s return value; it must not return.
extern "C" [[noreturn]] void heli_run_main(void (*after)(int));
// Paints the main stack below the caller's frame (init() does it once; a bench repaints it to
// measure one call's high-water mark). It must run on the main stack, in main() or below.
void paint_stack();
// Main-stack words never written since the last paint: free stack in bytes.
std::uint32_t stack_free_bytes();
std::uint32_t stack_size_bytes();

inline void disable_irq() { __asm volatile("cpsid i" ::: "memory"); }
inline void enable_irq() { __asm volatile("cpsie i" ::: "memory"); }
inline void wfi() { __asm volatile("wfi" ::: "memory"); }
inline void dsb() { __asm volatile("dsb" ::: "memory"); }
inline void isb() { __asm volatile("isb" ::: "memory"); }

// Cortex-M4 core peripherals (ARMv7-M ARM; identical on the K64F and on mps2-an386).
inline volatile std::uint32_t& reg32(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint32_t*>(a); }
inline volatile std::uint16_t& reg16(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint16_t*>(a); }
inline volatile std::uint8_t& reg8(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint8_t*>(a); }

constexpr std::uintptr_t kSysTickCsr = 0xE000E010, kSysTickRvr = 0xE000E014, kSysTickCvr = 0xE000E018;
constexpr std::uintptr_t kNvicIser = 0xE000E100, kNvicIpr = 0xE000E400;
constexpr std::uintptr_t kScbCpacr = 0xE000ED88, kScbAircr = 0xE000ED0C;
constexpr std::uintptr_t kDemcr = 0xE000EDFC, kDwtCtrl = 0xE0001000, kDwtCyccnt = 0xE0001004;

inline void nvic_enable(int irq, std::uint8_t priority /* 0..15, 0 = highest */) {
  reg8(kNvicIpr + irq) = std::uint8_t(priority << 4);  // 4 priority bits on both parts
  reg32(kNvicIser + 4 * (irq / 32)) = 1u << (irq % 32);
}

}  // namespace heli::rt
