// heli_qemu.elf: the firmware core on mps2-an386, flying a simulated rig. The Board integrates
// the nonlinear model (1)-(2) with RK4 (heli::rk4_step, 10 sub-steps per tick) between ticks and
// turns the angles into quadrature counts: yaw directly, pitch as pin edges whose interrupt (a
// software-pended stand-in, IRQ 20) feeds the same QuadratureDecoder as on the K64F; SysTick is the
// control tick (Ts of FirmwareConfig).
//
//   host over UART0:  qemu-system-arm -M mps2-an386 -display none -serial pty -kernel heli_qemu.elf
//                     (QEMU prints the /dev/pts/N to open at 115200 8N1; the protocol frames flow)
//   scripted host:    ... -serial stdio -semihosting-config enable=on,target=native
//                     -icount shift=0,sleep=off -append selftest
//                     (Arm in on-board MPC mode, set-point steps, a readable trace; exits 0 if the
//                     rig reached the set-points, 1 if not)
//   decoder test:     ... -append decoder: the pitch decoder through the pin-interrupt stand-in at
//                     the fastest pitch swing (decoder_test() below)
//   fault test:       ... -append "fault hardfault" (or "fault nmi", "fault stack"), without -no-reboot: a deliberate
//                     fault, the reset, and the second boot's checks (fault_test() below)
#include <cmath>
#include <cstring>

#include "../common/fault.hpp"
#include "../common/format.hpp"
#include "../common/runtime.hpp"
#include "heli/firmware/firmware.hpp"
#include "heli/firmware/quadrature.hpp"
#include "heli/model/nonlinear_model.hpp"
#include "mps2.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kPitchStop = 0.6981317007977318;  // rad, mechanical stops (as the Bullet rig)

template <std::size_t N>
struct Ring {
  std::uint8_t data[N];
  volatile std::uint16_t head = 0, tail = 0;
};
Ring<256> g_rx;  // UART0 -> firmware
Ring<1024> g_tx;  // firmware -> UART0
volatile std::uint32_t g_ticks = 0;

// The pitch encoder as on the K64F: two pins whose edges raise an interrupt that feeds the software
// decoder. g_pins stands in for the GPIO input register (bit 1 = A, bit 0 = B).
volatile std::uint32_t g_pins = 0;
heli::fw::QuadratureDecoder g_pitch_decoder;
volatile std::uint32_t g_pin_interrupts = 0;
std::uint32_t pins_at(std::int32_t n) {
  static constexpr std::uint8_t kCycle[4] = {0b00, 0b10, 0b11, 0b01};  // A leads B for +1
  return kCycle[std::uint32_t(n) & 3u];
}

void uart_pump_tx() {
  while (g_tx.tail != g_tx.head && !(heli::rt::reg32(heli::mps2::kUartState) & heli::mps2::kStateTxFull)) {
    heli::rt::reg32(heli::mps2::kUartData) = g_tx.data[g_tx.tail % sizeof g_tx.data];
    g_tx.tail = std::uint16_t(g_tx.tail + 1);
  }
}

class SimBoard final : public heli::fw::Board {
 public:
  SimBoard(const heli::RigParameters& p, double Ts, int counts_per_rev, bool uart)
      : params_(p), Ts_(Ts), counts_per_rad_(counts_per_rev / (2 * kPi)), uart_(uart) {}

  // The rig moves over one sample with the motor signals of the last set_motors().
  void advance() {
    constexpr int kSubsteps = 10;
    for (int i = 0; i < kSubsteps; ++i) {
      x_ = heli::rk4_step(params_, x_, u_, Ts_ / kSubsteps);
      if (x_.theta < -kPitchStop || x_.theta > kPitchStop) {  // inelastic stop
        x_.theta = x_.theta < 0 ? -kPitchStop : kPitchStop;
        x_.theta_dot = 0;
      }
      make_pitch_edges();
    }
  }
  // The encoder's count from the rig's angle, and the decoder's: equal unless an edge was lost.
  std::int32_t pitch_true_counts() const { return std::int32_t(std::floor(x_.theta * counts_per_rad_)); }
  const heli::RigState& rig() const { return x_; }
  const std::uint8_t* sent() const { return sent_; }
  std::size_t sent_size() const { return sent_size_; }

