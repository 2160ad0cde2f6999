// A participant listener (heli's discovery tracker, which heli monitor, hz and topics pass) must
// leave each reader's data callback to that reader. By default Fast DDS gives a participant
// listener "data on readers" first, and a listener that does nothing with it then silences every
// reader of the participant: they are read only when polled.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <thread>

#include "heli/common/dds.hpp"
#include "heli/monitor/discovery.hpp"

namespace heli {
namespace {

TEST(ParticipantListener, LeavesEachReadersDataCallbackToTheReader) {
  const DdsSettings settings = on_domain(194);
  DiscoveryTracker discovery;  // before its participant, which calls it until deleted
  Participant listened(settings, "listened", &discovery);
  Reader<msg::SetPoint> reader = listened.reader<msg::SetPoint>(ReaderHistory::all);
  std::promise<void> called;
  std::atomic<bool> first{true};
  reader.on_data([&] {
    if (first.exchange(false)) called.set_value();
  });
  Participant sender(settings, "sender");
  Writer<msg::SetPoint> writer = sender.writer<msg::SetPoint>();
  std::future<void> call = called.get_future();
  bool came = false;
  for (int i = 0; i < 500 && !came; ++i) {  // 10 s: the match takes a discovery round or two
    writer.write(msg::SetPoint{});
    came = call.wait_for(std::chrono::milliseconds(20)) == std::future_status::ready;
  }
  reader.on_data(nullptr);
  msg::SetPoint sample;
  EXPECT_TRUE(came) << "in 10 s of writing, the reader's callback never ran; the reader "
                    << (reader.take(sample) ? "holds samples" : "holds no sample either (no match?)");
}

}  // namespace
}  // namespace heli
