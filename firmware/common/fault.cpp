#include "fault.hpp"

#include "runtime.hpp"

extern "C" {
extern std::uint32_t __stack_bottom[], __stack_top[], __handler_stack_bottom[], __handler_stack_top[];
}

namespace heli::rt {

__attribute__((section(".noinit"))) fw::FaultRecord g_fault_record;

namespace {
constexpr std::uintptr_t kScbShcsr = 0xE000ED24, kScbCfsr = 0xE000ED28, kScbHfsr = 0xE000ED2C,
                         kScbMmfar = 0xE000ED34, kScbBfar = 0xE000ED38;
constexpr std::uint32_t kCfsrStackErrors = (1u << 4) | (1u << 12);  // MSTKERR, STKERR: no frame was stacked

bool within(std::uintptr_t p, const std::uint32_t* bottom, const std::uint32_t* top) {
  return p >= reinterpret_cast<std::uintptr_t>(bottom) && p + 32 <= reinterpret_cast<std::uintptr_t>(top);
}

// The exception frame (r0-r3, r12, lr, pc, xpsr) can be read only if it was stacked, on one of
// the two stacks (main() on PSP, interrupts on MSP).
bool frame_usable(const std::uint32_t* frame, std::uint32_t cfsr) {
  const auto p = reinterpret_cast<std::uintptr_t>(frame);
  return !(cfsr & kCfsrStackErrors) && (p & 3u) == 0 &&
         (within(p, __stack_bottom, __stack_top) || within(p, __handler_stack_bottom, __handler_stack_top));
}
}  // namespace

void enable_fault_handlers() {
  reg32(kScbShcsr) |= (1u << 16) | (1u << 17) | (1u << 18);  // MEMFAULTENA, BUSFAULTENA, USGFAULTENA
  dsb();
  isb();
}

void system_reset() {
  dsb();
  reg32(kScbAircr) = 0x05FA0004u;  // VECTKEY | SYSRESETREQ
  dsb();
  for (;;) {
  }
}

}  // namespace heli::rt

extern "C" [[noreturn]] __attribute__((used)) void heli_fault(const std::uint32_t* frame) {
  heli::port::motors_off();
  std::uint32_t ipsr;
  __asm volatile("mrs %0, ipsr" : "=r"(ipsr));
  heli::proto::FaultReport r{};
  r.exception = std::uint8_t(ipsr > 255 ? 255 : ipsr);
  r.cfsr = heli::rt::reg32(heli::rt::kScbCfsr);
  r.hfsr = heli::rt::reg32(heli::rt::kScbHfsr);
  r.mmfar = heli::rt::reg32(heli::rt::kScbMmfar);
  r.bfar = heli::rt::reg32(heli::rt::kScbBfar);
  if (heli::rt::frame_usable(frame, r.cfsr)) {
    r.lr = frame[5];
    r.pc = frame[6];
    r.xpsr = frame[7];
  }
  heli::fw::fault_record_store(heli::rt::g_fault_record, r);
  heli::port::after_fault(heli::rt::g_fault_record.report);
}

// The frame pointer is the stack the exception was stacked on (EXC_RETURN bit 2). The handler
// itself runs on the handler stack (MSP), which a main stack overflow does not touch.
extern "C" __attribute__((naked)) void heli_fault_entry() {
  __asm volatile(
      "tst lr, #4\n"
      "ite eq\n"
      "mrseq r0, msp\n"
      "mrsne r0, psp\n"
      "b heli_fault\n");
}