  // Host -> firmware bytes of the scripted host.
  std::size_t inject(const std::uint8_t* data, std::size_t n) {
    n = n < sizeof injected_ - injected_size_ ? n : sizeof injected_ - injected_size_;
    std::memcpy(injected_ + injected_size_, data, n);
    injected_size_ += n;
    return n;
  }

  void read_encoders(std::int32_t& pitch, std::int32_t& yaw) override {
    heli::rt::disable_irq();
    pitch = g_pitch_decoder.count();
    heli::rt::enable_irq();
    yaw = std::int32_t(std::floor(x_.psi * counts_per_rad_));
  }
  void set_motors(float pitch, float yaw) override {
    u_ = {pitch, yaw};
    heli::mps2::g_esc_pulse_us[0] = std::uint32_t(heli::mps2::kEscOffUs + 10.0f * pitch + 0.5f);  // 1000..2000 us
    heli::mps2::g_esc_pulse_us[1] = std::uint32_t(heli::mps2::kEscOffUs + 10.0f * yaw + 0.5f);
  }
  std::size_t uart_read(std::uint8_t* data, std::size_t capacity) override {
    std::size_t n = 0;
    if (uart_) {
      while (n < capacity && g_rx.tail != g_rx.head) {
        data[n++] = g_rx.data[g_rx.tail % sizeof g_rx.data];
        g_rx.tail = std::uint16_t(g_rx.tail + 1);
      }
      return n;
    }
    n = capacity < injected_size_ ? capacity : injected_size_;
    std::memcpy(data, injected_, n);
    std::memmove(injected_, injected_ + n, injected_size_ - n);
    injected_size_ -= n;
    return n;
  }
  std::size_t uart_write(const std::uint8_t* data, std::size_t length) override {
    if (!uart_) {  // the scripted host reads what the firmware sent from here
      for (std::size_t i = 0; i < length && sent_size_ < sizeof sent_; ++i) sent_[sent_size_++] = data[i];
      return length;
    }
    if (length > sizeof g_tx.data - std::uint16_t(g_tx.head - g_tx.tail)) return 0;  // a whole frame or nothing
    std::size_t n = 0;
    while (n < length) {
      g_tx.data[g_tx.head % sizeof g_tx.data] = data[n++];
      g_tx.head = std::uint16_t(g_tx.head + 1);
    }
    heli::rt::disable_irq();
    uart_pump_tx();  // the TX interrupt sends the rest
    heli::rt::enable_irq();
    return n;
  }
  std::uint32_t cycles() override {  // SysTick position within the tick plus whole ticks
    const std::uint32_t reload = heli::rt::reg32(heli::rt::kSysTickRvr) + 1;
    return g_ticks * reload + (reload - 1 - heli::rt::reg32(heli::rt::kSysTickCvr));
  }
  std::uint32_t cycles_per_second() override { return heli::mps2::kSysClockHz; }
  void kick_watchdog() override {}
  Counters counters() override {
    Counters c;
    heli::rt::disable_irq();
    c.encoder_errors = g_pitch_decoder.illegal_transitions();
    heli::rt::enable_irq();
    return c;
  }

 private:
  // One pin change and one interrupt per count the pitch moved since the last call.
  void make_pitch_edges() {
    const std::int32_t target = pitch_true_counts();
    while (edge_count_ != target) {
      edge_count_ += target > edge_count_ ? 1 : -1;
      g_pins = pins_at(edge_count_);
      heli::mps2::pend_irq(heli::mps2::kPinEdgeIrq);
    }
  }

