// Deleting a DDS participant within a bound (Participant::~Participant).
#pragma once

#include <functional>
#include <string>

namespace heli {

// Runs `deletion` and waits for it: for ever, or, once bound_participant_deletions() was called,
// up to kTeardownPatience on a thread of its own. A deletion still running then is logged (as
// the participant `name`) with its thread's stack, and the process exits with kDeletionHungExit.
void delete_within_patience(const std::function<void()>& deletion, const std::string& name);

}  // namespace heli
