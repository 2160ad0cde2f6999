// The sweep of data-sharing segments that dead writers left: it removes exactly the old, unmapped
// ones of heli's naming, and keeps a segment that a process maps, a fresh one and other files.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "heli/common/stale_segments.hpp"

namespace heli {
namespace {

namespace fs = std::filesystem;

// A file of `size` bytes at `path`, last modified `age_s` ago.
void make_segment(const fs::path& path, std::size_t size, double age_s) {
  std::ofstream(path) << std::string(size, 'x');
  const timespec times[2] = {{time(nullptr) - time_t(age_s), 0}, {time(nullptr) - time_t(age_s), 0}};
  ASSERT_EQ(utimensat(AT_FDCWD, path.c_str(), times, 0), 0) << path;
}

TEST(StaleSegments, RemovesOnlyOldUnmappedDataSharingSegments) {
  const fs::path dir = fs::temp_directory_path() / ("heli-stale-segments-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path stale = dir / "fast_datasharing_01.0f.78.fd.11.22.33.44.00.00.00.00_0.0.3.3";
  const fs::path mapped = dir / "fast_datasharing_01.0f.78.fd.55.66.77.88.00.00.00.00_0.0.3.3";
  const fs::path fresh = dir / "fast_datasharing_01.0f.78.fd.99.aa.bb.cc.00.00.00.00_0.0.3.3";
  const fs::path port = dir / "fastrtps_port7413";
  make_segment(stale, 5000, 60);
  make_segment(mapped, 4096, 60);
  make_segment(fresh, 100, 0);
  make_segment(port, 100, 60);
  // This process maps one, as a live writer maps its own.
  const int fd = open(mapped.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  void* view = mmap(nullptr, 4096, PROT_READ, MAP_SHARED, fd, 0);
  ASSERT_NE(view, MAP_FAILED);
  close(fd);

  const SegmentSweep sweep = remove_stale_data_sharing_segments(dir.string(), 2.0);
  EXPECT_EQ(sweep.removed, 1);
  EXPECT_EQ(sweep.bytes, 5000u);
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(mapped)) << "a mapped segment is a live writer's";
  EXPECT_TRUE(fs::exists(fresh)) << "a writer maps its segment just after creating it";
  EXPECT_TRUE(fs::exists(port)) << "ports are Fast DDS's to reclaim";

  munmap(view, 4096);
  EXPECT_EQ(remove_stale_data_sharing_segments(dir.string(), 2.0).removed, 1) << "unmapped, it is stale";
  EXPECT_FALSE(fs::exists(mapped));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace heli