  heli::RigParameters params_;
  double Ts_, counts_per_rad_;
  bool uart_;
  heli::RigState x_{};
  heli::MotorSignals u_{0, 0};
  std::uint8_t injected_[256];
  std::size_t injected_size_ = 0;
  std::int32_t edge_count_ = 0;  // the rig starts at theta = 0: count 0, pins 00
  std::uint8_t sent_[2048];
  std::size_t sent_size_ = 0;
};

heli::fw::Firmware g_firmware;

void print(const char* s) { heli::mps2::uart_puts(s); }
void print_fixed(double v, int d) {
  char b[40];
  heli::rt::format_fixed(b, v, d);
  print(b);
}

void send(SimBoard& board, heli::proto::Message m, std::uint16_t& seq) {
  m.seq = seq++;
  std::uint8_t frame[heli::proto::kMaxFrame];
  board.inject(frame, heli::proto::encode_frame(m, frame, sizeof frame));
}

// One pin change and its interrupt: the pitch encoder moving one count.
void pitch_edge(std::int32_t n) {
  g_pins = pins_at(n);
  heli::mps2::pend_irq(heli::mps2::kPinEdgeIrq);
}

// The decoder at the highest edge rate the pitch axis can produce: full thrust from the lower stop
// to the upper one with Quanser's inertia (J_eq_p = 0.0384), as tests/test_quadrature.cpp does on
// the host; every count crossed is an edge through the pin-interrupt stand-in. Then the cost of one
// edge (pend, interrupt, decode) in instructions, against the closest edges of that swing.
int decoder_test(int counts_per_rev) {
  heli::RigParameters p;
  p.J_eq_p = 0.0384;
  heli::RigState x{};
  x.theta = -kPitchStop;
  const double counts_per_rad = counts_per_rev / (2 * kPi);
  const std::int32_t n0 = std::int32_t(std::floor(x.theta * counts_per_rad));
  std::int32_t n = n0;
  g_pins = pins_at(n);
  g_pitch_decoder.reset(g_pins & 2u, g_pins & 1u);
  const std::uint32_t interrupts_before = g_pin_interrupts;
  double peak_rate = 0, t = 0;
  const double h = 1e-4;
  while (x.theta < kPitchStop && t < 5) {
    x = heli::rk4_step(p, x, {100.0, 0.0}, h);
    t += h;
    peak_rate = std::fmax(peak_rate, std::fabs(x.theta_dot));
    const std::int32_t target = std::int32_t(std::floor(x.theta * counts_per_rad));
    while (n != target) pitch_edge(n += target > n ? 1 : -1);
  }
  const std::uint32_t edges = g_pin_interrupts - interrupts_before;
  const bool exact = g_pitch_decoder.count() == n - n0 && g_pitch_decoder.illegal_transitions() == 0 && edges > 100;
  // 1000 edges back and forth, timed: what one edge costs the core.
  heli::mps2::systick_free_running();
  const std::uint32_t start = heli::mps2::systick_now();
  for (int i = 0; i < 1000; ++i) pitch_edge(n += (i & 1) ? -1 : 1);
  const std::uint32_t per_edge = 40 * heli::mps2::systick_elapsed(start, heli::mps2::systick_now()) / 1000;
  const double closest_edges_us = 1e6 / (peak_rate * counts_per_rad);
  print("pitch decoder, fastest swing: ");
  print_fixed(peak_rate, 2);
  print(" rad/s peak, ");
  print_fixed(edges, 0);
  print(" edges, count ");
  print_fixed(g_pitch_decoder.count(), 0);
  print(" (encoder ");
  print_fixed(n - n0, 0);
  print("), illegal transitions ");
  print_fixed(g_pitch_decoder.illegal_transitions(), 0);
  print("\r\none edge: ");
  print_fixed(per_edge, 0);
  print(" instructions (pend, interrupt, decode); edges at least ");
  print_fixed(closest_edges_us, 0);
  print(" us apart\r\n");
  print(exact ? "RESULT: PASS\r\n" : "RESULT: FAIL\r\n");
  return exact ? 0 : 1;
}

