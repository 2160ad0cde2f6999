// How a set-point is taken into a schedule, the same for every node that takes them (the
// controller, and the gateway in on-board MPC mode): the checks, the schedule, and the answer on
// heli/setpoint_ack. Host side only (DDS messages, the run's config): not part of the math core.
#pragma once

#include <spdlog/spdlog.h>

#include <cmath>
#include <string>

#include "heli.h"
#include "heli/common/dds.hpp"
#include "heli/config/config.hpp"
#include "heli/controller/setpoint_schedule.hpp"

namespace heli {

// Adds `s` to `schedule` unless its stamp or value is invalid or the schedule is full: "" when
// it was taken, else why not.
inline std::string take_setpoint(const msg::SetPoint& s, const SetpointLimits& limits, SetpointSchedule& schedule) {
  if (!(std::isfinite(s.stamp()) && s.stamp() >= 0)) return "stamp " + std::to_string(s.stamp()) + " is not a finite time >= 0";
  if (std::string why = check_setpoint(s.theta(), s.psi(), limits); !why.empty()) return why;
  if (!schedule.add({s.stamp(), s.theta(), s.psi()}, s.index(), s.count()))
    return "schedule full: " + std::to_string(SetpointSchedule::kCapacity) + " set-points pending";
  return "";
}

// The answer to `s`: accepted when `why` is empty, echoing `s` so that its sender knows it.
inline msg::SetpointAck setpoint_ack(const msg::SetPoint& s, const std::string& why) {
  msg::SetpointAck a;
  a.stamp(s.stamp());
  a.theta(s.theta());
  a.psi(s.psi());
  a.index(s.index());
  a.count(s.count());
  a.accepted(why.empty());
  a.reason(why.substr(0, 128));
  return a;
}

// Takes every set-point that `reader` holds into `schedule` and answers each on `answers`,
// naming it; a refused one is logged as well.
inline void take_setpoints(AnyDurabilityReader<msg::SetPoint>& reader, Writer<msg::SetpointAck>& answers,
                           const SetpointLimits& limits, SetpointSchedule& schedule, spdlog::logger& log) {
  msg::SetPoint s;
  fdds::SampleInfo info;
  while (reader.take(s, info)) {
    const std::string why = take_setpoint(s, limits, schedule);
    if (!why.empty()) log.error("rejected set-point (theta {}, psi {}, from t = {} s): {}", s.theta(), s.psi(), s.stamp(), why);
    answers.reply(setpoint_ack(s, why), info.sample_identity);
  }
}

}  // namespace heli
