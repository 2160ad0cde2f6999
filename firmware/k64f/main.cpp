// FRDM-K64F: the paper's embedded MPC. 120 MHz, PIT0 tick every Ts (FirmwareConfig default
// 50 ms), one Firmware::step() per tick, WFI in between.
#include "../common/fault.hpp"
#include "../common/runtime.hpp"
#include "board_k64f.hpp"
#include "heli/firmware/firmware.hpp"

namespace {
heli::fw::Firmware g_firmware;
heli::k64f::K64fBoard g_board;
}  // namespace

int main() {
  heli::k64f::clock_init();
  // A fault handler reset the board: report its record with every Status until power-off.
  if (heli::fw::fault_record_valid(heli::rt::g_fault_record)) g_firmware.report_fault(heli::rt::g_fault_record.report);
  const heli::fw::FirmwareConfig config;  // MODEL.md defaults
  // On failure the firmware stays disarmed with motors off and still reports its status.
  (void)g_firmware.configure(config);
  g_board.init(config.mpc.Ts);
  g_board.set_motors(0, 0);
  g_board.start_watchdog(config.mpc.Ts);  // from the start-up timeout to max(100 ms, 10 Ts)
  for (;;) {
    g_board.wait_for_tick();
    g_firmware.step(g_board);  // kicks the watchdog first
  }
}
