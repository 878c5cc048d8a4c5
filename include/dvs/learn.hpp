// Staged learning of the model from a dataset (paper section III), with NLopt's L-BFGS on
// analytic gradients and a robust (Huber) loss.
//   A: cameras + feature structure + one free end-effector pose per sample (from an SfM start)
//   B: kinematics (base + DH) fitted to the poses of A
//   C: everything together, joints -> pixels
// Methods: "dvs" (A, B, C), "nofull" (A, B), "onlyfull" (C alone from a generic start).
// Gauge (the pixels do not change under a similarity of the world): the world frame is the
// frame of the reference camera (the one with most detections; its extrinsics are identity),
// the features have unit RMS radius about their centroid (lengths are in that unit), and
// theta_offset, d of joint 1 and the last DH link are zero (absorbed by base and structure).
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "dvs/formats.hpp"

namespace dvs {

/// The learner's methods: the paper's DVS (stages A, B, C) and its two ablations.
enum class LearnMethod {
  Dvs,       ///< stages A, B, C
  NoFull,    ///< A, B only ("DVS-NoFull")
  OnlyFull,  ///< C alone from a generic start ("DVS-OnlyFull")
};
/// "dvs", "nofull", "onlyfull" (the names used in files and on the command line).
const char* toString(LearnMethod m);
/// Parses one of those names; false for anything else.
bool parseLearnMethod(const std::string& s, LearnMethod* out);

struct LearnOptions {
  LearnMethod method = LearnMethod::Dvs;
  std::uint64_t seed = 1;
  double huber_px = 2.0;            ///< robust loss threshold (pixels)
  double outlier_px = 1.5;          ///< never reject an observation closer than this (px);
                                    ///< beyond 4.5 median residuals it is rejected
  std::optional<double> focal_hint; ///< optional focal length hint (pixels), all cameras
  int max_iterations = 400;         ///< per stage
  bool verbose = true;              ///< progress and stage summaries on stderr
  bool progress_bar = false;        ///< redraw a progress line (terminal only)
  /// Returns an empty string when valid, else what is wrong.
  std::string validate() const;
};

struct StageSummary {
  std::string name;
  double cost_before = 0, cost_after = 0;  ///< mean robust cost per observation (px^2)
  double rms_px_after = 0;                 ///< RMS pixel residual of inliers after
  int iterations = 0;
  double seconds = 0;
  std::string brief() const;
};

struct LearnSummary {
  std::vector<StageSummary> stages;
  std::size_t observations = 0, rejected = 0;  ///< rejected as outliers in the final fit
  std::vector<int> rejected_samples;            ///< samples with at least one rejected observation
  std::vector<std::string> warnings;            ///< what could not be identified, etc.
  double seconds = 0;
  double train_mean_px = 0;                     ///< mean error on inlier training observations
};

/// Learns a model. Throws std::invalid_argument with a clear message when the data cannot
/// determine the model (too few samples: says how many are needed; no start found; or the
/// best fit explains its own training detections worse than 5 px mean).
Model learn(const Dataset& d, const LearnOptions& o, LearnSummary* summary = nullptr);

/// Smallest number of usable samples the learner accepts for this dataset's shape.
int minimumSamples(const Dataset& d);

}  // namespace dvs
