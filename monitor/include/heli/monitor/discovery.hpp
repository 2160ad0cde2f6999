// What DDS discovery tells the monitor about every topic: the remote readers and writers, and
// the deadline each writer offers (against which late samples are counted).
#pragma once

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <map>
#include <mutex>
#include <set>
#include <string>

namespace heli {

class DiscoveryTracker : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  struct Endpoints {
    int readers = 0, writers = 0;
    double offered_deadline = 0;  // s, the shortest a writer offers; 0 = none
  };
  Endpoints of(const std::string& topic) const;

  void on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant*,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override;
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override;

 private:
  struct Topic {
    std::set<std::string> readers;
    std::map<std::string, double> writers;  // guid -> offered deadline (s, 0 = none)
  };
  mutable std::mutex mutex_;
  std::map<std::string, Topic> topics_;
};

}  // namespace heli
