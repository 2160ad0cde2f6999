// What DDS discovery tells the monitor and the topic tools about every topic: the remote readers
// and writers (their participant's name, the type and QoS they offer or request), and the
// deadline each writer offers (against which late samples are counted).
#pragma once

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

namespace heli {

class DiscoveryTracker : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  struct Endpoints {
    int readers = 0, writers = 0;
    double offered_deadline = 0;  // s, the shortest a writer offers; 0 = none
  };
  Endpoints of(const std::string& topic) const;

  // One discovered reader or writer.
  struct Endpoint {
    std::string participant;  // the participant's name (a heli node's name), or its GUID prefix
    std::string type;         // registered type name, e.g. heli::msg::Measurement
    std::string qos;          // "reliable, transient-local, deadline 0.2 s, liveliness automatic 1 s"
  };
  struct TopicEndpoints {
    std::vector<Endpoint> writers, readers;
  };
  // Every topic seen, by name.
  std::map<std::string, TopicEndpoints> topics() const;

  void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override;
  void on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant*,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override;
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override;

 private:
  struct Found {
    std::string prefix;  // GUID prefix of the participant
    std::string type, qos;
    double deadline = 0;  // s, 0 = none
  };
  struct Topic {
    std::map<std::string, Found> readers, writers;  // by GUID
  };
  Endpoint endpoint(const Found& f) const;
  mutable std::mutex mutex_;
  std::map<std::string, Topic> topics_;
  std::map<std::string, std::string> participants_;  // GUID prefix -> name
};

}  // namespace heli
