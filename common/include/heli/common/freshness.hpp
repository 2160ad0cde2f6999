// Which samples a node acts on. Safety rests on the freshness of what arrives, judged against
// the receiver's own clock, never on a sample number that any participant could forge: a single
// measurement with k = 1e6 must not blind the controller, and a command with k = 2e9 must not
// keep the plant's failsafe from tripping.
#pragma once

#include <cmath>
#include <cstdint>

namespace heli {

// A consumer's view of one stream of samples (measurements at the estimator, estimates at the
// controller). It follows one epoch and accepts only the next few k of it. It re-synchronises,
// to whatever arrives (a restarted plant's new epoch, or its own stream after a long gap), only
// once nothing acceptable has arrived for `silence` seconds: a forger cannot take over a live
// stream, and a silent one is replaced at once.
class SampleStream {
 public:
  enum class Verdict {
    next,     // the stream's next sample(s): act on it
    resync,   // the first sample, or one after a silence: act on it from a fresh start
    stale,    // k at or before the last accepted one
    future,   // k more than max_gap samples ahead
    foreign,  // another epoch while this one is alive
  };

  SampleStream(std::uint32_t max_gap, double silence) : max_gap_(max_gap), silence_(silence) {}
  // A stream of period Ts whose consumer times out after `timeout` s: it accepts gaps of up to
  // the timeout's samples and re-synchronises after `silence` s without an acceptable sample.
  // On the wall clock that is the timeout itself; in lockstep, where a late sample is not a lost
  // one, the consumer's lockstep patience (input_timeout): a re-synchronised consumer starts
  // afresh, and a lockstep flight stalled for 0.3 s on a busy machine flew differently.
  static SampleStream for_timeout(double timeout, double Ts, double silence) {
    return {std::uint32_t(std::ceil(timeout / Ts)) + 1, silence};
  }

  Verdict admit(std::uint32_t epoch, std::uint32_t k, double now) {
    if (!started_ || now - accepted_at_ > silence_) {
      started_ = true;
      return accept(epoch, k, now, Verdict::resync);
    }
    if (epoch != epoch_) return reject(Verdict::foreign);
    if (k <= k_) return reject(Verdict::stale);
    if (k - k_ > max_gap_) return reject(Verdict::future);
    return accept(epoch, k, now, Verdict::next);
  }

  std::uint64_t rejected() const { return rejected_; }
  // The k of the last sample accepted (before admit(): the one a gap is counted from).
  std::uint32_t last_k() const { return k_; }

 private:
  Verdict accept(std::uint32_t epoch, std::uint32_t k, double now, Verdict v) {
    epoch_ = epoch;
    k_ = k;
    accepted_at_ = now;
    return v;
  }
  Verdict reject(Verdict v) {
    ++rejected_;
    return v;
  }

  std::uint32_t max_gap_;
  double silence_;
  bool started_ = false;
  std::uint32_t epoch_ = 0, k_ = 0;
  double accepted_at_ = 0;
  std::uint64_t rejected_ = 0;
};

inline const char* to_string(SampleStream::Verdict v) {
  switch (v) {
    case SampleStream::Verdict::next: return "next";
    case SampleStream::Verdict::resync: return "resync";
    case SampleStream::Verdict::stale: return "stale k";
    case SampleStream::Verdict::future: return "k too far ahead";
    case SampleStream::Verdict::foreign: return "another epoch";
  }
  return "?";
}

// The plant's (and the board's) rule for a command: it must answer one of the receiver's own
// last `window` measurements, of its own epoch. Anything else is stale, forged or for another
// plant. Unsigned arithmetic: a k in the future fails `own_k - k <= window` by wrapping around.
inline bool answers_recent(std::uint32_t own_epoch, std::uint32_t own_k, std::uint32_t epoch, std::uint32_t k,
                           std::uint32_t window) {
  return epoch == own_epoch && k <= own_k && own_k - k <= window;
}

// Which controller's commands an actuator takes when a primary and a hot standby both command
// (ActuatorCommand::controller: 2 is a standby, anything else counts as a primary): the
// primary's always; a standby's only once no primary command has been taken for `handover` of
// the receiver's own samples. A takeover costs `handover` samples plus one, inside the failsafe
// window, and while the primary lives the standby's commands never reach the motors.
class CommandArbiter {
 public:
  static constexpr std::uint8_t kStandby = 2;

  explicit CommandArbiter(std::uint32_t handover) : handover_(handover) {}

  bool takes(std::uint8_t controller, std::uint32_t own_k) {
    if (controller != kStandby) {
      primary_at_ = own_k;
      primary_seen_ = true;
      return true;
    }
    return !primary_seen_ || own_k - primary_at_ >= handover_;
  }

 private:
  std::uint32_t handover_;
  std::uint32_t primary_at_ = 0;
  bool primary_seen_ = false;
};

}  // namespace heli
