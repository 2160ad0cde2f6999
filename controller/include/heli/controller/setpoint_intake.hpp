// How a set-point is taken into a schedule, the same for every node that takes them (the
// controller, and the gateway in on-board MPC mode): the checks, the schedule, and the answer on
// heli/setpoint_ack. Host side only (DDS messages, the run's config): not part of the math core.
#pragma once

#include <cmath>
#include <string>

#include "heli.h"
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

}  // namespace heli
