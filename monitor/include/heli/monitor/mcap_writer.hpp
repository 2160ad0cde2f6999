// An MCAP writer (https://mcap.dev/spec, major version 0), written for heli's recorder: schemas
// and channels appear lazily with their first message, messages go into uncompressed chunks, each
// chunk followed by its message index records. A chunk is closed every `chunk_seconds` of wall
// time or once it holds `chunk_bytes`, and the file is flushed after each chunk, so a recorder that
// is killed leaves a file that stream readers read up to the last complete chunk. finish() writes
// the summary (schemas, channels, statistics, chunk indexes), the summary offsets and the footer.
//
// CRCs are CRC32 (IEEE, as in zlib): every chunk's uncompressed_crc, the data section CRC (all
// bytes from the start of the file to the Data End record) and the summary CRC.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "heli/monitor/cdr.hpp"

namespace heli {

std::uint32_t crc32_update(std::uint32_t crc, const std::uint8_t* data, std::size_t size);  // crc starts at 0

class McapWriter {
 public:
  struct Options {
    double chunk_seconds = 0.25;            // wall time after which an open chunk is written
    std::size_t chunk_bytes = 64 << 10;     // size after which an open chunk is written (small
                                            // chunks: a killed recorder loses less)
    std::string library = "heli";
  };

  // Creates (truncates) `path` and writes the magic and the header. Throws std::runtime_error.
  explicit McapWriter(const std::string& path) : McapWriter(path, Options()) {}
  McapWriter(const std::string& path, Options options);
  ~McapWriter();  // finish(), errors ignored
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  // Registers a schema (the same name, encoding and data again returns the same id).
  std::uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  // Registers a channel on `schema_id`; the records are written with its first message.
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic, const std::string& message_encoding);

  // Times in ns. Throws std::runtime_error if the file cannot be written.
  void write_message(std::uint16_t channel_id, std::uint64_t log_time, std::uint64_t publish_time,
                     const std::uint8_t* data, std::size_t size);
  // An Attachment record (a file: the run's config.yaml, say), written outside chunks, and listed
  // in the summary. Times in ns.
  void write_attachment(const std::string& name, const std::string& media_type, const std::string& data,
                        std::uint64_t log_time, std::uint64_t create_time);
  // A Metadata record: named key/value strings, listed in the summary.
  void write_metadata(const std::string& name, const std::map<std::string, std::string>& entries);
  // Writes the open chunk if it is older than chunk_seconds; call it regularly.
  void poll();
  // Writes the open chunk (if any) and flushes the file.
  void close_chunk();
  // Closes the chunk and writes Data End, the summary, the summary offsets, the footer and the
  // closing magic. Further calls do nothing.
  void finish();

  const std::string& path() const { return path_; }
  std::uint64_t message_count() const { return message_count_; }
  std::uint32_t chunk_count() const { return std::uint32_t(chunk_indexes_.size()); }

 private:
  struct Schema {
    std::string name, encoding, data;
    bool written = false;
  };
  struct Channel {
    std::uint16_t schema_id;
    std::string topic, message_encoding;
    bool written = false;
    std::uint32_t sequence = 0;
    std::uint64_t count = 0;
  };
  struct AttachmentIndex {
    std::uint64_t offset, length, log_time, create_time, data_size;
    std::string name, media_type;
  };
  struct MetadataIndex {
    std::uint64_t offset, length;
    std::string name;
  };
  struct ChunkIndex {
    std::uint64_t start_time, end_time, offset, length, index_length, size;
    std::vector<std::pair<std::uint16_t, std::uint64_t>> index_offsets;
  };

  void emit(const std::vector<std::uint8_t>& bytes);  // to the file, counted, CRC'd and flushed
  void check_io();

  std::string path_;
  Options options_;
  std::FILE* file_ = nullptr;
  bool finished_ = false;
  std::uint64_t offset_ = 0;
  std::uint32_t data_crc_ = 0;
  std::vector<Schema> schemas_;    // id = index + 1
  std::vector<Channel> channels_;  // id = index + 1
  // The open chunk.
  std::vector<std::uint8_t> chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  bool chunk_has_messages_ = false;
  std::chrono::steady_clock::time_point chunk_opened_;
  // Totals.
  std::vector<ChunkIndex> chunk_indexes_;
  std::vector<AttachmentIndex> attachment_indexes_;
  std::vector<MetadataIndex> metadata_indexes_;
  std::uint64_t message_count_ = 0, start_time_ = 0, end_time_ = 0;
};

// Whether a message type has a `stamp` (s).
template <class T, class = void>
struct HasStamp : std::false_type {};
template <class T>
struct HasStamp<T, std::void_t<decltype(std::declval<const T&>().stamp())>> : std::true_type {};

// What an MCAP message's log_time and publish_time are: `wall` (the default) the wall clock
// (ns since 1970) when the recorder received the sample and when its writer sent it, so live and
// recorded timelines line up; `sim` the run's time of the sample's `stamp` (s -> ns) for both.
// Either way the run's time stays in the message (`stamp`).
enum class LogTime { wall, sim };

// When a sample was received: s since the recording started, and the wall clocks (ns since 1970)
// of its reception and of its writer's send (DDS source timestamp).
struct Received {
  double since_start = 0;
  std::uint64_t wall_ns = 0, source_ns = 0;
};

// A topic of the heli system on an McapWriter: schema "omgidl" (the type's registered name,
// idl/heli.idl as data), message encoding "cdr" (the bytes DDS puts on the wire).
template <class T>
class McapTopic {
 public:
  McapTopic(McapWriter& writer, LogTime log_time)
      : writer_(writer),
        channel_(writer.add_channel(writer.add_schema(type_name<T>(), "omgidl", heli_idl_text()),
                                    topics::Traits<T>::name, "cdr")),
        log_time_(log_time) {}

  // In sim time, a type without a stamp uses the time since the recording started.
  // False if the sample could not be serialized.
  bool write(const T& sample, const Received& received) {
    if (!cdr_bytes(sample, bytes_)) return false;
    if (log_time_ == LogTime::wall) {
      writer_.write_message(channel_, received.wall_ns, received.source_ns, bytes_.data(), bytes_.size());
      return true;
    }
    double t = received.since_start;
    if constexpr (HasStamp<T>::value) t = sample.stamp();
    const std::uint64_t ns = std::isfinite(t) && t > 0 ? std::uint64_t(std::llround(t * 1e9)) : 0;
    writer_.write_message(channel_, ns, ns, bytes_.data(), bytes_.size());
    return true;
  }

 private:
  McapWriter& writer_;
  std::uint16_t channel_;
  LogTime log_time_;
  std::vector<std::uint8_t> bytes_;
};

}  // namespace heli
