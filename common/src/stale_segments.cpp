#include "heli/common/stale_segments.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <system_error>

namespace heli {
namespace {

namespace fs = std::filesystem;

constexpr const char* kDataSharingPrefix = "fast_datasharing_";

// Every file under `dir` that a process visible here maps (the path field of /proc/PID/maps).
std::set<std::string> mapped_files(const std::string& dir) {
  std::set<std::string> mapped;
  const std::string under = fs::path(dir).lexically_normal().string() + "/";
  std::error_code error;
  for (fs::directory_iterator proc("/proc", error), end; !error && proc != end; proc.increment(error)) {
    const std::string pid = proc->path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream maps(proc->path() / "maps");
    for (std::string line; std::getline(maps, line);) {
      const std::size_t path = line.find(under);
      if (path != std::string::npos) mapped.insert(line.substr(path));
    }
  }
  return mapped;
}

}  // namespace

SegmentSweep remove_stale_data_sharing_segments(const std::string& dir, double min_age_s) {
  SegmentSweep sweep;
  const std::set<std::string> mapped = mapped_files(dir);
  const auto now = std::chrono::system_clock::now();
  std::error_code error;
  for (fs::directory_iterator entry(dir, error), end; !error && entry != end; entry.increment(error)) {
    const fs::path path = entry->path().lexically_normal();
    if (path.filename().string().rfind(kDataSharingPrefix, 0) != 0) continue;
    struct stat info {};
    if (stat(path.c_str(), &info) != 0 || info.st_uid != geteuid() || !S_ISREG(info.st_mode)) continue;
    const auto modified = std::chrono::system_clock::from_time_t(info.st_mtime);
    if (now - modified < std::chrono::duration<double>(min_age_s) || mapped.count(path.string()) > 0) continue;
    if (unlink(path.c_str()) != 0) continue;
    ++sweep.removed;
    sweep.bytes += std::uintmax_t(info.st_size);
  }
  return sweep;
}

}  // namespace heli
