// The topics of a heli system, in one place: name, message type and QoS.
//
// | topic                  | type             | writer -> readers                          |
// |------------------------|------------------|--------------------------------------------|
// | heli/measurement       | Measurement      | plant or gateway -> estimator, recorder    |
// | heli/state_estimate    | StateEstimate    | estimator -> controller, recorder          |
// | heli/actuator_command  | ActuatorCommand  | controller -> plant, estimator, recorder   |
// | heli/controller_status | ControllerStatus | controller -> recorder, monitor            |
// | heli/plant_truth       | PlantTruth       | plant -> recorder, monitor (never the loop)|
// | heli/setpoint          | SetPoint         | scenario or `heli setpoint` -> controller  |
// | heli/setpoint_ack      | SetpointAck      | controller, gateway -> `heli setpoint`     |
// | heli/board_telemetry   | BoardTelemetry   | gateway (on-board MPC) -> recorder, monitor|
// | heli/link_status       | LinkStatus       | gateway -> recorder, monitor               |
// | heli/node_state        | NodeState        | every node -> every node                   |
// | heli/arm_request       | ArmRequest       | `heli arm` / `heli disarm` -> plant, gateway|
// | heli/arm_reply         | ArmReply         | plant, gateway -> `heli arm` / `heli disarm`|
//
// QoS, and why:
// - Loop topics (measurement, estimate, command, status, truth): writers are RELIABLE, keep the
//   last 8192 samples (TRANSIENT_LOCAL), and the recorder's readers (RELIABLE, KEEP_ALL,
//   TRANSIENT_LOCAL) hold as many, so a recorder loses nothing when it lags (a loaded machine, a
//   lockstep run at thousands of samples/s: 8192 samples are 410 s of real time), when a link
//   drops datagrams (they are resent to it), nor when a writer matches it a moment after the run
//   started (a writer sees a reader later than the reader sees the writer).
//   The loop's own readers (measurement at the estimator, estimate at the controller, command at
//   the plant and the gateway) keep only the last sample, are VOLATILE (a late joiner must not act
//   on old state) and BEST_EFFORT by default (dds.loop_delivery): a reliable resend of a lost
//   control sample takes ~100 ms on a lossy link, and a sample that arrives late is worth less
//   than the next one. A lost command is bridged by the plan the last one carried (packetized
//   predictive control, ActuatorCommand::plan); a reliable writer never resends to a best-effort
//   reader. Lockstep advances only on each reply, so a lost sample would stall a step for a
//   command timeout: `heli sim --lockstep` gives its nodes dds.loop_delivery: reliable (a
//   hand-started lockstep plant should have it too; best effort there costs a command timeout of
//   wall time per lost sample and flies the plan). Reliable costs ~40 us a hop on one host
//   (TOOLCHAIN.md).
//   Deadline = the consumer's failsafe timeout (command: 200 ms at the plant; estimate and
//   measurement: the estimate timeout), so a monitor sees the same silence the failsafe acts on;
//   none in lockstep, where wall-clock gaps mean nothing (offered_deadline, node.hpp: a reader
//   that requests a deadline then does not match). The failsafes themselves are timers in the
//   nodes, so they also work in lockstep.
// - Set-points: RELIABLE, TRANSIENT_LOCAL, KEEP_ALL: a schedule is a few entries, every one
//   matters, and a controller that joins late still receives all of it.
// - Node states: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1 per node (keyed): the latest state of
//   each node, also for late joiners; it drives the start-up handshake.
// - Arm requests: RELIABLE, VOLATILE, KEEP_ALL: each one matters, and a plant that starts later
//   must not act on an old request.
// - Replies (set-point acknowledgements, arm replies): RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 256. Discovery is
//   not symmetric: the requester's reader may have matched the replier's writer while that
//   writer has not matched the reader yet, and a volatile reply would be lost (seen on a loaded
//   machine). Durable, the reply still arrives; each names its request (DDS related sample
//   identity, or the arm request's id), so an old reply is never taken for a new one.
// - Liveliness: writers offer AUTOMATIC with a 1 s lease, so a reader that asks for a lease
//   notices a crashed process within a second. heli's readers ask for none (the DDS default,
//   AUTOMATIC with an infinite lease), so the default writers of other vendors and of ROS 2 match
//   them; freshness is the writers' deadline and the nodes' failsafe timers. The one exception
//   is the heartbeat: heli/node_state writers offer MANUAL_BY_TOPIC with a 0.75 s lease
//   (kHeartbeatLease), asserted by the node's main loop, and the launcher's reader requests it,
//   so `heli sim` names a frozen or deadlocked node, which AUTOMATIC liveliness (asserted by
//   DDS's own threads) would not; only heli nodes write that topic.
#pragma once