enum class DeliberateFault { hardfault, nmi, stack_overflow };

// The fault test, over two boots. Boot 1 (no fault record): arm, drive the motors at 40 %, then a
// deliberate HardFault (SVC with interrupts masked cannot be taken: it escalates), NMI (pended by
// software) or main-stack overflow (the main stack pointer moved into memory the AN386 does not
// have, 0x24000000, as an overflow below the K64F's SRAM_L does: a BusFault whose frame cannot be
// stacked either, handled on the handler stack). The fault path turns the ESC outputs off, records
// the fault and resets. Boot 2 (a record): the ESC outputs must still be at the off pulse the
// handler left, the record must name the deliberate exception, and the firmware must send it as a
// FaultReport frame after its Status.
int fault_test(SimBoard& board, DeliberateFault kind, bool faulted, const std::uint32_t esc_at_boot[2]) {
  const bool nmi = kind == DeliberateFault::nmi;
  const std::uint8_t expected = nmi ? 2 : kind == DeliberateFault::hardfault ? 3 : 5;
  std::uint16_t seq = 0;
  if (!faulted) {
    print(nmi ? "fault test, boot 1: motors at 40 %, then an NMI\r\n"
              : kind == DeliberateFault::hardfault ? "fault test, boot 1: motors at 40 %, then a HardFault\r\n"
                                                   : "fault test, boot 1: motors at 40 %, then a main-stack overflow\r\n");
    heli::proto::Message m{};
    m.id = heli::proto::MsgId::arm;
    m.arm.mode = heli::proto::Mode::host_control;
    send(board, m, seq);
    for (int k = 0; k < 10; ++k) {
      m.id = heli::proto::MsgId::motor_command;
      m.motor_command = {std::uint32_t(k), 40.0f, 40.0f, 0, {}};  // taken in the tick it is sent: no plan needed
      send(board, m, seq);
      g_firmware.step(board);
    }
    print("ESC outputs before the fault ");
    print_fixed(heli::mps2::g_esc_pulse_us[0], 0);
    print(" us / ");
    print_fixed(heli::mps2::g_esc_pulse_us[1], 0);
    print(" us\r\n");
    if (nmi) {
      heli::rt::reg32(0xE000ED04) = 1u << 31;  // ICSR.NMIPENDSET
    } else if (kind == DeliberateFault::hardfault) {
      __asm volatile("cpsid i\n svc 0" ::: "memory");
    } else {
      __asm volatile("ldr r0, =0x24000020\n msr psp, r0\n isb\n push {r0-r3}" ::: "r0", "memory");
    }
    print("RESULT: FAIL (no fault taken)\r\n");
    return 1;
  }
  print("fault test, boot 2: ESC outputs at boot ");
  print_fixed(esc_at_boot[0], 0);
  print(" us / ");
  print_fixed(esc_at_boot[1], 0);
  print(" us, fault record: exception ");
  const heli::proto::FaultReport& record = heli::rt::g_fault_record.report;
  print_fixed(record.exception, 0);
  print(", faults ");
  print_fixed(record.faults, 0);
  print(", CFSR 0x");
  char hex[9];
  for (int i = 0; i < 8; ++i) hex[i] = "0123456789ABCDEF"[(record.cfsr >> (28 - 4 * i)) & 0xF];
  hex[8] = 0;
  print(hex);
  print("\r\n");
  for (int k = 0; k < 3; ++k) g_firmware.step(board);  // the first step sends a Status (boot)
  heli::proto::FrameDecoder decoder;
  heli::proto::Message m{};
  bool reported = false;
  for (std::size_t i = 0; i < board.sent_size(); ++i) {
    if (!decoder.push(board.sent()[i], m) || m.id != heli::proto::MsgId::fault_report) continue;
    reported = m.fault_report.exception == record.exception && m.fault_report.cfsr == record.cfsr &&
               m.fault_report.hfsr == record.hfsr && m.fault_report.pc == record.pc && m.fault_report.faults == 1;
  }
  print("FaultReport frame on the UART: ");
  print(reported ? "yes" : "no");
  print("\r\n");
  const bool ok = esc_at_boot[0] == heli::mps2::kEscOffUs && esc_at_boot[1] == heli::mps2::kEscOffUs &&
                  record.exception == expected && record.faults == 1 && reported;
  print(ok ? "RESULT: PASS\r\n" : "RESULT: FAIL\r\n");
  return ok ? 0 : 1;
}

}  // namespace

