// `heli arm` / `heli disarm`: the operator's explicit re-arm after a failsafe (or disarm), for
// the Bullet plant and the board alike, acknowledged by every plant or gateway on the domain.
#pragma once

#include "heli/config/config.hpp"

namespace heli {

// Exit code: 0 when at least one plant or gateway accepted, 1 when none answered within
// `timeout` s, 3 when every answer was a refusal.
int send_arm_request(const Config& config, bool arm, double timeout);

}  // namespace heli
