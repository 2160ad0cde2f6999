// One small RAII wrapper that owns a node's DDS entities (participant, publisher, subscriber,
// topics, writers, readers), with the QoS of topics.hpp. Throws std::runtime_error naming the
// entity that could not be created.
#pragma once

#include <fastdds/dds/core/condition/WaitSet.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <map>
#include <stdexcept>
#include <string>

#include "heli/common/topics.hpp"

namespace heli {

namespace fdds = eprosima::fastdds::dds;

// Which history a reader keeps: the loop acts on the newest sample only, a recorder on all.
enum class ReaderHistory { latest, all };

struct QosOptions {
  double deadline = 0;  // s, on loop topics; 0 = none
};

class Participant;

template <class T>
class Writer {
 public:
  bool write(const T& sample) { return writer_->write(const_cast<T*>(&sample)); }
  // Blocks until every matched reader has acknowledged what was written (before a node exits).
  bool wait_acknowledged(double timeout_s) {
    const auto whole = static_cast<std::int32_t>(timeout_s);
    return writer_->wait_for_acknowledgments({whole, std::uint32_t((timeout_s - whole) * 1e9)}) ==
           ReturnCode_t::RETCODE_OK;
  }
  int matched() const {
    fdds::PublicationMatchedStatus s;
    writer_->get_publication_matched_status(s);
    return s.current_count;
  }

 private:
  friend class Participant;
  explicit Writer(fdds::DataWriter* w) : writer_(w) {}
  fdds::DataWriter* writer_;
};

template <class T>
class Reader {
 public:
  // Takes the next valid sample; false when there is none.
  bool take(T& sample) {
    fdds::SampleInfo info;
    while (reader_->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK)
      if (info.valid_data) return true;
    return false;
  }
  int matched() const {
    fdds::SubscriptionMatchedStatus s;
    reader_->get_subscription_matched_status(s);
    return s.current_count;
  }
  int writers_alive() const {
    fdds::LivelinessChangedStatus s;
    reader_->get_liveliness_changed_status(s);
    return s.alive_count;
  }
  int deadline_misses() const {
    fdds::RequestedDeadlineMissedStatus s;
    reader_->get_requested_deadline_missed_status(s);
    return s.total_count;
  }
  fdds::Condition& data_available() { return reader_->get_statuscondition(); }

 private:
  friend class Participant;
  explicit Reader(fdds::DataReader* r) : reader_(r) {
    reader_->get_statuscondition().set_enabled_statuses(fdds::StatusMask::data_available());
  }
  fdds::DataReader* reader_;
};

class Participant {
 public:
  Participant(int domain, const std::string& name);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  template <class T>
  Writer<T> writer(const QosOptions& options = {}) {
    using Tr = topics::Traits<T>;
    fdds::DataWriter* w = publisher_->create_datawriter(
        topic(Tr::name, new typename Tr::PubSubType()), writer_qos(Tr::qos, options));
    if (w == nullptr) throw std::runtime_error(std::string("cannot create a writer for ") + Tr::name);
    return Writer<T>(w);
  }

  template <class T>
  Reader<T> reader(ReaderHistory history, const QosOptions& options = {}) {
    using Tr = topics::Traits<T>;
    fdds::DataReader* r = subscriber_->create_datareader(
        topic(Tr::name, new typename Tr::PubSubType()), reader_qos(Tr::qos, history, options));
    if (r == nullptr) throw std::runtime_error(std::string("cannot create a reader for ") + Tr::name);
    return Reader<T>(r);
  }

 private:
  fdds::Topic* topic(const char* name, fdds::TopicDataType* type);
  fdds::DataWriterQos writer_qos(topics::QosClass qos, const QosOptions& options) const;
  fdds::DataReaderQos reader_qos(topics::QosClass qos, ReaderHistory history,
                                 const QosOptions& options) const;

  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, fdds::Topic*> topics_;
};

// Blocks a node's thread until one of its readers has data or a timeout passes. Nodes wait in
// short slices and check their stop flag in between (a signal handler cannot wake a WaitSet).
class Waiter {
 public:
  void attach(fdds::Condition& condition) { waitset_.attach_condition(condition); }
  // True if data arrived before the timeout.
  bool wait(double timeout_s);

 private:
  fdds::WaitSet waitset_;
  fdds::ConditionSeq active_;
};

}  // namespace heli
