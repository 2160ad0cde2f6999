// How a node joins DDS: the domain, and which transports and peers it uses (the `dds.*` keys).
// A plain struct, so the config can fill it without knowing Fast DDS.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace heli {

enum class DdsTransport {
  automatic,  // Fast DDS's built-ins: UDPv4, and shared memory between processes of one host
  udp,        // UDPv4 only: what a node on another host needs anyway
  shm,        // shared memory only (one host), with data-sharing delivery where the QoS allows it
};

// How loop readers (measurement, estimate, command at their consumers) take delivery.
enum class LoopDelivery {
  best_effort,  // the newest sample or none: a lost control sample is not resent (real time)
  reliable,     // every sample, resent when lost: lockstep, which advances only on the reply
};

// Loss and delay injected on every datagram a participant receives (`faults.*`), for tests and
// for trying a configuration against a bad network. UDP only.
struct LinkFaults {
  double drop_percent = 0;  // %, of received datagrams dropped at random
  double delay_ms = 0;      // ms, added to each received datagram
  bool any() const { return drop_percent > 0 || delay_ms > 0; }
};

struct DdsSettings {
  int domain = 0;
  // UDPv4 alone: it reaches other hosts, and on these machines it is as fast as the shared-memory
  // transport in the lockstep chain (README, "Participants use the UDPv4 transport").
  DdsTransport transport = DdsTransport::udp;
  std::vector<std::string> interfaces;     // IPv4 addresses UDP may use; empty = all
  std::vector<std::string> initial_peers;  // "ADDRESS" or "ADDRESS:PORT" discovery unicasts to
  std::string discovery_server;            // "ADDRESS[:PORT]" of a discovery server; "" = multicast
  std::string security_dir;                // `heli keys init` output: DDS Security on; "" = off
  bool ros2_names = false;                 // topics rt/<name>, types <module>::dds_::<Type>_
  LoopDelivery loop_delivery = LoopDelivery::best_effort;
  LinkFaults faults;
};

// A setting that cannot work, found when a participant is made (a file of dds.security.dir):
// bad input, exit code 2, like a config error.
class DdsSettingsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The defaults on `domain`.
inline DdsSettings on_domain(int domain) {
  DdsSettings settings;
  settings.domain = domain;
  return settings;
}

}  // namespace heli
