// The MK64FN1M0VLL12 registers this port uses, with the names and addresses of the K64 Sub-Family
// Reference Manual (K64P144M120SF5RM, Rev. 2). No vendor SDK: only what the port touches.
#pragma once

#include <cstdint>

#define K64_REG8(a) (*reinterpret_cast<volatile std::uint8_t*>(std::uintptr_t(a)))
#define K64_REG16(a) (*reinterpret_cast<volatile std::uint16_t*>(std::uintptr_t(a)))
#define K64_REG32(a) (*reinterpret_cast<volatile std::uint32_t*>(std::uintptr_t(a)))

// --- WDOG (chapter 26), base 0x40052000, 16-bit registers --------------------------------------
#define WDOG_STCTRLH K64_REG16(0x40052000)
#define WDOG_STCTRLL K64_REG16(0x40052002)
#define WDOG_TOVALH K64_REG16(0x40052004)
#define WDOG_TOVALL K64_REG16(0x40052006)
#define WDOG_WINH K64_REG16(0x40052008)
#define WDOG_WINL K64_REG16(0x4005200A)
#define WDOG_REFRESH K64_REG16(0x4005200C)
#define WDOG_UNLOCK K64_REG16(0x4005200E)
#define WDOG_PRESC K64_REG16(0x40052016)
#define WDOG_STCTRLH_WDOGEN 0x0001u
#define WDOG_STCTRLH_CLKSRC 0x0002u  // 0 = LPO (1 kHz), 1 = alternate (bus) clock
#define WDOG_STCTRLH_ALLOWUPDATE 0x0010u
#define WDOG_STCTRLH_WAITEN 0x0080u
#define WDOG_STCTRLH_STOPEN 0x0040u
#define WDOG_STCTRLH_RESERVED8 0x0100u  // reads as 1 (reset value 0x01D3)
#define WDOG_UNLOCK_KEY1 0xC520u
#define WDOG_UNLOCK_KEY2 0xD928u
#define WDOG_REFRESH_KEY1 0xA602u
#define WDOG_REFRESH_KEY2 0xB480u

// --- SIM (chapter 12) --------------------------------------------------------------------------
#define SIM_SOPT2 K64_REG32(0x40048004)
#define SIM_SCGC3 K64_REG32(0x40048030)
#define SIM_SCGC4 K64_REG32(0x40048034)
#define SIM_SCGC5 K64_REG32(0x40048038)
#define SIM_SCGC6 K64_REG32(0x4004803C)
#define SIM_CLKDIV1 K64_REG32(0x40048044)
#define SIM_SCGC3_FTM2 (1u << 24)
#define SIM_SCGC4_UART0 (1u << 10)
#define SIM_SCGC5_PORTA (1u << 9)
#define SIM_SCGC5_PORTB (1u << 10)
#define SIM_SCGC5_PORTC (1u << 11)
#define SIM_SCGC6_PIT (1u << 23)
#define SIM_SCGC6_FTM0 (1u << 24)
#define SIM_SCGC6_FTM2 (1u << 26)
#define SIM_CLKDIV1_OUTDIV1(x) (std::uint32_t(x) << 28)  // core/system clock
#define SIM_CLKDIV1_OUTDIV2(x) (std::uint32_t(x) << 24)  // bus clock
#define SIM_CLKDIV1_OUTDIV3(x) (std::uint32_t(x) << 20)  // FlexBus clock
#define SIM_CLKDIV1_OUTDIV4(x) (std::uint32_t(x) << 16)  // flash clock

// --- PORT (chapter 11): PORTx_PCRn at base + 4n ------------------------------------------------
#define PORTA_PCR(n) K64_REG32(0x40049000 + 4 * (n))
#define PORTB_PCR(n) K64_REG32(0x4004A000 + 4 * (n))
#define PORTC_PCR(n) K64_REG32(0x4004B000 + 4 * (n))
#define PORTC_ISFR K64_REG32(0x4004B0A0)  // interrupt status flags, write 1 to clear
#define PORT_PCR_MUX(x) (std::uint32_t(x) << 8)
#define PORT_PCR_IRQC(x) (std::uint32_t(x) << 16)
#define PORT_PCR_IRQC_EITHER_EDGE 0xBu
#define PORT_PCR_PE (1u << 1)
#define PORT_PCR_PS (1u << 0)  // 1 = pull-up

// --- GPIO (chapter 55) -------------------------------------------------------------------------
#define GPIOC_PDIR K64_REG32(0x400FF090)  // GPIOC base 0x400FF080 + PDIR 0x10

// --- MCG (chapter 25), 8-bit registers ---------------------------------------------------------
#define MCG_C1 K64_REG8(0x40064000)
#define MCG_C2 K64_REG8(0x40064001)
#define MCG_C4 K64_REG8(0x40064003)
#define MCG_C5 K64_REG8(0x40064004)
#define MCG_C6 K64_REG8(0x40064005)
#define MCG_S K64_REG8(0x40064006)
#define MCG_C7 K64_REG8(0x4006400C)
#define MCG_C1_CLKS(x) std::uint8_t((x) << 6)   // 0 FLL/PLL, 1 internal ref, 2 external ref
#define MCG_C1_FRDIV(x) std::uint8_t((x) << 3)  // RANGE0 != 0: 32, 64, ..., 1024, 1280, 1536
#define MCG_C1_IREFS 0x04u
#define MCG_C2_RANGE0(x) std::uint8_t((x) << 4)  // 2 = very high frequency
#define MCG_C2_RANGE0_MASK 0x30u
#define MCG_C2_HGO0 0x08u
#define MCG_C2_EREFS0 0x04u  // 0 = external clock, 1 = crystal oscillator
#define MCG_C5_PRDIV0(x) std::uint8_t(x)   // PLL reference divider = PRDIV0 + 1
#define MCG_C6_PLLS 0x40u
#define MCG_C6_VDIV0(x) std::uint8_t(x)    // VCO multiplier = VDIV0 + 24
#define MCG_S_LOCK0 0x40u
#define MCG_S_PLLST 0x20u
#define MCG_S_IREFST 0x10u
#define MCG_S_CLKST_MASK 0x0Cu
#define MCG_S_CLKST(x) std::uint8_t((x) << 2)  // 0 FLL, 1 internal, 2 external, 3 PLL
#define MCG_C7_OSCSEL_MASK 0x03u             // 0 = OSC0 (EXTAL0)

