// `heli replay FILE.mcap`: republishes every message of a recorded MCAP file on its topic, as the
// typed message (deserialized from the recorded CDR bytes), at the recorded speed (by log time).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "heli/config/config.hpp"

namespace heli {

// What heli's MCAP reader took from a file (the records `heli monitor --record` writes: schemas,
// channels and messages, in chunks or not). A truncated file gives everything up to its last
// complete record or chunk.
struct McapContents {
  struct Schema {
    std::string name, encoding, data;
  };
  struct Channel {
    std::uint16_t schema_id = 0;
    std::string topic, message_encoding;
  };
  struct Message {
    std::uint16_t channel_id;
    std::uint64_t log_time, publish_time;  // ns
    std::size_t offset, size;              // of the data in `bytes`
  };
  std::vector<std::uint8_t> bytes;  // the whole file
  std::vector<std::pair<std::uint16_t, Schema>> schemas;
  std::vector<std::pair<std::uint16_t, Channel>> channels;
  std::vector<Message> messages;  // in file order
  bool complete = false;          // Data End, footer and closing magic were found
  std::string problem;            // why reading stopped early (empty if complete)
  const Channel* channel(std::uint16_t id) const;
  const Schema* schema(std::uint16_t id) const;
};

// Throws std::runtime_error if the file cannot be read or is not an MCAP file.
McapContents read_mcap(const std::string& path);

struct ReplayOptions {
  std::string file;
  double rate = 1.0;            // 2 = twice as fast; 0 = as fast as possible
  int readers = 1;              // matched readers each topic needs before anything is published
  double reader_timeout = 10;   // s, for those readers
  double ack_timeout = 10;      // s, for the last acknowledgements
};

// 0 every message acknowledged by every matched reader; 1 some were not (or could not be
// written); 2 missing or invalid file; 3 a topic had too few readers (nothing published);
// 130 interrupted.
int run_replay(const Config& config, const ReplayOptions& options);

}  // namespace heli
