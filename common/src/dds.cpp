#include "heli/common/dds.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>

namespace heli {
namespace {

eprosima::fastrtps::Duration_t duration(double seconds) {
  const auto whole = static_cast<std::int32_t>(seconds);
  return {whole, static_cast<std::uint32_t>((seconds - whole) * 1e9)};
}

// The parts of writer and reader QoS that must agree (topics.hpp says why).
template <class Qos>
void common_qos(Qos& qos, topics::QosClass qos_class, const QosOptions& options) {
  qos.data_sharing().off();
  qos.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  qos.liveliness().kind = fdds::AUTOMATIC_LIVELINESS_QOS;
  qos.liveliness().lease_duration = duration(1.0);
  qos.liveliness().announcement_period = duration(0.25);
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

}  // namespace

Participant::Participant(int domain, const std::string& name, fdds::DomainParticipantListener* listener) {
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  fdds::DomainParticipantQos qos = factory->get_default_participant_qos();  // honours XML profiles
  qos.name("heli_" + name);
  // UDPv4 alone unless an XML profile says otherwise: on these machines loopback UDP beat the
  // shared-memory transport in the lockstep chain (3600 vs 2200 steps/s), and it is what a
  // controller on another host needs anyway.
  if (std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE") == nullptr) {
    qos.transport().use_builtin_transports = false;
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    // A process starved of CPU for a moment (a loaded machine) must not lose datagrams from a
    // full socket buffer: each loss costs a heartbeat period before the reliable writer resends.
    udp->receiveBufferSize = socket_buffer_bytes();
    qos.transport().user_transports.push_back(udp);
  }
  participant_ = factory->create_participant(domain, qos, listener);
  if (participant_ == nullptr)
    throw std::runtime_error("cannot create a DDS participant on domain " + std::to_string(domain));
  publisher_ = participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher_ == nullptr || subscriber_ == nullptr)
    throw std::runtime_error("cannot create the DDS publisher or subscriber");
}

Participant::~Participant() {
  participant_->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

fdds::Topic* Participant::topic(const char* name, fdds::TopicDataType* type) {
  fdds::TypeSupport support(type);
  auto found = topics_.find(name);
  if (found != topics_.end()) return found->second;
  support.register_type(participant_);
  fdds::Topic* t = participant_->create_topic(name, support.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  if (t == nullptr) throw std::runtime_error(std::string("cannot create topic ") + name);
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
  if (qos_class == topics::QosClass::loop) keep_loop_samples(qos.resource_limits());
  // A fast heartbeat lets wait_acknowledged() return within ~0.1 s instead of the default 3 s;
  // on the loop it is what a lost datagram costs before the writer resends it, so 25 ms there,
  // well inside the 200 ms failsafe window.
  qos.reliable_writer_qos().times.heartbeatPeriod = duration(qos_class == topics::QosClass::loop ? 0.025 : 0.1);
  common_qos(qos, qos_class, durable);
  return qos;
}

fdds::DataReaderQos Participant::reader_qos(topics::QosClass qos_class, ReaderHistory history,
                                            const QosOptions& options) const {
  fdds::DataReaderQos qos = subscriber_->get_default_datareader_qos();
  qos.history().kind = history == ReaderHistory::latest ? fdds::KEEP_LAST_HISTORY_QOS : fdds::KEEP_ALL_HISTORY_QOS;
  qos.history().depth = 1;
  if (history != ReaderHistory::latest && qos_class == topics::QosClass::loop) keep_loop_samples(qos.resource_limits());
  QosOptions durable = options;
  durable.durable = history == ReaderHistory::record;
  common_qos(qos, qos_class, durable);
  return qos;
}

}  // namespace heli
