// Shared by the protocol and firmware tests: frames built by hand (any version, id, payload), so
// the decoder's checks can be exercised on frames the encoder refuses to produce.
#pragma once

#include <cstdint>
#include <vector>

#include "heli/protocol/protocol.hpp"

namespace heli::test {

using Bytes = std::vector<std::uint8_t>;

// COBS as in PROTOCOL.md (frames < 254 bytes), with the delimiter.
inline Bytes cobs(const Bytes& raw) {
  Bytes out{0};
  std::size_t code_at = 0;
  for (std::uint8_t b : raw) {
    if (b == 0) {
      out[code_at] = static_cast<std::uint8_t>(out.size() - code_at);
      code_at = out.size();
      out.push_back(0);
    } else {
      out.push_back(b);
    }
  }
  out[code_at] = static_cast<std::uint8_t>(out.size() - code_at);
  out.push_back(0x00);
  return out;
}

// header | payload | crc16 (xor crc_xor, to corrupt it), COBS-encoded.
inline Bytes raw_frame(std::uint8_t version, std::uint8_t id, std::uint16_t seq, const Bytes& payload, int crc_xor = 0) {
  Bytes raw{version, id, static_cast<std::uint8_t>(seq), static_cast<std::uint8_t>(seq >> 8)};
  raw.insert(raw.end(), payload.begin(), payload.end());
  const std::uint16_t crc = static_cast<std::uint16_t>(proto::crc16(raw.data(), raw.size()) ^ crc_xor);
  raw.push_back(static_cast<std::uint8_t>(crc));
  raw.push_back(static_cast<std::uint8_t>(crc >> 8));
  return cobs(raw);
}

}  // namespace heli::test
