#include "replay.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <stdexcept>

#include "heli/common/node.hpp"
#include "heli/monitor/cdr.hpp"
#include "heli/monitor/mcap_writer.hpp"

namespace heli {
namespace {

constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

// A bounds-checked little-endian cursor over one record's content.
struct Cursor {
  const std::uint8_t* data;
  std::size_t size, at = 0;
  std::size_t base = 0;  // offset of data[0] in the file
  std::uint8_t op = 0;   // of the record

  void need(std::size_t n) const {
    if (size - at < n)
      throw std::runtime_error("record (opcode " + std::to_string(op) + ") at byte " + std::to_string(base - 9) +
                               ": a field at byte " + std::to_string(base + at) + " needs " + std::to_string(n) +
                               " bytes, the record has " + std::to_string(size - at) + " left");
  }
  template <class U>
  U uint() {
    need(sizeof(U));
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(U); ++i) v |= std::uint64_t(data[at + i]) << (8 * i);
    at += sizeof(U);
    return U(v);
  }
  std::string str() {
    const std::uint32_t n = uint<std::uint32_t>();
    need(n);
    std::string s(reinterpret_cast<const char*>(data + at), n);
    at += n;
    return s;
  }
};

enum Op : std::uint8_t { kHeader = 1, kFooter = 2, kSchema = 3, kChannel = 4, kMessage = 5, kChunk = 6, kDataEnd = 15 };

// Schema, Channel and Message records, at the top level or inside a chunk.
void take_record(std::uint8_t op, Cursor c, McapContents& out) {
  if (op == kSchema) {
    const auto id = c.uint<std::uint16_t>();
    McapContents::Schema s;
    s.name = c.str();
    s.encoding = c.str();
    s.data = c.str();
    if (id != 0 && out.schema(id) == nullptr) out.schemas.emplace_back(id, std::move(s));
  } else if (op == kChannel) {
    const auto id = c.uint<std::uint16_t>();
    McapContents::Channel ch;
    ch.schema_id = c.uint<std::uint16_t>();
    ch.topic = c.str();
    ch.message_encoding = c.str();
    if (out.channel(id) == nullptr) out.channels.emplace_back(id, std::move(ch));
  } else if (op == kMessage) {
    McapContents::Message m;
    m.channel_id = c.uint<std::uint16_t>();
    c.uint<std::uint32_t>();  // sequence
    m.log_time = c.uint<std::uint64_t>();
    m.publish_time = c.uint<std::uint64_t>();
    m.offset = c.base + c.at;
    m.size = c.size - c.at;
    out.messages.push_back(m);
  }
}

// The records of a buffer: <op u8><length u64><content>... False (with `why`) if one is cut off.
template <class F>
bool for_each_record(const std::uint8_t* data, std::size_t size, std::size_t base, std::size_t& at, std::string& why,
                     F on_record) {
  while (at < size) {
    if (size - at < 9) {
      why = "a record header is cut off at byte " + std::to_string(base + at);
      return false;
    }
    const std::uint8_t op = data[at];
    std::uint64_t length = 0;
    for (int i = 0; i < 8; ++i) length |= std::uint64_t(data[at + 1 + i]) << (8 * i);
    if (length > size - at - 9) {
      why = "a record (opcode " + std::to_string(op) + ") is cut off at byte " + std::to_string(base + at);
      return false;
    }
    Cursor c{data + at + 9, std::size_t(length), 0, base + at + 9, op};
    at += 9 + std::size_t(length);
    if (!on_record(op, c)) return true;
  }
  return true;
}

}  // namespace

const McapContents::Channel* McapContents::channel(std::uint16_t id) const {
  for (const auto& [i, c] : channels)
    if (i == id) return &c;
  return nullptr;
}

const McapContents::Schema* McapContents::schema(std::uint16_t id) const {
  for (const auto& [i, s] : schemas)
    if (i == id) return &s;
  return nullptr;
}

