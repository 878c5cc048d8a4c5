// Small helpers the core's sources share (internal): a monotonic clock with the seconds since a
// point of it, the quiet NaN that marks "no number", a dataset's first samples, and a list
// joined into one text.
#pragma once

#include <chrono>
#include <limits>
#include <string>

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

/// The texts text(e) of the elements e of `items`, in order, with `sep` between them.
template <class Items, class Text>
std::string joined(const Items& items, const std::string& sep, Text text) {
  std::string out;
  bool first = true;
  for (const auto& e : items) {
    if (!first) out += sep;
    out += text(e);
    first = false;
  }
  return out;
}

/// The strings of `items` with `sep` between them.
template <class Items>
std::string joined(const Items& items, const std::string& sep) {
  return joined(items, sep, [](const std::string& e) -> const std::string& { return e; });
}

}  // namespace dvs::detail
