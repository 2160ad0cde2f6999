#include "heli/monitor/discovery.hpp"

#include <fastdds/rtps/reader/ReaderDiscoveryInfo.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>

#include <sstream>

namespace heli {
namespace {

template <class Guid>
std::string key(const Guid& guid) {
  std::ostringstream s;
  s << guid;
  return s.str();
}

}  // namespace

DiscoveryTracker::Endpoints DiscoveryTracker::of(const std::string& topic) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Endpoints e;
  auto it = topics_.find(topic);
  if (it == topics_.end()) return e;
  e.readers = int(it->second.readers.size());
  e.writers = int(it->second.writers.size());
  for (const auto& w : it->second.writers)
    if (w.second > 0 && (e.offered_deadline == 0 || w.second < e.offered_deadline)) e.offered_deadline = w.second;
  return e;
}

void DiscoveryTracker::on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant* participant,
                                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) {
  using Status = eprosima::fastrtps::rtps::ReaderDiscoveryInfo;
  if (info.info.guid().guidPrefix == participant->guid().guidPrefix) return;  // the monitor's own
  std::lock_guard<std::mutex> lock(mutex_);
  auto& readers = topics_[info.info.topicName().to_string()].readers;
  if (info.status == Status::DISCOVERED_READER) readers.insert(key(info.info.guid()));
  if (info.status == Status::REMOVED_READER) readers.erase(key(info.info.guid()));
}

void DiscoveryTracker::on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) {
  using Status = eprosima::fastrtps::rtps::WriterDiscoveryInfo;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& writers = topics_[info.info.topicName().to_string()].writers;
  if (info.status == Status::REMOVED_WRITER) {
    writers.erase(key(info.info.guid()));
    return;
  }
  const auto& period = info.info.m_qos.m_deadline.period;
  const bool infinite = period == eprosima::fastrtps::c_TimeInfinite;
  writers[key(info.info.guid())] = infinite ? 0.0 : period.seconds + period.nanosec * 1e-9;
}

}  // namespace heli
