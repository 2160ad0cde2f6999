#include "heli/common/dds.hpp"
#include "heli/common/dds_security.hpp"

#include "bounded_deletion.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastdds/rtps/transport/ChainingTransport.h>
#include <fastdds/rtps/transport/ChainingTransportDescriptor.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <algorithm>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
#include <vector>

namespace heli {
namespace {

eprosima::fastrtps::Duration_t duration(double seconds) {
  const auto whole = static_cast<std::int32_t>(seconds);
  return {whole, static_cast<std::uint32_t>((seconds - whole) * 1e9)};
}

// s a reader waits before it answers a writer's heartbeat (Fast DDS's default).
constexpr double kAckDelay = 0.005;

// The parts of writer and reader QoS that must agree (topics.hpp says why).
template <class Qos>
void common_qos(Qos& qos, topics::QosClass qos_class, const QosOptions& options, bool data_sharing) {
  // Data-sharing delivers through shared memory between processes of one host, where the
  // transports allow it (Fast DDS falls back to the transport where the QoS does not).
  if (data_sharing)
    qos.data_sharing().automatic();
  else
    qos.data_sharing().off();
  qos.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  if (options.heartbeat_lease > 0) {
    qos.liveliness().kind = fdds::MANUAL_BY_TOPIC_LIVELINESS_QOS;
    qos.liveliness().lease_duration = duration(options.heartbeat_lease);
  }
  if (qos_class == topics::QosClass::loop) {
    qos.durability().kind = options.durable ? fdds::TRANSIENT_LOCAL_DURABILITY_QOS : fdds::VOLATILE_DURABILITY_QOS;
    if (options.deadline > 0) qos.deadline().period = duration(options.deadline);
    return;
  }
  if (qos_class == topics::QosClass::request) {
    qos.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    qos.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
    return;
  }
  if (qos_class == topics::QosClass::reply) {
    qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
    qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    qos.history().depth = topics::kLoopWriterDepth;
    return;
  }
  qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  if (qos_class == topics::QosClass::schedule) {
    qos.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  } else {
    qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    qos.history().depth = 1;
  }
}

// Writers offer AUTOMATIC liveliness with a 1 s lease, so a reader that asks for it (a monitor)
// notices a crashed process within a second. Readers ask for the default, an infinite lease,
// unless they supervise heartbeats (QosOptions::heartbeat_lease): a finite lease on the reader
// side runs Fast DDS 2.9's reader liveliness code on every sample received, where a recorder and
// a controller were seen to crash (SIGBUS, SIGSEGV in WLP::sub_liveliness_changed) as their
// readers were created while data arrived.
void offer_liveliness(fdds::LivelinessQosPolicy& liveliness, const QosOptions& options) {
  if (options.heartbeat_lease > 0) return;  // the heartbeat's (common_qos)
  liveliness.kind = fdds::AUTOMATIC_LIVELINESS_QOS;
  liveliness.lease_duration = duration(1.0);
  liveliness.announcement_period = duration(0.25);
}

// A loop reader of the newest sample (topics.hpp): best effort unless lockstep asks for every
// sample. Its writer stays reliable for the recorder, and a reliable writer never resends to a
// best-effort reader.
void deliver_loop(fdds::DataReaderQos& qos, LoopDelivery delivery) {
  if (delivery == LoopDelivery::best_effort) qos.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
}

// A loop topic is keyless (one instance): room for kLoopWriterDepth samples of it, as much as a
// writer keeps for a reader that lags.
void keep_loop_samples(fdds::ResourceLimitsQosPolicy& limits) {
  limits.max_instances = 1;
  limits.max_samples = topics::kLoopWriterDepth;
  limits.max_samples_per_instance = topics::kLoopWriterDepth;
}

// 4 MiB, or as much as the system allows (net.core.rmem_max); its default is 208 KiB.
std::uint32_t socket_buffer_bytes() {
  std::uint64_t max = 0;
  std::ifstream("/proc/sys/net/core/rmem_max") >> max;
  return std::uint32_t(std::min<std::uint64_t>(max > 0 ? max : 212992, 4u << 20));
}

// "ADDRESS" or "ADDRESS:PORT" (the config checked the form) as a UDPv4 locator; port 0 when none,
// which Fast DDS expands to the domain's ports of the first participants of that host.
eprosima::fastrtps::rtps::Locator_t udp_locator(const std::string& peer) {
  using eprosima::fastrtps::rtps::IPLocator;
  eprosima::fastrtps::rtps::Locator_t locator;
  locator.kind = LOCATOR_KIND_UDPv4;
  const std::size_t colon = peer.find(':');
  IPLocator::setIPv4(locator, peer.substr(0, colon));
  if (colon != std::string::npos) locator.port = std::uint32_t(std::stoul(peer.substr(colon + 1)));
  return locator;
}

// An initial peer without a port is tried on the ports of this many participants of its host:
// a whole heli system (plant, estimator, controller, standby, set-points, recorder, launcher,
// monitor and tools).
constexpr std::uint32_t kPeerParticipants = 12;

namespace rtps = eprosima::fastdds::rtps;

// A lossy, slow network in front of a participant (`faults.*`): each datagram it receives is
// dropped with probability drop_percent, and the others are handed on delay_ms later, in order,
// by a thread of its own (a sleep in the receive thread would add up over a burst). Whole
// datagrams, discovery included, as a real link loses them.
class FaultyTransport : public rtps::ChainingTransport {
 public:
  FaultyTransport(const rtps::ChainingTransportDescriptor& descriptor, const LinkFaults& faults)
      : ChainingTransport(descriptor), faults_(faults), random_(std::random_device{}()) {
    if (faults_.delay_ms > 0) delivery_ = std::thread([this] { deliver_delayed(); });
  }
  ~FaultyTransport() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
      queue_.clear();
    }
    wake_.notify_one();
    if (delivery_.joinable()) delivery_.join();
  }

