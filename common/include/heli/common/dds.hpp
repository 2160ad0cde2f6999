// One small RAII wrapper that owns a node's DDS entities (participant, publisher, subscriber,
// topics, writers, readers), with the QoS of topics.hpp. Throws std::runtime_error naming the
// entity that could not be created.
#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <memory>
#include <mutex>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "heli/common/dds_settings.hpp"
#include "heli/common/topics.hpp"

namespace heli {

namespace fdds = eprosima::fastdds::dds;

// Which history a reader keeps: the loop acts on the newest sample only, a viewer on all that
// arrive, a recorder on all, also those a writer wrote before it matched the recorder (a writer
// matches a reader some time after the reader matched it: without them, a recording could miss
// the first samples of a run).
enum class ReaderHistory { latest, all, record };

// A writer's liveliness, as a reader sees it change: alive (matched, or asserted again), lost
// (its lease expired: the writer's owner stopped asserting it) or gone (unmatched: it was deleted
// or its participant left).
enum class Liveliness { alive, lost, gone };

struct QosOptions {
  double deadline = 0;  // s, on loop topics; 0 = none
  // > 0: MANUAL_BY_TOPIC liveliness with this lease (s): the writer is alive only while its
  // owner asserts it (heli/node_state: the node's heartbeat); a reader requests it the same way.
  double heartbeat_lease = 0;
  bool durable = false;  // loop topics: TRANSIENT_LOCAL (set for writers and recording readers)
  bool accept_volatile = false;  // readers of durable topics: VOLATILE, so volatile writers match
  // ReaderHistory::latest: how many samples it keeps. A topic is keyless, so one per writer it
  // must not miss: the plant's command reader keeps a primary's and a hot standby's, since with
  // one a standby's command for k overwrote the primary's and the lockstep plant waited for it.
  int depth = 1;
};

// The heartbeat of this process's node (NodeLifecycle registers its heli/node_state writer).
// Called by every wait of a node's main thread, so a frozen or deadlocked main loop stops
// asserting liveliness while a loop that waits does not. Cheap: asserts at most every 0.1 s.
void beat_heartbeat();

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

// The DDS identity of a written sample (writer GUID, sequence number): a reply names its request
// by it (related sample identity).
using SampleIdentity = eprosima::fastrtps::rtps::SampleIdentity;

// The participants whose readers a writer has matched. A writer matches a reader some time
// after the reader matched it, so a consumer that says ready may not be reached yet: what a
// producer writes before is lost to it (a volatile reader gets nothing written before its match).
class MatchedReaders : public fdds::DataWriterListener {
 public:
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& status) override {
    const auto participant = eprosima::fastrtps::rtps::iHandle2GUID(status.last_subscription_handle).guidPrefix;
    std::lock_guard<std::mutex> lock(mutex_);
    count_ = status.current_count;
    if (status.current_count_change > 0) participants_.insert(participant);
    auto found = participants_.find(participant);
    if (status.current_count_change < 0 && found != participants_.end()) participants_.erase(found);
  }
  bool includes(const eprosima::fastrtps::rtps::GuidPrefix_t& participant) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return participants_.count(participant) > 0;
  }
  int count() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_;
  }

 private:
  mutable std::mutex mutex_;
  std::multiset<eprosima::fastrtps::rtps::GuidPrefix_t> participants_;  // one entry per matched reader
  int count_ = 0;  // matched readers, as the last callback's status says
};

