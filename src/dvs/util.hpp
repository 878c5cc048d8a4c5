// Small helpers the core's sources share (internal): a monotonic clock with the seconds since a
// point of it, the quiet NaN that marks "no number", and a dataset's first samples.
#pragma once

#include <chrono>
#include <limits>

namespace dvs {
struct Dataset;
}

namespace dvs::detail {

using Clock = std::chrono::steady_clock;

/// Seconds elapsed since t0 on the monotonic clock.
inline double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A copy of d with its first n samples only (all of them when it has fewer).
Dataset firstSamples(const Dataset& d, int n);

}  // namespace dvs::detail