extern "C" void SysTick_Handler() { g_ticks = g_ticks + 1; }

extern "C" void PinEdge_IRQHandler() {
  const std::uint32_t pins = g_pins;
  g_pitch_decoder.update(pins & 2u, pins & 1u);
  g_pin_interrupts = g_pin_interrupts + 1;
}

extern "C" void UART0_IRQHandler() {
  while (heli::rt::reg32(heli::mps2::kUartState) & heli::mps2::kStateRxFull) {
    const std::uint8_t byte = std::uint8_t(heli::rt::reg32(heli::mps2::kUartData));
    if (std::uint16_t(g_rx.head - g_rx.tail) < sizeof g_rx.data) {
      g_rx.data[g_rx.head % sizeof g_rx.data] = byte;
      g_rx.head = std::uint16_t(g_rx.head + 1);
    }
  }
  uart_pump_tx();
  heli::rt::reg32(heli::mps2::kUartIntStatus) = 0xF;  // write 1 to clear
}

int main() {
  // What the last fault handler left on the ESC outputs, before anything drives them.
  const std::uint32_t esc_at_boot[2] = {heli::mps2::g_esc_pulse_us[0], heli::mps2::g_esc_pulse_us[1]};
  char cmdline[128] = {};
  const bool have_cmdline = heli::mps2::cmdline(cmdline, sizeof cmdline);
  const bool selftest = have_cmdline && std::strstr(cmdline, "selftest");
  const bool fault_hardfault = have_cmdline && std::strstr(cmdline, "fault hardfault");
  const bool fault_nmi = have_cmdline && std::strstr(cmdline, "fault nmi");
  const bool fault_stack = have_cmdline && std::strstr(cmdline, "fault stack");
  const bool decoder = have_cmdline && std::strstr(cmdline, "decoder");
  const bool scripted = selftest || fault_hardfault || fault_nmi || fault_stack || decoder;
  heli::mps2::uart_init(!scripted);
  // A fault handler reset the board: report its record with every Status until power-off.
  const bool faulted = heli::fw::fault_record_valid(heli::rt::g_fault_record);
  if (faulted) g_firmware.report_fault(heli::rt::g_fault_record.report);

  const heli::fw::FirmwareConfig config;
  heli::mps2::systick_free_running();  // under -icount shift=0: 1 count = 40 instructions
  const std::uint32_t configure_start = heli::mps2::systick_now();
  if (!g_firmware.configure(config)) {
    print("configure failed\r\n");
    return 2;
  }
  // What the K64F's start-up watchdog timeout must cover (with clock_init()): the MPC built in double.
  const std::uint32_t configure_instructions = 40 * heli::mps2::systick_elapsed(configure_start, heli::mps2::systick_now());
  static SimBoard board(config.model, config.mpc.Ts, config.encoder_counts_per_rev, !scripted);
  g_pitch_decoder.reset(false, false);
  heli::rt::nvic_enable(heli::mps2::kPinEdgeIrq, 0);
  if (decoder) return decoder_test(config.encoder_counts_per_rev);
  if (fault_hardfault || fault_nmi || fault_stack)
    return fault_test(board,
                      fault_nmi ? DeliberateFault::nmi
                                : fault_hardfault ? DeliberateFault::hardfault : DeliberateFault::stack_overflow,
                      faulted, esc_at_boot);
  if (!scripted) {
    heli::rt::nvic_enable(0, 1);
    heli::rt::nvic_enable(1, 1);
    heli::rt::nvic_enable(12, 1);
  }
  heli::rt::reg32(heli::rt::kSysTickRvr) = std::uint32_t(config.mpc.Ts * heli::mps2::kSysClockHz + 0.5) - 1;
  heli::rt::reg32(heli::rt::kSysTickCvr) = 0;
  heli::rt::reg32(heli::rt::kSysTickCsr) = 0x7;  // core clock, interrupt, enable

  // Scripted host: arm in on-board MPC mode, then set-point steps; one set-point per tick keeps
  // the link alive.
  struct Phase {
    double until, theta, psi;
  };
  const Phase script[] = {{4, 0.0, 0.0}, {12, 0.2, 0.0}, {20, 0.2, 0.5}};
  const double duration = script[2].until;
  std::uint16_t seq = 0;
  std::uint32_t k = 0, handled = 0;
  if (selftest) {
    print("heli_qemu selftest: Firmware::configure() took ");
    print_fixed(configure_instructions, 0);
    print(" instructions\r\non-board MPC flying the RK4 rig\r\n   t   theta     psi   state\r\n");
  }
  for (;;) {
    heli::rt::disable_irq();
    while (g_ticks == handled) {
      heli::rt::wfi();
      heli::rt::enable_irq();
      heli::rt::disable_irq();
    }
    handled = g_ticks;
    heli::rt::enable_irq();

    board.advance();
    const double t = k * config.mpc.Ts;
    if (selftest) {
      heli::proto::Message m{};
      if (k == 1) {
        m.id = heli::proto::MsgId::arm;
        m.arm.mode = heli::proto::Mode::onboard_mpc;
        send(board, m, seq);
      } else if (k > 1) {
        const Phase* ph = &script[0];
        while (t >= ph->until && ph < script + 2) ++ph;
        m.id = heli::proto::MsgId::setpoint;
        m.setpoint = {float(ph->theta), float(ph->psi)};
        send(board, m, seq);
      }
    }
    g_firmware.step(board);
    ++k;
    if (!selftest) continue;
    if (k % 20 == 0) {
      print_fixed(t, 1);
      print("  ");
      print_fixed(board.rig().theta, 4);
      print("  ");
      print_fixed(board.rig().psi, 4);
      print("   ");
      print_fixed(double(int(g_firmware.state())), 0);
      print("\r\n");
    }
    if (t >= duration) {
      const double e_theta = std::fabs(board.rig().theta - script[2].theta);
      const double e_psi = std::fabs(board.rig().psi - script[2].psi);
      const bool decoded = g_pitch_decoder.count() == board.pitch_true_counts() &&
                           g_pitch_decoder.illegal_transitions() == 0 && g_pin_interrupts > 0;
      const bool ok = g_firmware.state() == heli::proto::BoardState::running && e_theta < 0.03 && e_psi < 0.05 && decoded;
      print("pitch decoder (pin-interrupt stand-in): ");
      print_fixed(double(g_pin_interrupts), 0);
      print(" edges, count ");
      print_fixed(double(g_pitch_decoder.count()), 0);
      print(" (encoder ");
      print_fixed(double(board.pitch_true_counts()), 0);
      print("), illegal transitions ");
      print_fixed(double(g_pitch_decoder.illegal_transitions()), 0);
      print("\r\n");
      print("final error theta ");
      print_fixed(e_theta, 4);
      print(" rad, psi ");
      print_fixed(e_psi, 4);
      print(" rad; stack used ");
      print_fixed(double(heli::rt::stack_size_bytes() - heli::rt::stack_free_bytes()), 0);
      print(ok ? " B\r\nRESULT: PASS\r\n" : " B\r\nRESULT: FAIL\r\n");
      return ok ? 0 : 1;
    }
  }
}
