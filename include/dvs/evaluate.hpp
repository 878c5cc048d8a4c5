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

/// Pixel distance of every observation of `d` under `m`, in dataset order (sample by sample,
/// observation by observation); infinity where the model puts the feature behind the camera.
std::vector<double> observationErrors(const Model& m, const Dataset& d);

/// Reconstruction error of `m` on `d` (joints -> pixels), overall, per camera and per feature.
Evaluation evaluate(const Model& m, const Dataset& d);

/// The same statistics from per-observation errors in dataset order (infinite = behind the
/// camera, not counted); any predictor's errors (a model's, a network's) are judged alike.
/// Throws std::invalid_argument when the count differs from d's observations.
Evaluation evaluateErrors(const std::vector<double>& errors, const Dataset& d);

/// Statistics over the observations of `d` whose camera and feature `m` has (a dataset of a
/// changed world may hold a new camera or a new marker's features: those are not counted, nor
/// are pairs predicted behind the camera). count is 0 when none is left. With `cameras`
/// given (indices), only their observations count.
ErrorStats evaluateKnown(const Model& m, const Dataset& d, const std::vector<int>& cameras = {});

/// d without the detections of `features` (`apart`, when given, receives those): features a
/// model could not place are judged apart this way.
Dataset withoutFeatures(const Dataset& d, const std::vector<int>& features, Dataset* apart = nullptr);

/// Statistics of a list of distances.
ErrorStats summarize(std::vector<double> errors);

/// The median of v (the mean of the middle two when their count is even); NaN when v is empty.
double median(std::vector<double> v);

/// The residuals of one camera against the distance from its principal point: what a lens the
/// model lacks leaves (a barrel lens pulls the detections inward, the more the farther out; a
/// pinhole fit then bends the inner ones outward to compensate). The bins hold equal shares of
/// the camera's observations, nearest the principal point first; `radial_px` is the mean of
/// (observed - predicted) along the outward direction.
struct RadialProfile {
  struct Bin {
    double from_px = 0, to_px = 0;  ///< distances from the principal point it spans
    std::size_t count = 0;
    double radial_px = 0;           ///< mean outward residual (negative: pulled inward)
    double sem_px = 0;              ///< its standard error
  };
  std::vector<Bin> bins;
  /// Some bin's mean radial residual is far from zero (4 standard errors and 0.05 px, with 10
  /// observations or more): noise alone averages out in every bin, a missing lens does not.
  bool lens_like = false;
};

/// Per camera of d, the radial profile of m's residuals (bins >= 2).
std::vector<RadialProfile> radialProfiles(const Model& m, const Dataset& d, int bins = 4);

}  // namespace dvs