template <class T>
class Writer {
 public:
  bool write(const T& sample) { return writer_->write(const_cast<T*>(&sample)); }
  // Writes a request; `identity` is what its replies will name.
  bool write(const T& sample, SampleIdentity& identity) {
    eprosima::fastrtps::rtps::WriteParams params;
    const bool ok = writer_->write(const_cast<T*>(&sample), params);
    identity = params.sample_identity();
    return ok;
  }
  // Writes the reply to the request `request` (the request's SampleInfo::sample_identity).
  bool reply(const T& sample, const SampleIdentity& request) {
    eprosima::fastrtps::rtps::WriteParams params;
    params.related_sample_identity(request);
    return writer_->write(const_cast<T*>(&sample), params);
  }
  // Blocks until every matched reader has acknowledged what was written (before a node exits),
  // in slices of up to 50 ms between which the node's heartbeat goes on, none past `timeout_s`.
  // True at once if no reader is matched.
  bool wait_acknowledged(double timeout_s) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
      const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
      const eprosima::fastrtps::Duration_t slice(static_cast<long double>(std::clamp(left, 0.0, 0.05)));
      if (writer_->wait_for_acknowledgments(slice) == ReturnCode_t::RETCODE_OK) return true;
      if (std::chrono::steady_clock::now() >= deadline) return false;
      beat_heartbeat();
    }
  }
  void assert_liveliness() { writer_->assert_liveliness(); }
  // Identifies this writer in a reader's SampleInfo::publication_handle.
  fdds::InstanceHandle_t handle() const { return writer_->get_instance_handle(); }
  // Counted by the listener: reading the status here would reset its count change, and a
  // listener called in between saw no change and missed that reader (a loaded plant waited 30 s
  // for "the estimator's" reader among 3 matched).
  int matched() const { return matched_readers_->count(); }
  // True if this writer has matched a reader of that participant.
  bool reaches(const eprosima::fastrtps::rtps::GuidPrefix_t& participant) const {
    return matched_readers_->includes(participant);
  }

 private:
  friend class Participant;
  Writer(fdds::DataWriter* w, const MatchedReaders* matched) : writer_(w), matched_readers_(matched) {}
  fdds::DataWriter* writer_;
  const MatchedReaders* matched_readers_;  // owned by the participant
};

// s a node leaving waits, for all its writers together, until their readers have acknowledged
// its last samples: the recorder has them all once the node is gone (heli sim stops it then).
constexpr double kExitAckTimeout = 2.0;

// Within one kExitAckTimeout for every writer, so a reader that died unannounced (matched until
// its participant's 20 s lease ends) costs the timeout once, not once per writer.
template <class... W>
bool wait_acknowledged_at_exit(W&... writers) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(kExitAckTimeout);
  const auto left = [&] { return std::max(0.0, std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count()); };
  bool all = true;
  ((all = writers.wait_acknowledged(left()) && all), ...);
  return all;
}

// A reader's DDS listener, with the callbacks its owner sets. Installed when the reader is made
// and owned by the participant, so it outlives the DataReader: a callback can run on a DDS
// thread at any time until then (while a node stops, too), and a listener replaced or destroyed
// under a running callback is a use-after-free (a stopping estimator once died of SIGSEGV).
struct ReaderCallbacks : fdds::DataReaderListener {
  void on_data_available(fdds::DataReader*) override {
    std::lock_guard<std::mutex> lock(mutex);
    if (data) data();
  }
  void on_liveliness_changed(fdds::DataReader*, const fdds::LivelinessChangedStatus& s) override {
    std::lock_guard<std::mutex> lock(mutex);
    if (!liveliness) return;
    const Liveliness change = s.alive_count_change > 0       ? Liveliness::alive
                              : s.not_alive_count_change > 0 ? Liveliness::lost
                                                             : Liveliness::gone;
    liveliness(s.last_publication_handle, change);
  }
  std::mutex mutex;  // held while a callback runs, so replacing one waits for it
  std::function<void()> data;
  std::function<void(const fdds::InstanceHandle_t&, Liveliness)> liveliness;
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
  // An empty callback removes it; it returns once a callback in progress has finished.
  void on_data(std::function<void()> callback) {
    std::lock_guard<std::mutex> lock(callbacks_->mutex);
    callbacks_->data = std::move(callback);
  }
  // Calls `callback(writer, change)` on a DDS thread whenever a matched writer's liveliness
  // changes.
  void on_liveliness(std::function<void(const fdds::InstanceHandle_t&, Liveliness)> callback) {
    std::lock_guard<std::mutex> lock(callbacks_->mutex);
    callbacks_->liveliness = std::move(callback);
  }
  // Wakes `waiter` whenever data arrives.
  void notify(Waiter& waiter) {
    on_data([&waiter] { waiter.notify(); });
  }

 private:
  friend class Participant;
  Reader(fdds::DataReader* r, ReaderCallbacks* callbacks) : reader_(r), callbacks_(callbacks) {}
  fdds::DataReader* reader_;
  ReaderCallbacks* callbacks_;  // owned by the participant
};

