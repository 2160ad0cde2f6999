#include "heli/monitor/cdr.hpp"

#include "heli_idl_text.hpp"

namespace heli {

const std::string& heli_idl_text() {
  static const std::string text = kHeliIdlText;
  return text;
}

}  // namespace heli
