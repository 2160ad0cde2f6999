// A typed sample as the CDR bytes DDS puts on the wire (with its 4-byte encapsulation header),
// and the IDL that describes them: what MCAP files and the Foxglove bridge carry
// (message encoding "cdr", schema encoding "omgidl").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "heli/common/topics.hpp"

namespace heli {

// The text of idl/heli.idl, embedded at build time.
const std::string& heli_idl_text();

// Serializes `sample` into `out` (resized; reused between calls). False if it does not fit.
template <class T>
bool cdr_bytes(const T& sample, std::vector<std::uint8_t>& out) {
  static typename topics::Traits<T>::PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload{type.getSerializedSizeProvider(const_cast<T*>(&sample))()};
  if (!type.serialize(const_cast<T*>(&sample), &payload)) return false;
  out.assign(payload.data, payload.data + payload.length);
  return true;
}

// The inverse, for replay and tests.
template <class T>
bool from_cdr_bytes(const std::uint8_t* data, std::size_t size, T& sample) {
  static typename topics::Traits<T>::PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload{static_cast<std::uint32_t>(size)};
  std::copy(data, data + size, payload.data);
  payload.length = std::uint32_t(size);
  return type.deserialize(&payload, &sample);
}

// The registered type name of T, e.g. "heli::msg::Measurement" (the omgidl schema name).
template <class T>
std::string type_name() {
  static typename topics::Traits<T>::PubSubType type;
  return type.getName();
}

}  // namespace heli
