// Deleting a DDS participant within a bound (Participant::~Participant).
#pragma once

#include <spdlog/spdlog.h>

#include <functional>

namespace heli {

// Runs `deletion` on a thread of its own and waits for it: for ever, or, once
// abandon_hung_participant_deletions() was called, up to kTeardownPatience. A deletion still
// running then is logged with its thread's stack and left to run on: false.
bool delete_within_patience(const std::function<void()>& deletion, spdlog::logger& log);

}  // namespace heli
