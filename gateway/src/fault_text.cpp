#include <cstdio>

#include "heli/gateway/gateway.hpp"

namespace heli {
namespace {

const char* exception_name(unsigned n) {
  switch (n) {
    case 2: return "NMI";
    case 3: return "HardFault";
    case 4: return "MemManage";
    case 5: return "BusFault";
    case 6: return "UsageFault";
    default: return n >= 16 ? "unexpected interrupt" : "unexpected exception";
  }
}

// The set bits of a status register by their ARMv7-M names.
std::string flags(std::uint32_t value, const char* const names[32]) {
  std::string out;
  for (int bit = 0; bit < 32; ++bit) {
    if (!(value & (1u << bit)) || !names[bit]) continue;
    if (!out.empty()) out += ' ';
    out += names[bit];
  }
  return out.empty() ? "-" : out;
}

}  // namespace

std::string describe_fault(const proto::FaultReport& f) {
  static const char* const cfsr[32] = {"IACCVIOL",  "DACCVIOL", nullptr,  "MUNSTKERR", "MSTKERR",   "MLSPERR", nullptr,
                                       "MMARVALID", "IBUSERR",  "PRECISERR", "IMPRECISERR", "UNSTKERR", "STKERR",
                                       "LSPERR",    nullptr,    "BFARVALID", "UNDEFINSTR", "INVSTATE", "INVPC", "NOCP",
                                       nullptr,     nullptr,    nullptr,    nullptr,     "UNALIGNED", "DIVBYZERO"};
  static const char* const hfsr[32] = {nullptr, "VECTTBL", nullptr, nullptr, nullptr, nullptr, nullptr, nullptr,
                                       nullptr, nullptr,   nullptr, nullptr, nullptr, nullptr, nullptr, nullptr,
                                       nullptr, nullptr,   nullptr, nullptr, nullptr, nullptr, nullptr, nullptr,
                                       nullptr, nullptr,   nullptr, nullptr, nullptr, nullptr, "FORCED", "DEBUGEVT"};
  char text[160];
  std::snprintf(text, sizeof text, "%s (exception %u) at pc 0x%08X, lr 0x%08X; CFSR 0x%08X [", exception_name(f.exception),
                unsigned(f.exception), unsigned(f.pc), unsigned(f.lr), unsigned(f.cfsr));
  std::string out = text + flags(f.cfsr, cfsr);
  std::snprintf(text, sizeof text, "], HFSR 0x%08X [", unsigned(f.hfsr));
  out += text + flags(f.hfsr, hfsr);
  std::snprintf(text, sizeof text, "], MMFAR 0x%08X, BFAR 0x%08X; %u fault reset(s) since power-on", unsigned(f.mmfar),
                unsigned(f.bfar), unsigned(f.faults));
  return out + text;
}

std::string diagnostics_growth(const proto::Diagnostics& before, const proto::Diagnostics& now) {
  const struct {
    std::uint32_t before, now;
    const char* what;
  } counters[] = {{before.encoder_errors, now.encoder_errors, "encoder errors (illegal quadrature transitions)"},
                  {before.tick_overruns, now.tick_overruns, "tick overruns"},
                  {before.rx_dropped, now.rx_dropped, "bytes in dropped"},
                  {before.tx_dropped, now.tx_dropped, "frames out dropped"},
                  {before.plan_samples, now.plan_samples, "samples flown on the plan (their command was missing)"}};
  std::string out;
  for (const auto& c : counters) {
    if (c.now <= c.before) continue;  // equal, or the board restarted and counts from 0 again
    if (!out.empty()) out += ", ";
    out += "+" + std::to_string(c.now - c.before) + " " + c.what;
  }
  return out;
}

}  // namespace heli
