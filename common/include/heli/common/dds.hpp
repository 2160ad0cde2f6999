// One small RAII wrapper that owns a node's DDS entities (participant, publisher, subscriber,
// topics, writers, readers), with the QoS of topics.hpp. Throws std::runtime_error naming the
// entity that could not be created.
#pragma once

#include <condition_variable>
#include <functional>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <memory>
#include <mutex>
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

// Wakes a node's thread when one of its readers has data (signalled from the DDS listener
// thread) or a timeout passes. Nodes wait in short slices and check their stop flag in between.
class Waiter {
 public:
  // True if data arrived before the timeout.
  bool wait(double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex_);
    const bool woke = ready_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return pending_; });
    pending_ = false;
    return woke;
  }
  void notify() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      pending_ = true;
    }
    ready_.notify_one();
  }

 private:
  std::mutex mutex_;
  std::condition_variable ready_;
  bool pending_ = false;
};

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
    return take(sample, info);
  }
  bool take(T& sample, fdds::SampleInfo& info) {
    while (reader_->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK)
      if (info.valid_data) return true;
    return false;
  }
  int matched() const {
    fdds::SubscriptionMatchedStatus s;
    reader_->get_subscription_matched_status(s);
    return s.current_count;
  }
  // Calls `callback` on the DDS receive thread whenever data arrives. Reacting right there saves
  // a thread wake-up per hop, which is most of the latency of a lockstep chain.
  // An empty callback removes it.
  void on_data(std::function<void()> callback) {
    reader_->set_listener(nullptr);
    listener_.reset();
    if (!callback) return;
    listener_ = std::make_unique<Listener>(std::move(callback));
    reader_->set_listener(listener_.get(), fdds::StatusMask::data_available());
  }
  // Wakes `waiter` whenever data arrives.
  void notify(Waiter& waiter) {
    on_data([&waiter] { waiter.notify(); });
  }

 private:
  friend class Participant;
  struct Listener : fdds::DataReaderListener {
    explicit Listener(std::function<void()> f) : callback(std::move(f)) {}
    void on_data_available(fdds::DataReader*) override { callback(); }
    std::function<void()> callback;
  };
  explicit Reader(fdds::DataReader* r) : reader_(r) {}
  fdds::DataReader* reader_;
  std::unique_ptr<Listener> listener_;

 public:
  Reader(Reader&&) = default;
  ~Reader() {
    if (listener_) reader_->set_listener(nullptr);  // no callback into a destroyed listener
  }
};

class Participant {
 public:
  // `listener` (optional) gets the discovery callbacks from the very start: set later, it would
  // miss the peers discovered in between.
  Participant(int domain, const std::string& name, fdds::DomainParticipantListener* listener = nullptr);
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

}  // namespace heli
