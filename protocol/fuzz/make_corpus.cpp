// Writes the fuzzer's seed corpus: one file per message type (a valid frame), one stream of all of
// them, and a few near-misses. Usage: heli_protocol_make_corpus DIR
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

#include "heli/protocol/protocol.hpp"

using namespace heli::proto;

namespace {

bool write(const char* dir, const char* name, const std::vector<std::uint8_t>& bytes) {
  char path[4096];
  std::snprintf(path, sizeof path, "%s/%s", dir, name);
  std::FILE* f = std::fopen(path, "wb");
  if (!f) return false;
  const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  return std::fclose(f) == 0 && ok;
}

std::vector<std::uint8_t> frame(const Message& m) {
  std::uint8_t buf[kMaxFrame];
  const std::size_t n = encode_frame(m, buf, sizeof buf);
  return std::vector<std::uint8_t>(buf, buf + n);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  std::vector<Message> all;
  Message m;
  std::memset(static_cast<void*>(&m), 0, sizeof m);
  m.id = MsgId::arm, m.seq = 1, m.arm.mode = Mode::onboard_mpc;
  all.push_back(m);
  m.id = MsgId::disarm, m.seq = 2;
  all.push_back(m);
  m.id = MsgId::motor_command, m.seq = 7, m.motor_command = {42, 27.5f, 3.5f, 2, {28.0f, 3.5f, 28.5f, 3.5f}};
  all.push_back(m);
  m.id = MsgId::setpoint, m.seq = 0xFFFF, m.setpoint = {0.2f, -0.3f};
  all.push_back(m);
  m.id = MsgId::heartbeat, m.seq = 0;
  all.push_back(m);
  m.id = MsgId::measurement, m.seq = 300, m.measurement = {0xFFFFFFFFu, 0.1f, -1.5f, 27.16f, 3.57f};
  all.push_back(m);
  m.id = MsgId::telemetry, m.seq = 301;
  m.telemetry = {100, 0.1f, 0.2f, 0.3f, 0.4f, 27.f, 3.f, 0.5f, -0.5f, 0, 7, 123456};
  all.push_back(m);
  m.id = MsgId::status, m.seq = 302;
  m.status = {BoardState::failsafe, Mode::onboard_mpc, Fault::link_lost, 10, 2, 1};
  all.push_back(m);
  m.id = MsgId::fault_report, m.seq = 303;
  m.fault_report = {3, 0x00020000u, 0x40000000u, 0, 0, 0x00000512u, 0xFFFFFFF9u, 0x21000000u, 1};
  all.push_back(m);
  m.id = MsgId::diagnostics, m.seq = 304;
  m.diagnostics = {2, 0, 17, 1, 3};
  all.push_back(m);

  std::vector<std::uint8_t> stream;
  int i = 0;
  for (const Message& x : all) {
    const std::vector<std::uint8_t> f = frame(x);
    char name[32];
    std::snprintf(name, sizeof name, "frame_%02x", static_cast<unsigned>(x.id));
    if (f.empty() || !write(argv[1], name, f)) return 1;
    stream.insert(stream.end(), f.begin(), f.end());
    if (++i % 3 == 0) stream.insert(stream.end(), {0x13, 0x37, 0x00});  // garbage between frames
  }
  if (!write(argv[1], "stream", stream)) return 1;
  std::vector<std::uint8_t> truncated = frame(all[5]);
  truncated.resize(truncated.size() / 2);
  truncated.push_back(0x00);
  if (!write(argv[1], "truncated", truncated)) return 1;
  std::vector<std::uint8_t> flipped = frame(all[2]);
  flipped[3] ^= 0x10;
  if (!write(argv[1], "bitflip", flipped)) return 1;
  return 0;
}
