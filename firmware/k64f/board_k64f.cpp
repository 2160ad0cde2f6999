#include "board_k64f.hpp"

#include <initializer_list>

#include "../common/fault.hpp"
#include "../common/runtime.hpp"
#include "config.hpp"
#include "heli/firmware/quadrature.hpp"
#include "heli/firmware/uart_divisor.hpp"
#include "heli/protocol/link_rate.hpp"
#include "mk64f12.hpp"

namespace heli::k64f {
namespace {

// Single-producer single-consumer byte rings between the UART0 interrupt and the main loop.
// Free-running 16-bit indices; only the producer writes head, only the consumer writes tail.
template <std::size_t N>
struct Ring {
  static_assert((N & (N - 1)) == 0 && N < 65536, "power of two");
  std::uint8_t data[N];
  volatile std::uint16_t head = 0, tail = 0;
  std::size_t used() const { return std::uint16_t(head - tail); }
};
Ring<kRxBufferSize> g_rx;
Ring<kTxBufferSize> g_tx;
volatile std::uint32_t g_ticks = 0;
volatile std::uint32_t g_rx_dropped = 0;
std::uint32_t g_tx_fifo_depth = 0;  // 0: FIFOs off, one byte per interrupt
fw::QuadratureDecoder g_pitch_decoder;  // fed by PORTC_IRQHandler, read with interrupts off

bool pin_level(std::uint32_t pdir, const PinMux& p) { return (pdir >> p.pin) & 1u; }

constexpr std::uint32_t kPwmClockHz = kBusClockHz >> kPwmPrescalerShift;
constexpr std::uint32_t kPwmMod = kPwmClockHz / kPwmHz - 1;  // 37499
static_assert(kPwmMod <= 0xFFFF, "FTM counters are 16 bits");
constexpr std::uint32_t kMotorsOffCounts = std::uint32_t(kPwmClockHz / 1'000'000.0 * kPulseMinUs + 0.5);  // 1875

std::uint32_t pulse_counts(float percent) {
  if (!(percent > 0.0f)) percent = 0.0f;  // NaN -> stopped
  if (percent > 100.0f) percent = 100.0f;
  const float us = kPulseMinUs + (kPulseMaxUs - kPulseMinUs) * percent * 0.01f;
  return std::uint32_t(us * (float(kPwmClockHz) * 1e-6f) + 0.5f);
}

static_assert(proto::supported_baud(kBaud), "HELI_BAUD must be one of proto::kBaudRates");
static_assert(fw::uart_divisor(kCoreClockHz, proto::kDefaultBaud).ok, "the default baud rate at 120 MHz");
static_assert(fw::uart_divisor(kCoreClockHz, 115200).sbr == 65 && fw::uart_divisor(kCoreClockHz, 115200).brfa == 3,
              "115200 baud at 120 MHz: SBR 65, BRFA 3 (+0.01 %)");

std::uint32_t fifo_depth(std::uint32_t size_code) { return size_code == 0 ? 1u : 1u << (size_code + 1); }

// UART0 at `baud` (its divisor computed and checked here, at run time); a rate that is not
// accepted or not within 1 % falls back to the default, whose divisor is checked at compile time.
void uart0_init(std::uint32_t baud) {
  fw::UartDivisor d = fw::uart_divisor(kCoreClockHz, baud);
  if (!proto::supported_baud(baud) || !d.ok) {
    baud = proto::kDefaultBaud;
    d = fw::uart_divisor(kCoreClockHz, baud);
  }
  SIM_SCGC4 |= SIM_SCGC4_UART0;
  SIM_SCGC5 |= SIM_SCGC5_PORTB;
  PORTB_PCR(kUartRx.pin) = PORT_PCR_MUX(kUartRx.mux) | PORT_PCR_PE | PORT_PCR_PS;  // pulled up when idle
  PORTB_PCR(kUartTx.pin) = PORT_PCR_MUX(kUartTx.mux);
  UART0_C2 = 0;  // TE = RE = 0 while the baud rate and FIFOs change
  UART0_BDH = std::uint8_t((d.sbr >> 8) & 0x1F);  // BDH is latched by the BDL write
  UART0_BDL = std::uint8_t(d.sbr & 0xFF);
  UART0_C4 = std::uint8_t((UART0_C4 & ~UART_C4_BRFA_MASK) | d.brfa);
  UART0_C1 = 0;  // 8N1
  if (baud >= kFifoBaud) {
    g_tx_fifo_depth = fifo_depth(UART_PFIFO_TXFIFOSIZE(UART0_PFIFO));
    UART0_PFIFO = UART_PFIFO_TXFE | UART_PFIFO_RXFE;
    UART0_CFIFO = UART_CFIFO_TXFLUSH | UART_CFIFO_RXFLUSH;
    UART0_RWFIFO = 1;  // RDRF from the first byte: no byte waits for company
    UART0_TWFIFO = std::uint8_t(g_tx_fifo_depth / 4);  // TDRE once the FIFO is nearly empty
  } else {
    g_tx_fifo_depth = 0;
    UART0_PFIFO = 0;  // one interrupt per byte (11.5 kB/s at 115200)
  }
  UART0_C2 = UART_C2_TE | UART_C2_RE | UART_C2_RIE;
  heli::rt::nvic_enable(k64::kIrqUart0RxTx, 1);
}

void quadrature_init(std::uint32_t ftm) {
  FTM_MODE(ftm) = FTM_MODE_WPDIS | FTM_MODE_FTMEN;
  FTM_SC(ftm) = 0;  // clock off: CNTIN and MOD are written directly
  FTM_CNTIN(ftm) = 0;
  FTM_MOD(ftm) = 0xFFFF;
  FTM_CNT(ftm) = 0;
  FTM_FILTER(ftm) = FTM_FILTER_CH0FVAL(kEncoderFilter) | FTM_FILTER_CH1FVAL(kEncoderFilter);
  FTM_QDCTRL(ftm) = FTM_QDCTRL_PHAFLTREN | FTM_QDCTRL_PHBFLTREN | FTM_QDCTRL_QUADEN;  // phase A/B
  FTM_SC(ftm) = FTM_SC_CLKS(1);  // filters sample on the bus clock
}

// Yaw on FTM2's hardware decoder; pitch on both-edge interrupts of two PORTC pins (highest
// priority, so an edge is read within a few cycles: see tests/test_quadrature.cpp for the margin).
void encoders_init() {
  SIM_SCGC5 |= SIM_SCGC5_PORTB | SIM_SCGC5_PORTC;
  SIM_SCGC6 |= SIM_SCGC6_FTM2;
  SIM_SCGC3 |= SIM_SCGC3_FTM2;  // FTM2's clock gate is in both SCGC3 and SCGC6
  for (const PinMux& p : {kYawPha, kYawPhb}) PORTB_PCR(p.pin) = PORT_PCR_MUX(p.mux) | PORT_PCR_PE | PORT_PCR_PS;
  quadrature_init(FTM2_BASE);
  for (const PinMux& p : {kPitchA, kPitchB})
    PORTC_PCR(p.pin) = PORT_PCR_MUX(p.mux) | PORT_PCR_PE | PORT_PCR_PS | PORT_PCR_IRQC(PORT_PCR_IRQC_EITHER_EDGE);
  PORTC_ISFR = (1u << kPitchA.pin) | (1u << kPitchB.pin);
  const std::uint32_t pdir = GPIOC_PDIR;
  g_pitch_decoder.reset(pin_level(pdir, kPitchA), pin_level(pdir, kPitchB));
  heli::rt::nvic_enable(k64::kIrqPortC, 0);
}

void pwm_init() {
  SIM_SCGC5 |= SIM_SCGC5_PORTC;
  SIM_SCGC6 |= SIM_SCGC6_FTM0;
  PORTC_PCR(kPitchEsc.pin) = PORT_PCR_MUX(kPitchEsc.mux);  // FTM0_CH1
  PORTC_PCR(kYawEsc.pin) = PORT_PCR_MUX(kYawEsc.mux);      // FTM0_CH2
  FTM_MODE(FTM0_BASE) = FTM_MODE_WPDIS;  // FTMEN = 0: CnV writes take effect at the period end
  FTM_SC(FTM0_BASE) = 0;
  FTM_CNTIN(FTM0_BASE) = 0;
  FTM_CNT(FTM0_BASE) = 0;
  FTM_MOD(FTM0_BASE) = kPwmMod;
  for (const int ch : {kPitchEscChannel, kYawEscChannel}) {
    FTM_CnSC(FTM0_BASE, ch) = FTM_CnSC_MSB | FTM_CnSC_ELSB;  // edge-aligned, high-true pulses
    FTM_CnV(FTM0_BASE, ch) = kMotorsOffCounts;               // 1000 us: ESC armed, motor stopped
  }
  FTM_SC(FTM0_BASE) = FTM_SC_CLKS(1) | FTM_SC_PS(kPwmPrescalerShift);
}

void pit_init(double Ts) {
  SIM_SCGC6 |= SIM_SCGC6_PIT;
  PIT_MCR = 0;  // module on (MDIS = 0), keeps running in debug halt
  double counts = Ts * double(kBusClockHz);
  if (counts < 1000.0) counts = 1000.0;
  PIT_TCTRL0 = 0;
  PIT_LDVAL0 = std::uint32_t(counts + 0.5) - 1;
  PIT_TFLG0 = PIT_TFLG_TIF;
  PIT_TCTRL0 = PIT_TCTRL_TIE | PIT_TCTRL_TEN;
  heli::rt::nvic_enable(k64::kIrqPit0, 2);
}

void dwt_init() {
  heli::rt::reg32(heli::rt::kDemcr) |= 1u << 24;  // TRCENA
  heli::rt::reg32(heli::rt::kDwtCyccnt) = 0;
  heli::rt::reg32(heli::rt::kDwtCtrl) |= 1u;      // CYCCNTENA
}

}  // namespace

void clock_init() {
  // FEI (reset: FLL on the slow internal reference, ~21 MHz) -> FBE: MCGOUTCLK = external clock,
  // FLL referenced to it through FRDIV.
  OSC_CR = OSC_CR_ERCLKEN;          // OSCERCLK on; no load capacitors (external clock, not crystal)
  MCG_C7 = MCG_C7 & ~MCG_C7_OSCSEL_MASK;  // OSC0 (EXTAL0 on PTA18, reset pin function)
  MCG_C2 = std::uint8_t((MCG_C2 & ~(MCG_C2_RANGE0_MASK | MCG_C2_HGO0 | MCG_C2_EREFS0)) | MCG_C2_RANGE0(2));
  MCG_C1 = MCG_C1_CLKS(2) | MCG_C1_FRDIV(kFllFrdiv);  // IREFS = 0
  while (MCG_S & MCG_S_IREFST) {
  }
  while ((MCG_S & MCG_S_CLKST_MASK) != MCG_S_CLKST(2)) {
  }
  // FBE -> PBE: PLL from 2.5 MHz, still running from the external clock while it locks.
  MCG_C5 = MCG_C5_PRDIV0(kPllPrdiv);
  MCG_C6 = MCG_C6_PLLS | MCG_C6_VDIV0(kPllVdiv);
  while (!(MCG_S & MCG_S_PLLST)) {
  }
  while (!(MCG_S & MCG_S_LOCK0)) {
  }
  // Dividers before the switch: core /1 = 120, bus /2 = 60, FlexBus /3 = 40, flash /5 = 24 MHz.
  SIM_CLKDIV1 = SIM_CLKDIV1_OUTDIV1(0) | SIM_CLKDIV1_OUTDIV2(1) | SIM_CLKDIV1_OUTDIV3(2) | SIM_CLKDIV1_OUTDIV4(4);
  // PBE -> PEE: MCGOUTCLK = PLL.
  MCG_C1 = MCG_C1_CLKS(0) | MCG_C1_FRDIV(kFllFrdiv);
  while ((MCG_S & MCG_S_CLKST_MASK) != MCG_S_CLKST(3)) {
  }
}

void K64fBoard::init(double Ts) {
  dwt_init();
  uart0_init(kBaud);
  encoders_init();
  pwm_init();
  last_yaw_ = std::uint16_t(FTM_CNT(FTM2_BASE));
  pit_init(Ts);
}

void watchdog_configure(std::uint32_t timeout_ms) {
  heli::rt::disable_irq();  // unlock, then every write within the 256-bus-clock window
  WDOG_UNLOCK = WDOG_UNLOCK_KEY1;
  WDOG_UNLOCK = WDOG_UNLOCK_KEY2;
  __asm volatile("nop\n nop");
  WDOG_TOVALH = std::uint16_t(timeout_ms >> 16);
  WDOG_TOVALL = std::uint16_t(timeout_ms & 0xFFFF);
  WDOG_WINH = 0;
  WDOG_WINL = 0;
  WDOG_PRESC = 0;  // reset value 0x0400 divides by 5: LPO 1 kHz undivided, 1 count = 1 ms
  // LPO source (CLKSRC = 0), runs in wait (WFI) mode, not in stop or debug; no window, no IRQ;
  // ALLOWUPDATE stays set so that main() can re-time it.
  WDOG_STCTRLH = WDOG_STCTRLH_RESERVED8 | WDOG_STCTRLH_WAITEN | WDOG_STCTRLH_ALLOWUPDATE | WDOG_STCTRLH_WDOGEN;
  heli::rt::enable_irq();
}

void K64fBoard::start_watchdog(double Ts) {
  std::uint32_t ms = std::uint32_t(Ts * 1000.0 * kWatchdogTicks + 0.5);
  if (ms < kWatchdogMinTimeoutMs) ms = kWatchdogMinTimeoutMs;
  watchdog_configure(ms);
}

void K64fBoard::kick_watchdog() {
  heli::rt::disable_irq();  // the two refresh writes must be within 20 bus clocks
  WDOG_REFRESH = WDOG_REFRESH_KEY1;
  WDOG_REFRESH = WDOG_REFRESH_KEY2;
  heli::rt::enable_irq();
}

std::uint32_t K64fBoard::wait_for_tick() {
  for (;;) {
    heli::rt::disable_irq();  // check and sleep atomically: WFI still wakes on a pending IRQ
    const std::uint32_t n = g_ticks;
    if (n != 0) {
      g_ticks = 0;
      heli::rt::enable_irq();
      if (n > 1) overruns_ += n - 1;
      return n;
    }
    heli::rt::wfi();
    heli::rt::enable_irq();
  }
}

void K64fBoard::read_encoders(std::int32_t& pitch, std::int32_t& yaw) {
  // FTM2's 16-bit counter extended to 32 bits: valid while < 32768 counts pass between two reads.
  const std::uint16_t y = std::uint16_t(FTM_CNT(FTM2_BASE));
  yaw_ += kYawEncoderSign * std::int16_t(std::uint16_t(y - last_yaw_));
  last_yaw_ = y;
  yaw = yaw_;
  heli::rt::disable_irq();
  pitch = kPitchEncoderSign * g_pitch_decoder.count();
  heli::rt::enable_irq();
}

void K64fBoard::set_motors(float pitch, float yaw) {
  FTM_CnV(FTM0_BASE, kPitchEscChannel) = pulse_counts(pitch);
  FTM_CnV(FTM0_BASE, kYawEscChannel) = pulse_counts(yaw);
}

std::size_t K64fBoard::uart_read(std::uint8_t* data, std::size_t capacity) {
  std::size_t n = 0;
  std::uint16_t tail = g_rx.tail;
  const std::uint16_t head = g_rx.head;
  while (n < capacity && tail != head) data[n++] = g_rx.data[tail++ & (kRxBufferSize - 1)];
  g_rx.tail = tail;
  return n;
}

// A whole frame or nothing: a cut frame would also spoil the next one for the receiver.
std::size_t K64fBoard::uart_write(const std::uint8_t* data, std::size_t length) {
  std::uint16_t head = g_tx.head;
  const std::size_t space = kTxBufferSize - std::uint16_t(head - g_tx.tail);
  const std::size_t n = length <= space ? length : 0;
  for (std::size_t i = 0; i < n; ++i) g_tx.data[head++ & (kTxBufferSize - 1)] = data[i];
  g_tx.head = head;
  if (n != 0) {
    heli::rt::disable_irq();  // the ISR clears TIE when the ring runs empty
    UART0_C2 |= UART_C2_TIE;
    heli::rt::enable_irq();
  }
  return n;
}

fw::Board::Counters K64fBoard::counters() {
  Counters c;
  heli::rt::disable_irq();
  c.encoder_errors = g_pitch_decoder.illegal_transitions();
  c.rx_dropped = g_rx_dropped;
  heli::rt::enable_irq();
  c.tick_overruns = overruns_;
  return c;
}

std::uint32_t K64fBoard::cycles() { return heli::rt::reg32(heli::rt::kDwtCyccnt); }
std::uint32_t K64fBoard::cycles_per_second() { return kCoreClockHz; }

}  // namespace heli::k64f