// --- OSC (chapter 27) --------------------------------------------------------------------------
#define OSC_CR K64_REG8(0x40065000)
#define OSC_CR_ERCLKEN 0x80u

// --- UART0 (chapter 52), 8-bit registers -------------------------------------------------------
#define UART0_BDH K64_REG8(0x4006A000)
#define UART0_BDL K64_REG8(0x4006A001)
#define UART0_C1 K64_REG8(0x4006A002)
#define UART0_C2 K64_REG8(0x4006A003)
#define UART0_S1 K64_REG8(0x4006A004)
#define UART0_D K64_REG8(0x4006A007)
#define UART0_C4 K64_REG8(0x4006A00A)
#define UART0_PFIFO K64_REG8(0x4006A010)
#define UART0_CFIFO K64_REG8(0x4006A011)
#define UART0_TWFIFO K64_REG8(0x4006A013)
#define UART0_TCFIFO K64_REG8(0x4006A014)
#define UART0_RWFIFO K64_REG8(0x4006A015)
#define UART0_RCFIFO K64_REG8(0x4006A016)
#define UART_PFIFO_TXFE 0x80u
#define UART_PFIFO_TXFIFOSIZE(pfifo) (((pfifo) >> 4) & 0x7u)  // 0: 1 word, n > 0: 2^(n+1) words
#define UART_PFIFO_RXFE 0x08u
#define UART_CFIFO_TXFLUSH 0x80u
#define UART_CFIFO_RXFLUSH 0x40u
#define UART_C2_TIE 0x80u
#define UART_C2_RIE 0x20u
#define UART_C2_TE 0x08u
#define UART_C2_RE 0x04u
#define UART_S1_TDRE 0x80u
#define UART_S1_RDRF 0x20u
#define UART_S1_OR 0x08u
#define UART_S1_NF 0x04u
#define UART_S1_FE 0x02u
#define UART_S1_PF 0x01u
#define UART_C4_BRFA_MASK 0x1Fu

// --- FTM0..FTM2 (chapter 40), 32-bit registers -------------------------------------------------
#define FTM0_BASE 0x40038000u
#define FTM2_BASE 0x4003A000u  // NXP's MK64F12.h (0x400B8000 is a second bus alias)
#define FTM_SC(b) K64_REG32((b) + 0x00)
#define FTM_CNT(b) K64_REG32((b) + 0x04)
#define FTM_MOD(b) K64_REG32((b) + 0x08)
#define FTM_CnSC(b, n) K64_REG32((b) + 0x0C + 8 * (n))
#define FTM_CnV(b, n) K64_REG32((b) + 0x10 + 8 * (n))
#define FTM_CNTIN(b) K64_REG32((b) + 0x4C)
#define FTM_MODE(b) K64_REG32((b) + 0x54)
#define FTM_FILTER(b) K64_REG32((b) + 0x78)
#define FTM_QDCTRL(b) K64_REG32((b) + 0x80)
#define FTM_CONF(b) K64_REG32((b) + 0x84)
#define FTM_SC_CLKS(x) (std::uint32_t(x) << 3)  // 1 = system clock (the bus clock for the FTM)
#define FTM_SC_PS(x) std::uint32_t(x)           // prescaler 2^PS
#define FTM_SC_TOF 0x80u                        // timer overflow: the end of a PWM period
#define FTM_CnSC_MSB 0x20u
#define FTM_CnSC_ELSB 0x08u
#define FTM_MODE_WPDIS 0x04u
#define FTM_MODE_FTMEN 0x01u
#define FTM_FILTER_CH0FVAL(x) std::uint32_t(x)
#define FTM_FILTER_CH1FVAL(x) (std::uint32_t(x) << 4)
#define FTM_QDCTRL_PHAFLTREN 0x80u
#define FTM_QDCTRL_PHBFLTREN 0x40u
#define FTM_QDCTRL_QUADEN 0x01u

// --- PIT (chapter 41) --------------------------------------------------------------------------
#define PIT_MCR K64_REG32(0x40037000)
#define PIT_LDVAL0 K64_REG32(0x40037100)
#define PIT_CVAL0 K64_REG32(0x40037104)
#define PIT_TCTRL0 K64_REG32(0x40037108)
#define PIT_TFLG0 K64_REG32(0x4003710C)
#define PIT_MCR_MDIS 0x02u
#define PIT_TCTRL_TIE 0x02u
#define PIT_TCTRL_TEN 0x01u
#define PIT_TFLG_TIF 0x01u

// --- Interrupt numbers (chapter 3.2.2.3, vector = 16 + IRQ) -----------------------------------
namespace k64 {
constexpr int kIrqCount = 86;
constexpr int kIrqUart0RxTx = 31;
constexpr int kIrqUart0Err = 32;
constexpr int kIrqPit0 = 48;
constexpr int kIrqPortC = 61;
}  // namespace k64
