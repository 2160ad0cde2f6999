// Tiny number formatting for the bare-metal consoles (no printf: newlib's pulls in malloc).
#pragma once

#include <cstdint>

namespace heli::rt {

// Writes v in decimal into out (at least 12 chars); returns the end.
inline char* format_int(char* out, std::int64_t v) {
  char tmp[24];
  int n = 0;
  const bool negative = v < 0;
  std::uint64_t u = negative ? std::uint64_t(-v) : std::uint64_t(v);
  do {
    tmp[n++] = char('0' + u % 10);
    u /= 10;
  } while (u != 0);
  if (negative) *out++ = '-';
  while (n > 0) *out++ = tmp[--n];
  *out = 0;
  return out;
}

// Fixed point with `decimals` digits (|v| < 9e12).
inline char* format_fixed(char* out, double v, int decimals) {
  if (v != v) {
    out[0] = 'n', out[1] = 'a', out[2] = 'n', out[3] = 0;
    return out + 3;
  }
  if (v < 0) {
    *out++ = '-';
    v = -v;
  }
  std::int64_t scale = 1;
  for (int i = 0; i < decimals; ++i) scale *= 10;
  const std::int64_t q = std::int64_t(v * double(scale) + 0.5);
  out = format_int(out, q / scale);
  if (decimals > 0) {
    *out++ = '.';
    std::int64_t frac = q % scale;
    for (std::int64_t d = scale / 10; d > 0; d /= 10) {
      *out++ = char('0' + frac / d);
      frac %= d;
    }
  }
  *out = 0;
  return out;
}

}  // namespace heli::rt
