#include "heli/monitor/discovery.hpp"

#include <fastdds/rtps/participant/ParticipantDiscoveryInfo.h>
#include <fastdds/rtps/reader/ReaderDiscoveryInfo.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>

#include <cstdio>
#include <sstream>

namespace heli {
namespace {

// A topic as heli names it: without the "rt/" of dds.ros2_names, so the tools and the recorder
// find heli/... either way.
std::string heli_topic_name(const std::string& wire) { return wire.rfind("rt/heli/", 0) == 0 ? wire.substr(3) : wire; }

namespace fdds = eprosima::fastdds::dds;

template <class Id>
std::string key(const Id& id) {
  std::ostringstream s;
  s << id;
  return s.str();
}

double seconds(const eprosima::fastrtps::Duration_t& d) {
  return d == eprosima::fastrtps::c_TimeInfinite ? 0.0 : d.seconds + d.nanosec * 1e-9;
}

// The QoS that decide whether a reader and a writer match, in words.
template <class Qos>
std::string describe_qos(const Qos& q) {
  std::string s = q.m_reliability.kind == fdds::RELIABLE_RELIABILITY_QOS ? "reliable" : "best-effort";
  switch (q.m_durability.kind) {
    case fdds::VOLATILE_DURABILITY_QOS: s += ", volatile"; break;
    case fdds::TRANSIENT_LOCAL_DURABILITY_QOS: s += ", transient-local"; break;
    default: s += ", transient"; break;
  }
  char text[64];
  if (const double d = seconds(q.m_deadline.period); d > 0) {
    std::snprintf(text, sizeof text, ", deadline %g s", d);
    s += text;
  }
  const char* kinds[] = {"automatic", "manual by participant", "manual by topic"};
  const int kind = int(q.m_liveliness.kind);
  s += std::string(", liveliness ") + kinds[kind < 3 ? kind : 0];
  if (const double lease = seconds(q.m_liveliness.lease_duration); lease > 0) {
    std::snprintf(text, sizeof text, " %g s", lease);
    s += text;
  }
  return s;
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
    if (w.second.deadline > 0 && (e.offered_deadline == 0 || w.second.deadline < e.offered_deadline))
      e.offered_deadline = w.second.deadline;
  return e;
}

DiscoveryTracker::Endpoint DiscoveryTracker::endpoint(const Found& f) const {
  auto name = participants_.find(f.prefix);
  return {name != participants_.end() && !name->second.empty() ? name->second : f.prefix, f.type, f.qos};
}

std::map<std::string, DiscoveryTracker::TopicEndpoints> DiscoveryTracker::topics() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, TopicEndpoints> out;
  for (const auto& [name, topic] : topics_) {
    TopicEndpoints& t = out[name];
    for (const auto& w : topic.writers) t.writers.push_back(endpoint(w.second));
    for (const auto& r : topic.readers) t.readers.push_back(endpoint(r.second));
  }
  return out;
}

void DiscoveryTracker::on_participant_discovery(fdds::DomainParticipant*,
                                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) {
  std::lock_guard<std::mutex> lock(mutex_);
  participants_[key(info.info.m_guid.guidPrefix)] = info.info.m_participantName.to_string();
}

void DiscoveryTracker::on_subscriber_discovery(fdds::DomainParticipant* participant,
                                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) {
  using Status = eprosima::fastrtps::rtps::ReaderDiscoveryInfo;
  if (info.info.guid().guidPrefix == participant->guid().guidPrefix) return;  // our own
  std::lock_guard<std::mutex> lock(mutex_);
  auto& readers = topics_[heli_topic_name(info.info.topicName().to_string())].readers;
  if (info.status == Status::REMOVED_READER) {
    readers.erase(key(info.info.guid()));
    return;
  }
  readers[key(info.info.guid())] = {key(info.info.guid().guidPrefix), info.info.typeName().to_string(),
                                    describe_qos(info.info.m_qos), seconds(info.info.m_qos.m_deadline.period)};
}

void DiscoveryTracker::on_publisher_discovery(fdds::DomainParticipant*,
                                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) {
  using Status = eprosima::fastrtps::rtps::WriterDiscoveryInfo;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& writers = topics_[heli_topic_name(info.info.topicName().to_string())].writers;
  if (info.status == Status::REMOVED_WRITER) {
    writers.erase(key(info.info.guid()));
    return;
  }
  writers[key(info.info.guid())] = {key(info.info.guid().guidPrefix), info.info.typeName().to_string(),
                                    describe_qos(info.info.m_qos), seconds(info.info.m_qos.m_deadline.period)};
}

}  // namespace heli