  bool send(eprosima::fastrtps::rtps::SenderResource* low, const eprosima::fastrtps::rtps::octet* buffer,
            std::uint32_t size, eprosima::fastrtps::rtps::LocatorsIterator* begin,
            eprosima::fastrtps::rtps::LocatorsIterator* end,
            const std::chrono::steady_clock::time_point& timeout) override {
    return low->send(buffer, size, begin, end, timeout);
  }

  void receive(rtps::TransportReceiverInterface* next, const eprosima::fastrtps::rtps::octet* buffer,
               std::uint32_t size, const eprosima::fastrtps::rtps::Locator_t& local,
               const eprosima::fastrtps::rtps::Locator_t& remote) override {
    std::unique_lock<std::mutex> lock(mutex_);
    if (std::uniform_real_distribution<double>(0, 100)(random_) < faults_.drop_percent) return;
    if (faults_.delay_ms <= 0) {
      lock.unlock();
      next->OnDataReceived(buffer, size, local, remote);
      return;
    }
    const auto due = std::chrono::steady_clock::now() + std::chrono::microseconds(std::int64_t(faults_.delay_ms * 1e3));
    queue_.push_back({due, next, std::vector<eprosima::fastrtps::rtps::octet>(buffer, buffer + size), local, remote});
    wake_.notify_one();
  }

  rtps::TransportDescriptorInterface* get_configuration() override { return low_level_transport_->get_configuration(); }

  // No datagram is handed to a receiver after its channel closed (the receiver goes with it).
  bool CloseInputChannel(const eprosima::fastrtps::rtps::Locator_t& locator) override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.clear();
    }
    return ChainingTransport::CloseInputChannel(locator);
  }

 private:
  struct Datagram {
    std::chrono::steady_clock::time_point due;
    rtps::TransportReceiverInterface* next;
    std::vector<eprosima::fastrtps::rtps::octet> bytes;
    eprosima::fastrtps::rtps::Locator_t local, remote;
  };

  // Hands each datagram on at its due time, holding the lock so that a channel cannot close
  // during the hand-over.
  void deliver_delayed() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stopping_) {
      if (queue_.empty()) {
        wake_.wait(lock);
        continue;
      }
      if (std::chrono::steady_clock::now() < queue_.front().due) {
        wake_.wait_until(lock, queue_.front().due);
        continue;
      }
      Datagram d = std::move(queue_.front());
      queue_.pop_front();
      d.next->OnDataReceived(d.bytes.data(), std::uint32_t(d.bytes.size()), d.local, d.remote);
    }
  }

  LinkFaults faults_;
  std::mt19937 random_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Datagram> queue_;
  bool stopping_ = false;
  std::thread delivery_;
};

