// The baseline of heli's loop: the same 3 hops over Fast DDS (measurement -> estimate -> command,
// heli's types, QoS and transport), in 3 processes, with nothing done at each hop but to pass the
// sample on: no filter, no MPC, no physics, no recorder. The "plant" writes measurement k, waits
// for command k and writes k + 1: at once (lockstep), or at the next slot of PERIOD s of wall time
// (real time, as heli sim --realtime at mpc.Ts); it prints the throughput and the round trips,
// which are what heli sim's lockstep figure and its measurement -> command latency compare to.
//   bare_chain DOMAIN SAMPLES [reliable|best_effort] [PERIOD]
//   (default reliable, as heli sim lockstep; PERIOD 0, lockstep; real time: best_effort 0.05)
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "heli/common/dds.hpp"

namespace heli {
namespace {

constexpr double kMatchTimeout = 30.0, kSampleTimeout = 2.0;  // s

// A hop: takes each `In` as it arrives (on the DDS receive thread, as heli's nodes do) and writes
// an `Out` with its k, until SIGTERM.
template <class In, class Out>
int relay(const DdsSettings& settings, const char* name) {
  Participant dds(settings, name);
  Reader<In> in = dds.reader<In>(ReaderHistory::latest);
  Writer<Out> out = dds.writer<Out>();
  in.on_data([&] {
    In sample;
    while (in.take(sample)) {
      Out next;
      next.k(sample.k());
      next.epoch(sample.epoch());
      out.write(next);
    }
  });
  static std::atomic<bool> stop{false};
  std::signal(SIGTERM, [](int) { stop = true; });
  while (!stop) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  in.on_data(nullptr);
  return 0;
}

msg::Measurement measurement(long k) {
  msg::Measurement m;
  m.k(std::uint32_t(k));
  m.epoch(1);
  return m;
}

// Whether command k came (older ones are dropped), waiting up to `timeout_s` for the next arrival.
bool answered(Reader<msg::ActuatorCommand>& commands, Waiter& arrived, long k, double timeout_s) {
  msg::ActuatorCommand c;
  for (;;) {
    while (commands.take(c))
      if (c.k() == std::uint32_t(k)) return true;
    if (!arrived.wait(timeout_s)) return false;
  }
}

int plant(const DdsSettings& settings, long samples, double period) {
  Waiter arrived;  // before the participant, whose reader notifies it until it is deleted
  Participant dds(settings, "plant");
  Writer<msg::Measurement> measurements = dds.writer<msg::Measurement>();
  Reader<msg::ActuatorCommand> commands = dds.reader<msg::ActuatorCommand>(ReaderHistory::latest);
  commands.notify(arrived);
  // Until the whole chain has matched (the relays' writers too), measurement 0 goes out again
  // every 50 ms; the timed samples are k = 1 .. SAMPLES.
  bool chained = false;
  for (int tries = 0; !chained && tries < int(kMatchTimeout / 0.05); ++tries) {
    measurements.write(measurement(0));
    chained = answered(commands, arrived, 0, 0.05);
  }
  if (!chained) {
    std::fprintf(stderr, "bare_chain: the chain did not answer within %.0f s\n", kMatchTimeout);
    return 1;
  }
  std::vector<double> round_trips;
  round_trips.reserve(std::size_t(samples));
  long lost = 0;  // real time: samples whose command did not come within their period (best effort)
  const auto started = std::chrono::steady_clock::now();
  for (long k = 1; k <= samples; ++k) {
    if (period > 0) std::this_thread::sleep_until(started + std::chrono::duration<double>(double(k) * period));
    const auto sent = std::chrono::steady_clock::now();
    measurements.write(measurement(k));
    if (answered(commands, arrived, k, period > 0 ? period : kSampleTimeout)) {
      round_trips.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - sent).count());
      continue;
    }
    if (period > 0) {
      ++lost;
      continue;
    }
    std::fprintf(stderr, "bare_chain: no command for k=%ld within %.0f s\n", k, kSampleTimeout);
    return 1;
  }
  if (round_trips.empty()) {
    std::fprintf(stderr, "bare_chain: no command came, of %ld samples\n", samples);
    return 1;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::sort(round_trips.begin(), round_trips.end());
  const auto at = [&](double q) { return round_trips[std::size_t(q * double(round_trips.size() - 1))]; };
  const std::string lost_text = period > 0 ? ", " + std::to_string(lost) + " without their command" : "";
  std::printf("bare chain: %ld samples in %.3f s (%.0f samples/s%s); round trip median %.0f us, p99 %.0f us, max %.0f us\n",
              samples, seconds, double(samples) / seconds, lost_text.c_str(), at(0.5), at(0.99), round_trips.back());
  return 0;
}

pid_t fork_relay(const std::function<int()>& role) {
  const pid_t pid = fork();
  if (pid == 0) std::_Exit(role());
  return pid;
}

}  // namespace
}  // namespace heli

int main(int argc, char** argv) {
  const std::string delivery = argc > 3 ? argv[3] : "reliable";
  const long samples = argc > 2 ? std::atol(argv[2]) : 0;
  const double period = argc > 4 ? std::atof(argv[4]) : 0;
  if (argc < 3 || argc > 5 || samples < 2 || (delivery != "reliable" && delivery != "best_effort") ||
      !(period >= 0 && period <= 1)) {
    std::fprintf(stderr, "usage: bare_chain DOMAIN SAMPLES(>= 2) [reliable|best_effort] [PERIOD(0..1 s, 0 = lockstep)]\n");
    return 2;
  }
  heli::DdsSettings settings = heli::on_domain(std::atoi(argv[1]));
  settings.loop_delivery = delivery == "reliable" ? heli::LoopDelivery::reliable : heli::LoopDelivery::best_effort;
  using namespace heli;
  const pid_t estimator = fork_relay([&] { return relay<msg::Measurement, msg::StateEstimate>(settings, "estimator"); });
  const pid_t controller = fork_relay([&] { return relay<msg::StateEstimate, msg::ActuatorCommand>(settings, "controller"); });
  const int status = plant(settings, samples, period);
  for (pid_t p : {estimator, controller}) kill(p, SIGTERM);
  for (pid_t p : {estimator, controller}) waitpid(p, nullptr, 0);
  return status;
}
