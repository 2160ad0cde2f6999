// When the controller owes the board a command, in host control: the gateway disarms the board
// once a measurement it published has gone without a command for the command timeout, timed from
// that measurement. A board (or a link) that paused its measurements leaves the controller nothing
// to answer; the board's own link timeout covers that case.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>

namespace heli {

class CommandDue {
 public:
  // Measurement k (run numbering, increasing) was published at `now` (s).
  void published(long k, double now) {
    if (size_ == kKept) pop();  // the oldest is the strictest: kept unless 256 samples behind
    kept_[(first_ + size_++) % kKept] = {k, now};
  }
  // A command for k answers every measurement up to k.
  void answered(long k) {
    while (size_ > 0 && kept_[first_].k <= k) pop();
  }
  // The gateway itself did not run from before `now` (a stalled machine): commands that came in
  // meanwhile may not be read yet, so what is owed counts from now.
  void resumed(double now) { floor_ = now; }
  void clear() { size_ = 0; }
  // How long the oldest measurement without a command has waited (s); 0 with none.
  double waited(double now) const { return size_ == 0 ? 0.0 : now - std::max(kept_[first_].at, floor_); }
  // The oldest measurement without a command; -1 with none.
  long oldest() const { return size_ == 0 ? -1 : kept_[first_].k; }

 private:
  struct Published {
    long k;
    double at;
  };
  static constexpr std::size_t kKept = 256;
  void pop() {
    first_ = (first_ + 1) % kKept;
    --size_;
  }
  std::array<Published, kKept> kept_{};
  std::size_t first_ = 0, size_ = 0;
  double floor_ = 0;
};

}  // namespace heli