struct FaultyTransportDescriptor : rtps::ChainingTransportDescriptor {
  FaultyTransportDescriptor(std::shared_ptr<rtps::TransportDescriptorInterface> udp, const LinkFaults& f)
      : ChainingTransportDescriptor(std::move(udp)), faults(f) {}
  rtps::TransportInterface* create_transport() const override { return new FaultyTransport(*this, faults); }
  LinkFaults faults;
};

// The UDP transport as configured, behind the injected faults if there are any.
std::shared_ptr<rtps::TransportDescriptorInterface> with_faults(std::shared_ptr<rtps::UDPv4TransportDescriptor> udp,
                                                                const LinkFaults& faults) {
  if (!faults.any()) return udp;
  return std::make_shared<FaultyTransportDescriptor>(std::move(udp), faults);
}

void use_transports(fdds::DomainParticipantQos& qos, const DdsSettings& settings) {
  if (settings.transport == DdsTransport::automatic) return;  // the built-ins
  qos.transport().use_builtin_transports = false;
  if (settings.transport == DdsTransport::shm) {
    qos.transport().user_transports.push_back(std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
    return;
  }
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  // A process starved of CPU for a moment (a loaded machine) must not lose datagrams from a
  // full socket buffer: each loss costs a heartbeat period before the reliable writer resends.
  udp->receiveBufferSize = socket_buffer_bytes();
  udp->interfaceWhiteList = settings.interfaces;
  // Fast DDS 2.9 sends to a peer of its own host through loopback, whatever that peer's
  // whitelist: without loopback in it, a node restricted to its network address never hears a
  // discovery server or node on its own host (eProsima/Fast-DDS#3733, fixed after 2.9).
  if (!settings.interfaces.empty() &&
      std::find(settings.interfaces.begin(), settings.interfaces.end(), "127.0.0.1") == settings.interfaces.end())
    udp->interfaceWhiteList.push_back("127.0.0.1");
  udp->maxInitialPeersRange = kPeerParticipants;
  qos.transport().user_transports.push_back(with_faults(udp, settings.faults));
}

void use_discovery(fdds::DomainParticipantQos& qos, const DdsSettings& settings) {
  auto& builtin = qos.wire_protocol().builtin;
  // After its first 5 announcements (0.5 s), a participant announces itself every 3 s by
  // default: one lost exchange on a busy machine then hid it for up to 3 s (`heli topics`, which
  // listens 2 s, missed the plant and estimator of a running flight). Every 0.5 s repairs it in
  // time, for one small multicast datagram per participant.
  builtin.discovery_config.leaseDuration_announcementperiod = {0, 500000000};
  for (const std::string& peer : settings.initial_peers) builtin.initialPeersList.push_back(udp_locator(peer));
  if (settings.discovery_server.empty()) return;
  // A client of the server `fastdds discovery -i 0 -l ADDRESS -p PORT` (server id 0's GUID).
  std::string server = settings.discovery_server;
  if (server.find(':') == std::string::npos) server += ":" + std::to_string(eprosima::fastdds::rtps::DEFAULT_ROS2_SERVER_PORT);
  builtin.discovery_config.discoveryProtocol = eprosima::fastrtps::rtps::DiscoveryProtocol::CLIENT;
  if (!eprosima::fastdds::rtps::load_environment_server_info(server, builtin.discovery_config.m_DiscoveryServers))
    throw std::runtime_error("dds.discovery_server = '" + settings.discovery_server + "': not a server address");
}

// ROS 2's names on the wire (its rmw conventions): topic "rt/" + name, type
// "module::msg::dds_::Type_" for "module::msg::Type".
std::string ros2_topic_name(const std::string& name) { return "rt/" + name; }
std::string ros2_type_name(const std::string& type) {
  const std::size_t last = type.rfind("::");
  const std::size_t cut = last == std::string::npos ? 0 : last + 2;
  return type.substr(0, cut) + "dds_::" + type.substr(cut) + "_";
}

// Every file a dds.sec.* property of an XML profile names must exist: Fast DDS only logs a
// missing one, and a participant may start unsecured.
void check_property_files(const fdds::DomainParticipantQos& qos) {
  for (const auto& property : qos.properties().properties()) {
    const std::string& value = property.value();
    if (property.name().rfind("dds.sec.", 0) != 0 || value.rfind("file:", 0) != 0) continue;
    std::error_code ec;
    const std::size_t path = value.rfind("file://", 0) == 0 ? 7 : 5;
    if (!std::filesystem::is_regular_file(value.substr(path), ec))
      throw DdsSettingsError("XML profile (FASTRTPS_DEFAULT_PROFILES_FILE): " + property.name() + " = " + value +
                             ": no such file");
  }
}

}  // namespace