using namespace heli::k64f;

// Fault path (common/fault.hpp). FTM0 with FTMEN = 0 loads a new CnV at the end of the running
// period: the 1000 us pulse starts within 20 ms. If FTM0 is not clocked yet, the ESC pins are not
// muxed to it either and carry no pulse at all.
void heli::port::motors_off() {
  if (!(SIM_SCGC6 & SIM_SCGC6_FTM0)) return;
  FTM_CnV(FTM0_BASE, kPitchEscChannel) = kMotorsOffCounts;
  FTM_CnV(FTM0_BASE, kYawEscChannel) = kMotorsOffCounts;
}

// Lets two period ends pass (the new value loaded, then one whole motors-off pulse sent), bounded
// in case FTM0 does not run, then resets; the record is reported by the next boot.
void heli::port::after_fault(const heli::proto::FaultReport&) {
  if (SIM_SCGC6 & SIM_SCGC6_FTM0) {
    for (int period = 0; period < 2; ++period) {
      (void)FTM_SC(FTM0_BASE);
      FTM_SC(FTM0_BASE) &= ~FTM_SC_TOF;  // read, then write 0: clears the overflow flag
      for (std::uint32_t n = 0; n < 10'000'000u && !(FTM_SC(FTM0_BASE) & FTM_SC_TOF); ++n) {
      }
    }
  }
  heli::rt::system_reset();
}

