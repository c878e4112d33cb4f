#pragma once

#include <cstdint>

namespace guise {

/// \brief Monotonic nanoseconds (CLOCK_MONOTONIC, the clock V4L2 timestamps use).
using TimestampNs = std::int64_t;

/// \brief Monotonic clock in nanoseconds.
TimestampNs monotonic_now_ns();

}  // namespace guise
