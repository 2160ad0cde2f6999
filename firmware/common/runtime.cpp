#include "runtime.hpp"

#include <cstddef>

extern "C" {
// From the linker scripts.
extern std::uint32_t __data_load[], __data_start[], __data_end[];
extern std::uint32_t __bss_start[], __bss_end[];
extern std::uint32_t __stack_bottom[], __stack_top[];
extern void (*__preinit_array_start[])(), (*__preinit_array_end[])();
extern void (*__init_array_start[])(), (*__init_array_end[])();
}

namespace heli::rt {

namespace {
constexpr std::uint32_t kPaint = 0x5AA5C33Cu;
}  // namespace

__attribute__((noinline)) void paint_stack() {
  std::uint32_t* sp;
  __asm volatile("mov %0, sp" : "=r"(sp));
  for (std::uint32_t* p = __stack_bottom; p < sp - 16; ++p) *p = kPaint;
}

void init() {
  // FPU: full access to CP10/CP11 (ARMv7-M B3.2.20), before the first float instruction.
  reg32(kScbCpacr) |= 0xFu << 20;
  dsb();
  isb();
  for (std::uint32_t *src = __data_load, *dst = __data_start; dst < __data_end;) *dst++ = *src++;
  for (std::uint32_t* dst = __bss_start; dst < __bss_end;) *dst++ = 0;
  paint_stack();
  for (auto f = __preinit_array_start; f < __preinit_array_end; ++f) (*f)();
  for (auto f = __init_array_start; f < __init_array_end; ++f) (*f)();
}

// Naked: it changes the stack under its own feet, so it keeps nothing on either.
extern "C" __attribute__((naked, noreturn)) void heli_run_main(void (*)(int)) {
  __asm volatile(
      "mov r4, r0\n"           // `after`, kept in a callee-saved register across main()
      "ldr r0, =__stack_top\n"
      "msr psp, r0\n"
      "mrs r0, control\n"
      "orr r0, r0, #2\n"       // SPSEL: thread mode uses PSP
      "msr control, r0\n"
      "isb\n"
      "bl main\n"
      "blx r4\n"
      "1: b 1b\n");
}

std::uint32_t stack_free_bytes() {
  std::uint32_t n = 0;
  for (const std::uint32_t* p = __stack_bottom; p < __stack_top && *p == kPaint; ++p) n += 4;
  return n;
}

std::uint32_t stack_size_bytes() { return std::uint32_t((__stack_top - __stack_bottom) * 4); }

}  // namespace heli::rt

// Stubs that keep libstdc++'s heap/exception machinery out of the image (the symbol check
// fails the build if malloc, free, _sbrk, __cxa_throw or the unwinder ever get linked).
extern "C" {
// Global objects with destructors register them here; firmware never exits, so ignore them.
int atexit(void (*)()) { return 0; }
void* __dso_handle = nullptr;
[[noreturn]] void __cxa_pure_virtual() {
  for (;;) {
  }
}
}
// Virtual destructors reference the deleting destructor and so operator delete; nothing is ever
// allocated, so these are never called.
void operator delete(void*) noexcept {}
void operator delete(void*, std::size_t) noexcept {}