namespace {

// read_mcap() without the file's name in its messages (read_mcap() puts it in front).
McapContents read_mcap_unnamed(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw std::runtime_error("is a directory, not an MCAP file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(std::string("cannot open: ") + std::strerror(errno));
  McapContents out;
  out.bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  const std::vector<std::uint8_t>& b = out.bytes;
  if (in.bad()) throw std::runtime_error(std::string("cannot read: ") + std::strerror(errno));
  if (b.size() < 8 || std::memcmp(b.data(), kMagic, 8) != 0) throw std::runtime_error("not an MCAP file (no MCAP magic)");
  std::size_t at = 8;
  bool header = false, data_end = false, footer = false;
  std::string why;
  const bool whole = for_each_record(b.data(), b.size(), 0, at, why, [&](std::uint8_t op, Cursor c) {
    if (!header) {
      if (op != kHeader) throw std::runtime_error("not an MCAP file (no header record)");
      header = true;
      return true;
    }
    if (op == kDataEnd) {
      data_end = true;
    } else if (op == kFooter) {
      footer = true;
      return false;
    } else if (data_end) {
      // The summary repeats schemas and channels: nothing new.
    } else if (op == kChunk) {
      c.uint<std::uint64_t>();  // message_start_time
      c.uint<std::uint64_t>();  // message_end_time
      const auto uncompressed_size = c.uint<std::uint64_t>();
      const auto crc = c.uint<std::uint32_t>();
      const std::string compression = c.str();
      const auto size = c.uint<std::uint64_t>();
      c.need(std::size_t(size));
      const std::string chunk = "chunk at byte " + std::to_string(c.base - 9);
      if (!compression.empty()) throw std::runtime_error(chunk + ": compressed (" + compression + "), which is not supported");
      if (size != uncompressed_size)
        throw std::runtime_error(chunk + ": its sizes disagree (" + std::to_string(size) + " stored, " +
                                 std::to_string(uncompressed_size) + " uncompressed)");
      const std::uint8_t* records = c.data + c.at;
      if (crc != 0 && crc32_update(0, records, std::size_t(size)) != crc)
        throw std::runtime_error(chunk + " fails its CRC");
      std::size_t inner = 0;
      std::string inner_why;
      if (!for_each_record(records, std::size_t(size), c.base + c.at, inner, inner_why, [&](std::uint8_t o, Cursor r) {
            take_record(o, r, out);
            return true;
          }))
        throw std::runtime_error(chunk + " is malformed: " + inner_why);
    } else {
      take_record(op, c, out);
    }
    return true;
  });
  if (!header) throw std::runtime_error("not an MCAP file (no header record)");
  out.complete = whole && footer && b.size() - at == 8 && std::memcmp(b.data() + at, kMagic, 8) == 0;
  if (!out.complete)
    out.problem = !why.empty() ? "truncated: " + why : !data_end ? "truncated: no Data End record" : "no footer or closing magic";
  return out;
}

}  // namespace

McapContents read_mcap(const std::string& path) {
  try {
    return read_mcap_unnamed(path);
  } catch (const std::exception& e) {  // std::bad_alloc included: a file larger than memory
    throw std::runtime_error(path + ": " + e.what());
  }
}

namespace {

class TopicPublisher {
 public:
  virtual ~TopicPublisher() = default;
  virtual bool publish(const std::uint8_t* data, std::size_t size) = 0;
  virtual int matched() const = 0;
  // Waits until every matched reader acknowledged every write; true if they did in time.
  virtual bool wait_acknowledged(double timeout_s) = 0;
  virtual const char* topic() const = 0;
  long written = 0, acknowledged = 0;  // acknowledged: by every matched reader
};

template <class T>
class TypedPublisher : public TopicPublisher {
 public:
  explicit TypedPublisher(Participant& dds) : writer_(dds.writer<T>()) {}
  bool publish(const std::uint8_t* data, std::size_t size) override {
    // Writers keep the last kLoopWriterDepth samples: faster than the readers acknowledge, older
    // ones would be overwritten before they are delivered, so wait for acknowledgements first.
    if (written - acknowledged >= topics::kLoopWriterDepth / 2) wait_acknowledged(5.0);
    if (!from_cdr_bytes(data, size, sample_) || !writer_.write(sample_)) return false;
    ++written;
    return true;
  }
  int matched() const override { return writer_.matched(); }
  // With no reader matched, DDS would call everything acknowledged: nothing was delivered.
  bool wait_acknowledged(double timeout_s) override {
    if (writer_.matched() == 0 || !writer_.wait_acknowledged(timeout_s)) return false;
    acknowledged = written;
    return true;
  }
  const char* topic() const override { return topics::Traits<T>::name; }

