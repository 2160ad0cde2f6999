#include "arm.hpp"

#include <random>

#include "heli/common/node.hpp"

namespace heli {

int send_arm_request(const Config& config, bool arm, double timeout) {
  auto log = node_logger(arm ? "arm" : "disarm");
  Participant dds(config.dds, arm ? "arm" : "disarm");
  Writer<msg::ArmRequest> writer = dds.writer<msg::ArmRequest>();
  Reader<msg::ArmReply> replies = dds.reader<msg::ArmReply>(ReaderHistory::all);
  const double deadline = wall_seconds() + timeout;
  if (!wait_until([&] { return writer.matched() > 0 && replies.matched() > 0; }, timeout)) {
    log->error("no plant or gateway on domain {} answered within {} s", config.dds.domain, timeout);
    return 1;
  }
  msg::ArmRequest request;
  request.id(std::random_device()());
  request.arm(arm);
  writer.write(request);
  // Every plant and gateway matched when the request went out answers it; wait for them all.
  const int expected = writer.matched();
  int answered = 0, accepted = 0;
  wait_until(
      [&] {
        msg::ArmReply r;
        while (replies.take(r)) {
          if (r.id() != request.id()) continue;
          ++answered;
          accepted += r.accepted();
          log->log(r.accepted() ? spdlog::level::info : spdlog::level::err, "{} {}: {} ({})", r.node().to_string(),
                   r.accepted() ? "accepted" : "refused", r.detail().to_string(), r.armed() ? "armed" : "motors off");
        }
        return answered >= expected;
      },
      std::max(0.0, deadline - wall_seconds()));
  if (answered == 0) {
    log->error("no plant or gateway on domain {} answered within {} s", config.dds.domain, timeout);
    return 1;
  }
  return accepted > 0 ? 0 : 3;
}

}  // namespace heli
