#include "setpoint_source.hpp"

#include <memory>

#include "heli/common/node.hpp"

namespace heli {
namespace {

msg::SetPoint make_setpoint(double stamp, double theta, double psi, std::size_t index, std::size_t count) {
  msg::SetPoint s;
  s.stamp(stamp);
  s.theta(theta);
  s.psi(psi);
  s.index(std::uint32_t(index));
  s.count(std::uint32_t(count));
  return s;
}

// Whoever takes set-points (the controller, or the gateway of an on-board MPC) answers them,
// naming this set-point's DDS identity. Both topics are durable: the set-point reaches a taker
// whose reader matches late, and the answer a reader of ours that its writer matched late.
struct SetpointLink {
  explicit SetpointLink(const DdsSettings& settings)
      : dds(settings, "setpoint"), answers(dds.reader<msg::SetpointAck>(ReaderHistory::all)), writer(dds.writer<msg::SetPoint>()) {}
  Participant dds;
  Reader<msg::SetpointAck> answers;
  Writer<msg::SetPoint> writer;
};

// Sends the set-point and collects the answer of every controller matched.
int send_over(SetpointLink& link, double theta, double psi, double at, double timeout, spdlog::logger& log) {
  Reader<msg::SetpointAck>& answers = link.answers;
  Writer<msg::SetPoint>& writer = link.writer;
  const int controllers = answers.matched();  // a hot standby answers too: every one must accept
  SampleIdentity sent;
  writer.write(make_setpoint(at, theta, psi, 0, 1), sent);
  int accepted = 0, refused = 0;
  msg::SetpointAck a;
  fdds::SampleInfo info;
  wait_until(
      [&] {
        while (answers.take(a, info)) {
          if (info.related_sample_identity != sent) continue;  // the answer to another set-point
          if (a.accepted()) {
            ++accepted;
            continue;
          }
          ++refused;
          log.error("the controller refused the set-point (theta {}, psi {}, from t = {} s): {}", theta, psi, at,
                    a.reason().to_string());
        }
        return accepted + refused >= controllers;
      },
      // A controller answers when it takes the set-point: at its next estimate or within 20 ms
      // (a gateway at its next board sample).
      timeout);
  if (refused > 0) return 3;
  if (accepted < controllers) {
    log.error("{} of {} controllers answered within {:g} s (--timeout)", accepted, controllers, timeout);
    return 1;
  }
  log.info("accepted: theta {} rad, psi {} rad, in force from t = {} s", theta, psi, at);
  return 0;
}

}  // namespace

int run_scenario_source(const Config& config, const Scenario& scenario) {
  NodeContext node(config.dds, "setpoints");
  Writer<msg::SetPoint> writer = node.dds.writer<msg::SetPoint>();
  for (std::size_t i = 0; i < scenario.steps.size(); ++i) {
    const ScenarioStep& s = scenario.steps[i];
    writer.write(make_setpoint(s.t, s.theta, s.psi, i, scenario.steps.size()));
  }
  node.lifecycle.set(topics::NodeStateValue::ready, fmt::format("{} set-points over {:g} s", scenario.steps.size(), scenario.duration));
  while (!stop_requested()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  return 0;
}

int send_setpoint(const Config& config, double theta, double psi, double at, double timeout) {
  auto log = node_logger("setpoint");
  const std::string why = check_setpoint(theta, psi, config.setpoints);
  if (!why.empty()) {
    log->error("set-point (theta {}, psi {}) rejected: {}", theta, psi, why);
    return 2;
  }
  if (!std::isfinite(at) || at < 0) {
    log->error("--at {} rejected: must be a finite time >= 0 s", at);
    return 2;
  }
  // Like a node: a secured join still incomplete at half the timeout starts over (run_joining).
  const bool secured = !config.dds.security_dir.empty();
  return run_joining([&] {
    SetpointLink link(config.dds);
    if (!wait_to_join([&] { return link.answers.matched() > 0; }, timeout, secured, *log)) {
      log->error("no controller is listening on domain {} (waited {:g} s, --timeout{})", config.dds.domain, timeout,
                 secured ? "; a secured join is a handshake with each node" : "");
      return 1;
    }
    return send_over(link, theta, psi, at, timeout, *log);
  });
}

}  // namespace heli
