// Text from a file, as an error message quotes it: bytes other than printable ASCII as \xHH, so a
// binary or garbled file cannot write control sequences to the user's terminal, and at most
// kMessageQuoteLength characters of it.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace heli {

constexpr std::size_t kMessageQuoteLength = 200;

inline std::string message_quote(std::string_view text) {
  std::string out = "'";
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (i == kMessageQuoteLength) return out + "'... (" + std::to_string(text.size()) + " bytes)";
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += char(c);
      continue;
    }
    char hex[5];
    std::snprintf(hex, sizeof hex, "\\x%02x", c);
    out += hex;
  }
  return out + "'";
}

}  // namespace heli
