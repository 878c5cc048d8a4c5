// Reconstruction error of a model on a dataset (FORMATS.md's metric).
#pragma once

#include <vector>

#include "dvs/formats.hpp"

namespace dvs {

struct ErrorStats {
  std::size_t count = 0;    ///< observations evaluated
  std::size_t behind = 0;   ///< observations predicted behind the camera (not counted)
  double mean = 0, median = 0, rms = 0, max = 0;  ///< Euclidean pixel distance
};

struct Evaluation {
  ErrorStats overall;
  std::vector<ErrorStats> per_camera;
  std::vector<ErrorStats> per_feature;
};

/// Per-observation pixel errors of `m` on `d` (joints -> pixels).
Evaluation evaluate(const Model& m, const Dataset& d);

/// Statistics of a list of distances.
ErrorStats summarize(std::vector<double> errors);

}  // namespace dvs
