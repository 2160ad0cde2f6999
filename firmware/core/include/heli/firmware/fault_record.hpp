// The record a fault handler leaves for the next boot, in RAM that a reset keeps (.noinit). Power-on
// leaves that RAM random, so a record counts only with its magic and a check word over the fields.
#pragma once

#include <cstdint>
#include <initializer_list>

#include "heli/protocol/protocol.hpp"

namespace heli::fw {

struct FaultRecord {
  std::uint32_t magic;
  proto::FaultReport report;
  std::uint32_t check;
};

constexpr std::uint32_t kFaultRecordMagic = 0x464C5452u;  // "FLTR"

inline std::uint32_t fault_record_check(const FaultRecord& r) {
  const proto::FaultReport& f = r.report;
  std::uint32_t h = 2166136261u ^ r.magic;  // FNV-1a over the fields (not the padding)
  for (const std::uint32_t v : {std::uint32_t(f.exception), f.cfsr, f.hfsr, f.mmfar, f.bfar, f.pc, f.lr, f.xpsr, f.faults})
    h = (h ^ v) * 16777619u;
  return h;
}

inline bool fault_record_valid(const FaultRecord& r) {
  return r.magic == kFaultRecordMagic && r.check == fault_record_check(r);
}

// Stores `report` as the newest record; `faults` counts on from a valid previous record.
inline void fault_record_store(FaultRecord& r, proto::FaultReport report) {
  report.faults = fault_record_valid(r) ? r.report.faults + 1 : 1;
  r.report = report;
  r.magic = kFaultRecordMagic;
  r.check = fault_record_check(r);
}

}  // namespace heli::fw
