// Small helpers the core's sources share (internal): a monotonic clock with the seconds since a
// point of it, and the quiet NaN that marks "no number".
#pragma once

#include <chrono>
#include <limits>

namespace dvs::detail {

using Clock = std::chrono::steady_clock;

/// Seconds elapsed since t0 on the monotonic clock.
inline double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace dvs::detail
