#pragma once

#include <cstdint>

#include "core/clock.hpp"

namespace guise::runtime {

constexpr TimestampNs kNsPerSec = 1'000'000'000;

/// \brief The engine's time. The daemon runs on the monotonic clock (system_clock()); a
/// test hands the engine a clock of its own, so that what happens at a time can be played
/// through without waiting for it.
class Clock {
 public:
  virtual ~Clock() = default;
  /// \brief Nanoseconds on the clock V4L2 timestamps use (or the test's own).
  virtual TimestampNs now() const = 0;
  /// \brief Returns at \p t or later; at once when \p t has passed.
  virtual void sleep_until(TimestampNs t) const = 0;
};

/// \brief CLOCK_MONOTONIC; sleep_until() is clock_nanosleep(TIMER_ABSTIME).
const Clock& system_clock();

/// \brief The output clock's schedule: a tick every period from the first. A tick that
/// finds itself more than a period behind (a suspend, an overloaded machine) skips the
/// ticks it missed, and counts them, instead of writing them in a burst.
class OutputTicks {
 public:
  OutputTicks(TimestampNs period, TimestampNs first) : period_(period), next_(first) {}
  /// \brief When the next tick is due.
  TimestampNs next() const { return next_; }
  /// \brief Schedules the tick after the one just done (its work ended at \p now);
  /// \return how many ticks were skipped (0 on time).
  std::uint64_t advance(TimestampNs now);

 private:
  TimestampNs period_;
  TimestampNs next_;
};

}  // namespace guise::runtime