// Takes a durable topic (set-points) from heli's writers, which are durable so that a reader
// that joins late still gets everything, and from volatile ones, the DDS default of other
// vendors and ROS 2, which a durable reader refuses as incompatible: two readers, and each
// sample, which both may deliver, taken once (by its DDS identity).
template <class T>
class AnyDurabilityReader {
 public:
  AnyDurabilityReader(Reader<T> durable, Reader<T> open) : durable_(std::move(durable)), open_(std::move(open)) {}
  bool take(T& sample, fdds::SampleInfo& info) {
    while (durable_.take(sample, info) || open_.take(sample, info))
      if (seen_.insert(info.sample_identity).second) return true;
    return false;
  }
  // Every writer matches the volatile reader, durable ones the other as well.
  int matched() const { return open_.matched(); }

 private:
  Reader<T> durable_, open_;
  std::set<SampleIdentity> seen_;
};

// s a participant's deletion may take where deletions are bounded, and s the stack of a hung
// one then takes to write (node.hpp adds up a node's stop).
constexpr double kTeardownPatience = 1.5;
constexpr double kStackDumpWait = 0.3;
// The exit code of a process whose participant's deletion did not finish within the patience.
constexpr int kDeletionHungExit = 70;

// From now on a participant's deletion that outlasts kTeardownPatience (a hang in Fast DDS) ends
// the process with kDeletionHungExit, after its log has the deleting thread's stack. heli's main
// asks for it, so that a node always stops; a test binary waits.
void bound_participant_deletions();

class Participant {
 public:
  // `listener` (optional) gets the discovery callbacks from the very start: set later, it would
  // miss the peers discovered in between.
  Participant(const DdsSettings& settings, const std::string& name, fdds::DomainParticipantListener* listener = nullptr);
  // Deletes the participant and all it holds (bound_participant_deletions() bounds it).
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  template <class T>
  Writer<T> writer(const QosOptions& options = {}) {
    using Tr = topics::Traits<T>;
    // The listener from the start: set later, it would miss the readers matched in between. It
    // lives as long as the participant: a match callback can run on a DDS thread while a node
    // is stopping (its peers leave), until the writer is deleted with the participant.
    auto& matched = *writer_listeners_.emplace_back(std::make_unique<MatchedReaders>());
    fdds::DataWriter* w = publisher_->create_datawriter(topic(Tr::name, new typename Tr::PubSubType()),
                                                        writer_qos(Tr::qos, options), &matched,
                                                        fdds::StatusMask::publication_matched());
    if (w == nullptr) throw std::runtime_error(std::string("cannot create a writer for ") + Tr::name);
    return Writer<T>(w, &matched);
  }

  template <class T>
  Reader<T> reader(ReaderHistory history, const QosOptions& options = {}) {
    using Tr = topics::Traits<T>;
    auto& callbacks = *reader_listeners_.emplace_back(std::make_unique<ReaderCallbacks>());
    fdds::StatusMask mask = fdds::StatusMask::data_available();
    mask << fdds::StatusMask::liveliness_changed();
    fdds::DataReader* r = subscriber_->create_datareader(topic(Tr::name, new typename Tr::PubSubType()),
                                                        reader_qos(Tr::qos, history, options), &callbacks, mask);
    if (r == nullptr) throw std::runtime_error(std::string("cannot create a reader for ") + Tr::name);
    return Reader<T>(r, &callbacks);
  }

  template <class T>
  AnyDurabilityReader<T> any_durability_reader(ReaderHistory history) {
    QosOptions open;
    open.accept_volatile = true;
    return {reader<T>(history), reader<T>(history, open)};
  }

 private:
  fdds::Topic* topic(const char* name, fdds::TopicDataType* type);
  fdds::DataWriterQos writer_qos(topics::QosClass qos, const QosOptions& options) const;
  fdds::DataReaderQos reader_qos(topics::QosClass qos, ReaderHistory history,
                                 const QosOptions& options) const;

  std::string name_;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, fdds::Topic*> topics_;
  // Destroyed after the writers and readers (the participant's destructor deletes them).
  std::vector<std::unique_ptr<MatchedReaders>> writer_listeners_;
  std::vector<std::unique_ptr<ReaderCallbacks>> reader_listeners_;
  bool data_sharing_ = false;
  bool ros2_names_ = false;
  LoopDelivery loop_delivery_ = LoopDelivery::best_effort;
};

}  // namespace heli
