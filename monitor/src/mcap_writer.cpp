#include "heli/monitor/mcap_writer.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace heli {
namespace {

constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Little-endian serialization of the MCAP field types.
struct Bytes {
  std::vector<std::uint8_t>& out;
  template <class U>
  void uint(U v) {
    for (std::size_t i = 0; i < sizeof(U); ++i) out.push_back(std::uint8_t(std::uint64_t(v) >> (8 * i)));
  }
  void u8(std::uint8_t v) { out.push_back(v); }
  void u16(std::uint16_t v) { uint(v); }
  void u32(std::uint32_t v) { uint(v); }
  void u64(std::uint64_t v) { uint(v); }
  void raw(const std::uint8_t* data, std::size_t size) { out.insert(out.end(), data, data + size); }
  void str(const std::string& s) {  // String, and uint32 length-prefixed Bytes
    u32(std::uint32_t(s.size()));
    raw(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  }
  // Starts a record: opcode and a length placeholder; end(at) fills the length in.
  std::size_t begin(std::uint8_t op) {
    u8(op);
    const std::size_t at = out.size();
    u64(0);
    return at;
  }
  void end(std::size_t at) {
    const std::uint64_t length = out.size() - at - 8;
    for (int i = 0; i < 8; ++i) out[at + i] = std::uint8_t(length >> (8 * i));
  }
  // A uint32 byte-length prefix for an Array or Map; close(at) fills it in.
  std::size_t begin_array() {
    const std::size_t at = out.size();
    u32(0);
    return at;
  }
  void close(std::size_t at) {
    const std::uint32_t length = std::uint32_t(out.size() - at - 4);
    for (int i = 0; i < 4; ++i) out[at + i] = std::uint8_t(length >> (8 * i));
  }
};

const std::array<std::uint32_t, 256>& crc_table() {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

void schema_record(Bytes& b, std::uint16_t id, const std::string& name, const std::string& encoding,
                   const std::string& data) {
  const std::size_t r = b.begin(kSchema);
  b.u16(id);
  b.str(name);
  b.str(encoding);
  b.str(data);
  b.end(r);
}

void channel_record(Bytes& b, std::uint16_t id, std::uint16_t schema_id, const std::string& topic,
                    const std::string& encoding) {
  const std::size_t r = b.begin(kChannel);
  b.u16(id);
  b.u16(schema_id);
  b.str(topic);
  b.str(encoding);
  b.u32(0);  // metadata: empty map
  b.end(r);
}

}  // namespace

std::uint32_t crc32_update(std::uint32_t crc, const std::uint8_t* data, std::size_t size) {
  const auto& table = crc_table();
  crc = ~crc;
  for (std::size_t i = 0; i < size; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

McapWriter::McapWriter(const std::string& path, Options options) : path_(path), options_(std::move(options)) {
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  std::vector<std::uint8_t> out(kMagic, kMagic + 8);
  Bytes b{out};
  const std::size_t r = b.begin(kHeader);
  b.str("");  // profile: none of the well-known ones (the messages are plain OMG IDL / CDR)
  b.str(options_.library);
  b.end(r);
  emit(out);
}

McapWriter::~McapWriter() {
  try {
    finish();
  } catch (...) {
  }
  if (file_ != nullptr) std::fclose(file_);
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding, const std::string& data) {
  for (std::size_t i = 0; i < schemas_.size(); ++i)
    if (schemas_[i].name == name && schemas_[i].encoding == encoding && schemas_[i].data == data)
      return std::uint16_t(i + 1);
  if (schemas_.size() >= 0xFFFF) throw std::runtime_error("too many MCAP schemas");
  schemas_.push_back({name, encoding, data});
  return std::uint16_t(schemas_.size());
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, const std::string& topic,
                                      const std::string& message_encoding) {
  if (channels_.size() >= 0xFFFF) throw std::runtime_error("too many MCAP channels");
  channels_.push_back({schema_id, topic, message_encoding});
  return std::uint16_t(channels_.size());
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint64_t log_time, std::uint64_t publish_time,
                               const std::uint8_t* data, std::size_t size) {
  if (finished_) throw std::runtime_error("MCAP file " + path_ + " already finished");
  if (channel_id == 0 || channel_id > channels_.size()) throw std::runtime_error("unknown MCAP channel");
  Channel& channel = channels_[channel_id - 1];
  if (chunk_.empty()) chunk_opened_ = std::chrono::steady_clock::now();
  Bytes b{chunk_};
  // Schema and channel go into the chunk of their first message, so a stream reader of a
  // truncated file has them with every message it can read.
  if (!channel.written) {
    if (channel.schema_id != 0) {
      Schema& schema = schemas_[channel.schema_id - 1];
      if (!schema.written) schema_record(b, channel.schema_id, schema.name, schema.encoding, schema.data);
      schema.written = true;
    }
    channel_record(b, channel_id, channel.schema_id, channel.topic, channel.message_encoding);
    channel.written = true;
  }
  chunk_index_[channel_id].emplace_back(log_time, chunk_.size());
  const std::size_t r = b.begin(kMessage);
  b.u16(channel_id);
  b.u32(++channel.sequence);
  b.u64(log_time);
  b.u64(publish_time);
  b.raw(data, size);
  b.end(r);
  ++channel.count;
  chunk_start_ = chunk_has_messages_ ? std::min(chunk_start_, log_time) : log_time;
  chunk_end_ = chunk_has_messages_ ? std::max(chunk_end_, log_time) : log_time;
  chunk_has_messages_ = true;
  start_time_ = message_count_ > 0 ? std::min(start_time_, log_time) : log_time;
  end_time_ = message_count_ > 0 ? std::max(end_time_, log_time) : log_time;
  ++message_count_;
  if (chunk_.size() >= options_.chunk_bytes) close_chunk();
}

void McapWriter::write_attachment(const std::string& name, const std::string& media_type, const std::string& data,
                                  std::uint64_t log_time, std::uint64_t create_time) {
  if (finished_) throw std::runtime_error("MCAP file " + path_ + " already finished");
  close_chunk();  // attachments stand outside chunks
  std::vector<std::uint8_t> out;
  Bytes b{out};
  const std::size_t r = b.begin(kAttachment);
  b.u64(log_time);
  b.u64(create_time);
  b.str(name);
  b.str(media_type);
  b.u64(data.size());
  b.raw(reinterpret_cast<const std::uint8_t*>(data.data()), data.size());
  b.u32(crc32_update(0, out.data() + r + 8, out.size() - r - 8));  // over every field before it
  b.end(r);
  attachment_indexes_.push_back({offset_, out.size(), log_time, create_time, data.size(), name, media_type});
  emit(out);
}

void McapWriter::write_metadata(const std::string& name, const std::map<std::string, std::string>& entries) {
  if (finished_) throw std::runtime_error("MCAP file " + path_ + " already finished");
  close_chunk();
  std::vector<std::uint8_t> out;
  Bytes b{out};
  const std::size_t r = b.begin(kMetadata);
  b.str(name);
  const std::size_t a = b.begin_array();
  for (const auto& [key, value] : entries) {
    b.str(key);
    b.str(value);
  }
  b.close(a);
  b.end(r);
  metadata_indexes_.push_back({offset_, out.size(), name});
  emit(out);
}

void McapWriter::poll() {
  if (chunk_.empty()) return;
  const double age = std::chrono::duration<double>(std::chrono::steady_clock::now() - chunk_opened_).count();
  if (age >= options_.chunk_seconds) close_chunk();
}

void McapWriter::close_chunk() {
  if (chunk_.empty() || finished_) return;
  std::vector<std::uint8_t> out;
  out.reserve(chunk_.size() + 128);
  Bytes b{out};
  ChunkIndex index{};
  index.start_time = chunk_has_messages_ ? chunk_start_ : 0;
  index.end_time = chunk_has_messages_ ? chunk_end_ : 0;
  index.offset = offset_;
  index.size = chunk_.size();
  const std::size_t r = b.begin(kChunk);
  b.u64(index.start_time);
  b.u64(index.end_time);
  b.u64(chunk_.size());  // uncompressed_size
  b.u32(crc32_update(0, chunk_.data(), chunk_.size()));
  b.str("");  // compression: none
  b.u64(chunk_.size());
  b.raw(chunk_.data(), chunk_.size());
  b.end(r);
  index.length = out.size();
  for (const auto& [channel_id, entries] : chunk_index_) {
    index.index_offsets.emplace_back(channel_id, offset_ + out.size());
    const std::size_t m = b.begin(kMessageIndex);
    b.u16(channel_id);
    const std::size_t a = b.begin_array();
    for (const auto& [time, at] : entries) {
      b.u64(time);
      b.u64(at);
    }
    b.close(a);
    b.end(m);
  }
  index.index_length = out.size() - index.length;
  emit(out);
  chunk_indexes_.push_back(std::move(index));
  chunk_.clear();
  chunk_index_.clear();
  chunk_has_messages_ = false;
}

void McapWriter::finish() {
  if (finished_ || file_ == nullptr) return;
  close_chunk();
  finished_ = true;
  std::vector<std::uint8_t> out;
  Bytes b{out};
  {
    const std::size_t r = b.begin(kDataEnd);
    b.u32(data_crc_);
    b.end(r);
  }
  const std::uint64_t summary_start = offset_ + out.size();
  const std::size_t summary_begin = out.size();
  struct Group {
    std::uint8_t op;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto group = [&](std::uint8_t op, std::size_t from) {
    if (out.size() > from) groups.push_back({op, offset_ + from, out.size() - from});
  };
  std::size_t from = out.size();
  for (std::size_t i = 0; i < schemas_.size(); ++i)
    if (schemas_[i].written)
      schema_record(b, std::uint16_t(i + 1), schemas_[i].name, schemas_[i].encoding, schemas_[i].data);
  group(kSchema, from);
  from = out.size();
  std::uint32_t channel_count = 0;
  std::uint16_t schema_count = 0;
  for (const Schema& s : schemas_) schema_count += s.written ? 1 : 0;
  for (std::size_t i = 0; i < channels_.size(); ++i)
    if (channels_[i].written) {
      const Channel& c = channels_[i];
      channel_record(b, std::uint16_t(i + 1), c.schema_id, c.topic, c.message_encoding);
      ++channel_count;
    }
  group(kChannel, from);
  from = out.size();
  {
    const std::size_t r = b.begin(kStatistics);
    b.u64(message_count_);
    b.u16(schema_count);
    b.u32(channel_count);
    b.u32(std::uint32_t(attachment_indexes_.size()));
    b.u32(std::uint32_t(metadata_indexes_.size()));
    b.u32(std::uint32_t(chunk_indexes_.size()));
    b.u64(message_count_ > 0 ? start_time_ : 0);
    b.u64(message_count_ > 0 ? end_time_ : 0);
    const std::size_t a = b.begin_array();
    for (std::size_t i = 0; i < channels_.size(); ++i)
      if (channels_[i].written) {
        b.u16(std::uint16_t(i + 1));
        b.u64(channels_[i].count);
      }
    b.close(a);
    b.end(r);
  }
  group(kStatistics, from);
  from = out.size();
  for (const ChunkIndex& c : chunk_indexes_) {
    const std::size_t r = b.begin(kChunkIndex);
    b.u64(c.start_time);
    b.u64(c.end_time);
    b.u64(c.offset);
    b.u64(c.length);
    const std::size_t a = b.begin_array();
    for (const auto& [channel_id, at] : c.index_offsets) {
      b.u16(channel_id);
      b.u64(at);
    }
    b.close(a);
    b.u64(c.index_length);
    b.str("");  // compression
    b.u64(c.size);  // compressed_size
    b.u64(c.size);  // uncompressed_size
    b.end(r);
  }
  group(kChunkIndex, from);
  from = out.size();
  for (const AttachmentIndex& a : attachment_indexes_) {
    const std::size_t r = b.begin(kAttachmentIndex);
    b.u64(a.offset);
    b.u64(a.length);
    b.u64(a.log_time);
    b.u64(a.create_time);
    b.u64(a.data_size);
    b.str(a.name);
    b.str(a.media_type);
    b.end(r);
  }
  group(kAttachmentIndex, from);
  from = out.size();
  for (const MetadataIndex& m : metadata_indexes_) {
    const std::size_t r = b.begin(kMetadataIndex);
    b.u64(m.offset);
    b.u64(m.length);
    b.str(m.name);
    b.end(r);
  }
  group(kMetadataIndex, from);
  const std::uint64_t summary_offset_start = offset_ + out.size();
  for (const Group& g : groups) {
    const std::size_t r = b.begin(kSummaryOffset);
    b.u8(g.op);
    b.u64(g.start);
    b.u64(g.length);
    b.end(r);
  }
  b.u8(kFooter);
  b.u64(8 + 8 + 4);
  b.u64(summary_start);
  b.u64(groups.empty() ? 0 : summary_offset_start);
  // The summary CRC covers the summary section, the summary offsets and the footer up to here.
  b.u32(crc32_update(0, out.data() + summary_begin, out.size() - summary_begin));
  b.raw(kMagic, 8);
  emit(out);
}

void McapWriter::emit(const std::vector<std::uint8_t>& bytes) {
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size())
    throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
  if (!finished_) data_crc_ = crc32_update(data_crc_, bytes.data(), bytes.size());
  offset_ += bytes.size();
  std::fflush(file_);  // each record reaches the file whole: a killed recorder leaves readable records
  check_io();
}

void McapWriter::check_io() {
  if (std::ferror(file_)) throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
}

}  // namespace heli
