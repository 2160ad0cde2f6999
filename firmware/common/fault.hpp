// The fault path shared by the K64F and QEMU ports. NMI, HardFault, MemManage, BusFault,
// UsageFault and the default handler of unexpected interrupts all enter heli_fault_entry, which
//   1. drives both ESC outputs to the motors-off pulse (port::motors_off(), first: nothing else is
//      assumed to work),
//   2. records the exception and the fault status registers in .noinit RAM (g_fault_record),
//   3. hands over to port::after_fault(), which resets the board.
// The next boot finds the record and reports it over the protocol (Firmware::report_fault).
#pragma once

#include <cstdint>

#include "heli/firmware/fault_record.hpp"

namespace heli::rt {

extern fw::FaultRecord g_fault_record;  // in .noinit: kept by a reset, not by power-off

// MemManage, BusFault and UsageFault get their own vectors instead of escalating to HardFault.
void enable_fault_handlers();
[[noreturn]] void system_reset();

}  // namespace heli::rt

namespace heli::port {
// Provided by each port. motors_off() runs with the fault unknown: registers only, no stack use
// beyond its frame, no float. after_fault() must not return.
void motors_off();
[[noreturn]] void after_fault(const proto::FaultReport& report);
}  // namespace heli::port

extern "C" void heli_fault_entry();  // the vector of every fault handler
