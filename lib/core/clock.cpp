#include "core/clock.hpp"

#include <time.h>

namespace guise {

TimestampNs monotonic_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimestampNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace guise
