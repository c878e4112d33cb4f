#include "runtime/clock.hpp"

#include <time.h>

#include <cerrno>

namespace guise::runtime {

namespace {

class MonotonicClock final : public Clock {
 public:
  TimestampNs now() const override { return monotonic_now_ns(); }
  void sleep_until(TimestampNs t) const override {
    const timespec ts{static_cast<time_t>(t / kNsPerSec), static_cast<long>(t % kNsPerSec)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
};

}  // namespace

const Clock& system_clock() {
  static const MonotonicClock clock;
  return clock;
}

std::uint64_t OutputTicks::advance(TimestampNs now) {
  next_ += period_;
  if (now <= next_ + period_) return 0;
  const auto skipped = static_cast<std::uint64_t>((now - next_) / period_);
  next_ = now + period_;
  return skipped;
}

}  // namespace guise::runtime
