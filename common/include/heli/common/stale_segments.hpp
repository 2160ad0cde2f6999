// Fast DDS data-sharing segments left in /dev/shm by writers that are gone. A writer's segment
// (fast_datasharing_<GUID>_<entity>, one per writer, megabytes with heli's 8192-sample histories)
// is unlinked when the writer is deleted, so a node killed by a signal leaves its own for good:
// a GUID is never used again, and Fast DDS 2.9 neither reclaims them nor lets `fastdds shm clean`
// find them. Shared-memory ports (fastrtps_port*) are not touched: Fast DDS reclaims a dead
// port when its number is next used, under a named mutex that a sweep must not race.
#pragma once

#include <cstdint>
#include <string>

namespace heli {

struct SegmentSweep {
  int removed = 0;
  std::uintmax_t bytes = 0;
};

// Removes from `dir` each data-sharing segment that this user owns, that is at least `min_age_s`
// old (a writer maps its segment right after creating it), and that no process this user can see
// maps (/proc/PID/maps): a live writer always maps its own.
SegmentSweep remove_stale_data_sharing_segments(const std::string& dir = "/dev/shm", double min_age_s = 2.0);

}  // namespace heli