#include <cstdint>

#include "heli.h"
#include "heliPubSubTypes.h"

namespace heli::topics {

enum class QosClass { loop, schedule, node_state, request, reply };

template <class T>
struct Traits;

#define HELI_TOPIC(Type, topic_name, qos_class)             \
  template <>                                              \
  struct Traits<msg::Type> {                               \
    using PubSubType = msg::Type##PubSubType;              \
    static constexpr const char* name = topic_name;        \
    static constexpr QosClass qos = QosClass::qos_class;   \
  };

HELI_TOPIC(Measurement, "heli/measurement", loop)
HELI_TOPIC(StateEstimate, "heli/state_estimate", loop)
HELI_TOPIC(ActuatorCommand, "heli/actuator_command", loop)
HELI_TOPIC(ControllerStatus, "heli/controller_status", loop)
HELI_TOPIC(PlantTruth, "heli/plant_truth", loop)
HELI_TOPIC(SetPoint, "heli/setpoint", schedule)
HELI_TOPIC(BoardTelemetry, "heli/board_telemetry", loop)
HELI_TOPIC(LinkStatus, "heli/link_status", loop)
HELI_TOPIC(NodeState, "heli/node_state", node_state)
HELI_TOPIC(ArmRequest, "heli/arm_request", request)
HELI_TOPIC(ArmReply, "heli/arm_reply", reply)
HELI_TOPIC(SetpointAck, "heli/setpoint_ack", reply)
#undef HELI_TOPIC

template <class T>
struct TopicType {
  using type = T;
};

// Calls f(TopicType<T>{}) for every data topic (all but heli/node_state), in the table's order:
// the one list that the recorder, the bridge and replay iterate.
template <class F>
void for_each_data_topic(F&& f) {
  f(TopicType<msg::Measurement>{});
  f(TopicType<msg::StateEstimate>{});
  f(TopicType<msg::ActuatorCommand>{});
  f(TopicType<msg::ControllerStatus>{});
  f(TopicType<msg::PlantTruth>{});
  f(TopicType<msg::BoardTelemetry>{});
  f(TopicType<msg::LinkStatus>{});
  f(TopicType<msg::SetPoint>{});
}

// NodeState::state values.
enum class NodeStateValue : std::uint8_t { starting = 0, ready = 1, running = 2, failsafe = 3, finished = 4 };

constexpr int kLoopWriterDepth = 8192;
constexpr double kHeartbeatLease = 0.75;  // s, of heli/node_state writers: 7 beats missed (a node
                                          // starved on a loaded machine) before it counts as frozen
constexpr double kHeartbeatPeriod = 0.1;  // s, between two assertions by a node's main loop
// s of wall time a lockstep loop waits for its input (a command, an estimate, a measurement)
// before it counts as missing, in place of the timeouts: in lockstep a late input is a busy
// machine (a node starved for 0.2-0.4 s, two tunes at once), and flying on without it would make
// the flight no longer the exact lockstep one. A dead or frozen peer is the launcher's to find.
constexpr double kLockstepPatience = 2.0;

}  // namespace heli::topics