Participant::Participant(const DdsSettings& settings, const std::string& name, fdds::DomainParticipantListener* listener) {
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  // FASTRTPS_DEFAULT_PROFILES_FILE (or DEFAULT_FASTRTPS_PROFILES.xml): Fast DDS reads it on the
  // first participant, after this QoS was taken; loaded first, its default profile is the QoS.
  if (factory->load_profiles() != ReturnCode_t::RETCODE_OK)
    throw DdsSettingsError("cannot load the Fast DDS XML profiles (FASTRTPS_DEFAULT_PROFILES_FILE)");
  fdds::DomainParticipantQos qos = factory->get_default_participant_qos();
  check_property_files(qos);
  qos.name("heli_" + name);
  if (std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE") == nullptr) use_transports(qos, settings);
  use_discovery(qos, settings);
  if (!settings.security_dir.empty()) {
    const SecurityFiles files = security_files(settings.security_dir, name);
    check_security_files(files);
    use_security(qos, files);
  }
  name_ = name;
  data_sharing_ = settings.transport != DdsTransport::udp;
  ros2_names_ = settings.ros2_names;
  loop_delivery_ = settings.loop_delivery;
  const int domain = settings.domain;
  // The listener takes what the participant discovers, not its readers' data: with "data on
  // readers" in its mask (Fast DDS's default, all()), Fast DDS would call the listener's
  // on_data_on_readers in place of each reader's on_data_available.
  const fdds::StatusMask mask = fdds::StatusMask::all() >> fdds::StatusMask::data_on_readers();
  participant_ = factory->create_participant(domain, qos, listener, mask);
  if (participant_ == nullptr)
    throw std::runtime_error("cannot create a DDS participant on domain " + std::to_string(domain));
  publisher_ = participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher_ == nullptr || subscriber_ == nullptr)
    throw std::runtime_error("cannot create the DDS publisher or subscriber");
}

namespace {

// Fast DDS 2.9 releases a writer's samples in its destructor without the lock its periodic
// heartbeat takes, which can then spin for ever (eProsima/Fast-DDS#4076, fixed in 2.10+; seen
// here with the deep durable loop writers). Emptied first, under the lock, nothing is released
// unprotected.
void delete_participant(fdds::DomainParticipant* participant, fdds::Publisher* publisher) {
  std::vector<fdds::DataWriter*> writers;
  publisher->get_datawriters(writers);
  for (fdds::DataWriter* w : writers) {
    std::size_t removed = 0;
    w->clear_history(&removed);
  }
  participant->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant);
}

}  // namespace

Participant::~Participant() {
  fdds::DomainParticipant* participant = participant_;
  fdds::Publisher* publisher = publisher_;
  delete_within_patience([=] { delete_participant(participant, publisher); }, name_);
}

