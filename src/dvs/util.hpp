// Small helpers the core's sources share (internal): a monotonic clock with the seconds since a
// point of it, the quiet NaN that marks "no number", a dataset's first samples, the samples of
// one view (an arm held still), and a list joined into one text.
#pragma once

#include <chrono>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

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

/// Joints within 1 mrad of each other (Euclidean norm): the same view of the marker, from an arm
/// held still, whose frames tell no more about the model than one frame's noise does.
inline bool sameView(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && (a - b).norm() <= 1e-3;
}

/// The views of d's samples: view[k] is the index of the first sample in the same view as
/// sample k (k itself for the first of its view). Samples are taken in order, each joining the
/// first earlier view it is the same view as (sameView).
std::vector<int> sampleViews(const Dataset& d);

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