 private:
  Writer<T> writer_;
  T sample_;
};

template <class T>
bool make_if(const McapContents::Schema& schema, const McapContents::Channel& channel, Participant& dds,
             std::unique_ptr<TopicPublisher>& out) {
  if (out || schema.name != type_name<T>() || channel.topic != topics::Traits<T>::name) return false;
  out = std::make_unique<TypedPublisher<T>>(dds);
  return true;
}

std::unique_ptr<TopicPublisher> make_publisher(const McapContents::Schema& schema, const McapContents::Channel& channel,
                                               Participant& dds) {
  std::unique_ptr<TopicPublisher> p;
  topics::for_each_data_topic([&](auto topic) { make_if<typename decltype(topic)::type>(schema, channel, dds, p); });
  make_if<msg::NodeState>(schema, channel, dds, p);
  return p;
}

// Sleeps until wall time `t` in short slices; false if a stop was requested.
bool sleep_until(double t) {
  for (;;) {
    if (stop_requested()) return false;
    const double left = t - wall_seconds();
    if (left <= 0) return true;
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left, 0.05)));
  }
}

}  // namespace

int run_replay(const Config& config, const ReplayOptions& options) {
  auto log = node_logger("replay");
  if (!(options.rate >= 0)) {
    log->error("--rate {}: must be >= 0", options.rate);
    return 2;
  }
  McapContents file;
  try {
    file = read_mcap(options.file);
  } catch (const std::exception& e) {
    log->error("{}", e.what());
    return 2;
  }
  if (!file.complete) log->warn("{}: {}; replaying the {} complete messages", options.file, file.problem, file.messages.size());
  if (file.messages.empty()) {
    log->error("{}: no messages to replay", options.file);
    return 2;
  }

  Participant dds(config.dds, "replay");
  std::map<std::uint16_t, std::unique_ptr<TopicPublisher>> publishers;  // by channel id; null: skipped
  for (const auto& [id, channel] : file.channels) {
    const McapContents::Schema* schema = file.schema(channel.schema_id);
    std::unique_ptr<TopicPublisher> p;
    if (schema != nullptr && channel.message_encoding == "cdr" && schema->encoding == "omgidl")
      p = make_publisher(*schema, channel, dds);
    if (!p)
      log->warn("channel {} ({}, schema {}, encoding {}) is not a heli topic: skipped", id, channel.topic,
                schema != nullptr ? schema->name : "none", channel.message_encoding);
    publishers[id] = std::move(p);
  }

  std::vector<McapContents::Message> order = file.messages;
  std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.log_time < b.log_time; });

  // Every topic waits for its readers (discovery takes up to ~3 s on a loaded machine): a writer
  // that has not matched a reader yet would lose what it writes.
  const bool matched = wait_until(
      [&] {
        for (const auto& [id, p] : publishers)
          if (p && p->matched() < options.readers) return false;
        return true;
      },
      options.reader_timeout);
  if (!matched) {
    if (stop_requested()) return 130;
    for (const auto& [id, p] : publishers)
      if (p && p->matched() < options.readers)
        log->error("{}: {} reader(s) matched within {} s, {} needed: nothing replayed", p->topic(), p->matched(),
                   options.reader_timeout, options.readers);
    return 3;
  }

  const double start = wall_seconds();
  const std::uint64_t t0 = order.front().log_time;
  long sent = 0, failed = 0, skipped = 0;
  bool interrupted = false;
  for (const McapContents::Message& m : order) {
    auto it = publishers.find(m.channel_id);
    if (it == publishers.end() || !it->second) {
      ++skipped;
      continue;
    }
    if (options.rate > 0 && !sleep_until(start + double(m.log_time - t0) * 1e-9 / options.rate)) {
      interrupted = true;
      break;
    }
    if (stop_requested()) {
      interrupted = true;
      break;
    }
    if (it->second->publish(file.bytes.data() + m.offset, m.size))
      ++sent;
    else
      ++failed;
  }
  long acknowledged = 0;
  for (auto& [id, p] : publishers) {
    if (!p) continue;
    if (p->written > p->acknowledged && !p->wait_acknowledged(options.ack_timeout))
      log->error("{}: {} of {} messages not acknowledged by its {} reader(s) within {} s", p->topic(),
                 p->written - p->acknowledged, p->written, p->matched(), options.ack_timeout);
    acknowledged += p->acknowledged;
  }
  log->info("delivered {} of {} messages (acknowledged by every reader; {} s of log time in {:.2f} s){}{}{}", acknowledged,
            order.size(), double(order.back().log_time - t0) * 1e-9, wall_seconds() - start,
            failed ? ", " + std::to_string(failed) + " could not be deserialized or written" : "",
            skipped ? ", " + std::to_string(skipped) + " on skipped channels" : "", interrupted ? ", interrupted" : "");
  if (interrupted) return 130;
  return failed || acknowledged < sent ? 1 : 0;
}

}  // namespace heli
