// The set-points a controller has received, in force from their stamps on. Fixed capacity, no
// heap: entries arrive before or during a run and are consumed in time order.
#pragma once

#include <cstdint>

namespace heli {

class SetpointSchedule {
 public:
  static constexpr int kCapacity = 64;
  struct Entry {
    double stamp, theta, psi;
  };

  // False when the schedule is full. index/count identify the entry in its sender's schedule.
  bool add(const Entry& e, std::uint32_t index, std::uint32_t count) {
    if (size_ == kCapacity) return false;
    int i = size_++;
    for (; i > 0 && entries_[i - 1].stamp > e.stamp; --i) entries_[i] = entries_[i - 1];  // stable
    entries_[i] = e;
    if (count <= 64 && index < count) {
      received_ |= std::uint64_t(1) << index;
      const std::uint64_t all = count == 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << count) - 1;
      complete_ = complete_ || (received_ & all) == all;
    }
    return true;
  }

  // The set-point in force at time t: consumes every entry with stamp <= t.
  const Entry& at(double t) {
    int consumed = 0;
    while (consumed < size_ && entries_[consumed].stamp <= t + 1e-9) active_ = entries_[consumed++];
    for (int i = consumed; i < size_; ++i) entries_[i - consumed] = entries_[i];
    size_ -= consumed;
    return active_;
  }

  // The set-points in force at t0 + j Ts, j = 1..n, without consuming any (the preview of the
  // schedule): visit(j, entry). Same tolerance as at(), so y_sp(k+j) previewed at k is what
  // at() returns at k+j.
  template <typename Visitor>
  void for_each_ahead(double t0, double Ts, int n, Visitor&& visit) const {
    const Entry* in_force = &active_;
    int next = 0;
    for (int j = 1; j <= n; ++j) {
      const double t = t0 + j * Ts;
      while (next < size_ && entries_[next].stamp <= t + 1e-9) in_force = &entries_[next++];
      visit(j, *in_force);
    }
  }

  bool complete() const { return complete_; }
  int pending() const { return size_; }

 private:
  Entry entries_[kCapacity] = {};
  int size_ = 0;
  Entry active_ = {0, 0, 0};
  std::uint64_t received_ = 0;
  bool complete_ = false;
};

}  // namespace heli