fdds::Topic* Participant::topic(const char* name, fdds::TopicDataType* type) {
  fdds::TypeSupport support(type);
  auto found = topics_.find(name);
  if (found != topics_.end()) return found->second;
  if (ros2_names_) type->setName(ros2_type_name(type->getName()).c_str());
  support.register_type(participant_);
  const std::string wire_name = ros2_names_ ? ros2_topic_name(name) : name;
  fdds::Topic* t = participant_->create_topic(wire_name, support.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  if (t == nullptr) throw std::runtime_error("cannot create topic " + wire_name);
  topics_.emplace(name, t);
  return t;
}

fdds::DataWriterQos Participant::writer_qos(topics::QosClass qos_class, const QosOptions& options) const {
  fdds::DataWriterQos qos = publisher_->get_default_datawriter_qos();
  // Loop writers keep their samples for a recorder that matches late; loop readers ask for none.
  QosOptions durable = options;
  durable.durable = true;
  qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = topics::kLoopWriterDepth;
  if (qos_class == topics::QosClass::loop) {
    keep_loop_samples(qos.resource_limits());
    // The whole history at start-up, so that its changes and payloads are not allocated sample by
    // sample while it fills (a fifth of a node's allocations a sample). It is the memory that a
    // flight of kLoopWriterDepth samples reaches anyway: 3-8 MB a node, within 30 MB (bench.sh).
    qos.resource_limits().allocated_samples = topics::kLoopWriterDepth;
  }
  // Readers acknowledge on a heartbeat, which a writer sends only while a sample is unacknowledged:
  // a fast one lets wait_acknowledged() return within 10 ms (every node waits so at exit) instead
  // of Fast DDS's 3 s. On the loop it is also what a lost datagram costs before the writer
  // resends it, and samples stream there: 25 ms, well inside the 200 ms failsafe window.
  qos.reliable_writer_qos().times.heartbeatPeriod = duration(qos_class == topics::QosClass::loop ? 0.025 : 0.01);
  // A writer ignores a NACK of a sample sent less than nackSupressionDuration ago. Fast DDS's
  // default, 0, wakes the writer's event thread for every sample and reader, and the thread
  // then contends for the writer's lock: 3-7 futex calls a lockstep sample per node. kAckDelay
  // ignores none, since a reader answers a heartbeat (sent after the sample) kAckDelay later.
  qos.reliable_writer_qos().times.nackSupressionDuration = duration(kAckDelay);
  // Once its history is full (kLoopWriterDepth samples, 410 s of flight), a Fast DDS writer adds a
  // heartbeat to every sample, and the controller's goes in a datagram of its own: a heartbeat and
  // its acknowledgement per sample and reader. The periodic heartbeat above is what the writers
  // send before the history fills; piggybacking it lowered the lockstep rate of a 2 000 s flight
  // from 4 572-4 751 to 4 109-4 300 samples/s (3 interleaved pairs).
  qos.reliable_writer_qos().disable_heartbeat_piggyback = true;
  common_qos(qos, qos_class, durable, data_sharing_);
  offer_liveliness(qos.liveliness(), options);
  return qos;
}

fdds::DataReaderQos Participant::reader_qos(topics::QosClass qos_class, ReaderHistory history,
                                            const QosOptions& options) const {
  fdds::DataReaderQos qos = subscriber_->get_default_datareader_qos();
  qos.history().kind = history == ReaderHistory::latest ? fdds::KEEP_LAST_HISTORY_QOS : fdds::KEEP_ALL_HISTORY_QOS;
  qos.history().depth = history == ReaderHistory::latest ? options.depth : 1;
  if (history != ReaderHistory::latest && qos_class == topics::QosClass::loop) keep_loop_samples(qos.resource_limits());
  QosOptions durable = options;
  durable.durable = history == ReaderHistory::record;
  qos.reliable_reader_qos().times.heartbeatResponseDelay = duration(kAckDelay);
  common_qos(qos, qos_class, durable, data_sharing_);
  if (options.accept_volatile) qos.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
  if (qos_class == topics::QosClass::loop && history == ReaderHistory::latest) deliver_loop(qos, loop_delivery_);
  return qos;
}

}  // namespace heli