namespace {
void rx_push(std::uint8_t byte) {
  const std::uint16_t head = g_rx.head;
  if (std::uint16_t(head - g_rx.tail) < kRxBufferSize) {
    g_rx.data[head & (kRxBufferSize - 1)] = byte;
    g_rx.head = std::uint16_t(head + 1);
  } else {
    g_rx_dropped = g_rx_dropped + 1;  // the decoder sees a broken frame and resynchronises
  }
}
}  // namespace

extern "C" void UART0_RX_TX_IRQHandler() {
  const std::uint8_t s1 = UART0_S1;
  if (s1 & (UART_S1_RDRF | UART_S1_OR | UART_S1_FE | UART_S1_NF | UART_S1_PF)) {
    // Reading S1 then D clears RDRF and the error flags; with the FIFO every waiting byte is read.
    std::uint32_t n = g_tx_fifo_depth != 0 ? UART0_RCFIFO : 1u;
    if (n == 0) n = 1;
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint8_t byte = UART0_D;
      if (i == 0 && (s1 & UART_S1_FE)) continue;  // the errors belong to the oldest byte
      rx_push(byte);
    }
  }
  if ((UART0_C2 & UART_C2_TIE) && (s1 & UART_S1_TDRE)) {
    // Reading S1 (TDRE) then writing D clears TDRE; with the FIFO, fill it up.
    const std::uint32_t room = g_tx_fifo_depth != 0 ? g_tx_fifo_depth - UART0_TCFIFO : 1u;
    for (std::uint32_t i = 0; i < room; ++i) {
      const std::uint16_t tail = g_tx.tail;
      if (tail == g_tx.head) {
        UART0_C2 &= ~UART_C2_TIE;
        break;
      }
      UART0_D = g_tx.data[tail & (kTxBufferSize - 1)];
      g_tx.tail = std::uint16_t(tail + 1);
    }
  }
}

extern "C" void UART0_ERR_IRQHandler() {
  (void)UART0_S1;  // error interrupts are not enabled; clear anything that got here
  (void)UART0_D;
}

// Both pitch encoder pins: clear the flags first, then read the pins, so that an edge after the
// read raises the interrupt again and none is lost.
extern "C" void PORTC_IRQHandler() {
  PORTC_ISFR = PORTC_ISFR;
  const std::uint32_t pdir = GPIOC_PDIR;
  g_pitch_decoder.update(pin_level(pdir, kPitchA), pin_level(pdir, kPitchB));
}

extern "C" void PIT0_IRQHandler() {
  PIT_TFLG0 = PIT_TFLG_TIF;  // write 1 to clear
  g_ticks = g_ticks + 1;
  heli::rt::dsb();  // the flag clear reaches the PIT before the exception returns
}
