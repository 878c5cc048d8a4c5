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
#include <limits>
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

/// One report from the learner while it runs, in the manner of Ceres' IterationCallback: every
/// few iterations of a stage (stage, iteration, cost; message empty), and one line of text when a
/// stage ends, a start is made or fails, or a warning is raised (message set). The core prints
/// nothing itself; `dvs learn` draws these on stderr.
struct LearnProgress {
  std::string stage;    ///< "A", "B", "C", ... (empty with a message)
  int iteration = 0;    ///< evaluations or iterations so far in the stage
  double cost = 0;      ///< robust cost (sum over the observations, px^2)
  std::string message;  ///< a finished stage or a notice, one line; empty for an iteration
};

/// How cameras are made, to what spreads: fy / fx - 1 (square pixels); the principal point's
/// distance from the image centre, per axis, as a fraction of the width. Learning's camera prior
/// (LearnOptions) and the refit's prior on a new camera (RefitPrior) both take these.
inline constexpr double kCameraAspectTolerance = 0.01;
inline constexpr double kCameraPrincipalTolerance = 0.03;

struct LearnOptions {
  LearnMethod method = LearnMethod::Dvs;
  std::uint64_t seed = 1;
  double huber_px = 2.0;            ///< robust loss threshold (pixels)
  double outlier_px = 1.5;          ///< never reject an observation closer than this (px);
                                    ///< beyond 4.5 median residuals it is rejected
  std::optional<double> focal_hint; ///< optional focal length hint (pixels), all cameras
  int max_iterations = 400;         ///< per stage
  int max_starts = 4;               ///< full fits tried (reflection / plane branches, cameras) before refusing
  /// Lens distortion (Brown-Conrady k1, k2, p1, p2; model.hpp): Auto fits every camera's when
  /// the pinhole fit leaves its pattern in the residuals (a score test), On always, Off never.
  enum class Lens { Off, Auto, On } lens = Lens::Auto;
  /// Arms are built with consecutive joint axes parallel or perpendicular (perpendicular ones
  /// often meeting), to a manufacturing tolerance. Axes that the fit places within 3 of these
  /// tolerances of such a geometry are drawn toward it by a Gaussian prior of this spread
  /// (radians; the distance between meeting axes: axis_tolerance_length times the RMS radius of
  /// the marker's motion over the samples). 0: every axis as the data alone place it.
  double axis_tolerance_rad = degToRad(0.2);
  double axis_tolerance_length = 0.01;
  /// Cameras are made with square pixels, the principal point near the image centre and lenses
  /// with next to no tangential distortion. The final fit draws every camera toward that by
  /// Gaussian priors of these spreads: fy / fx - 1; the principal point's distance from the
  /// centre, per axis, as a fraction of the image width; p1 and p2 of a fitted lens. What the
  /// data determine stays theirs; what they barely tell (a principal point traded for the
  /// camera's turn, or for a tangential distortion) keeps to the design. 0: no such prior.
  double camera_aspect_tolerance = kCameraAspectTolerance;
  double camera_principal_tolerance = kCameraPrincipalTolerance;
  double lens_tangential_tolerance = 0.01;
  /// Called while learning (see LearnProgress); empty: the learner reports nothing.
  std::function<void(const LearnProgress&)> progress;
  /// Returns an empty string when valid, else what is wrong.
  std::string validate() const;
};

/// "off", "auto", "on" (the names used in files and on the command line).
const char* toString(LearnOptions::Lens l);
/// Parses one of those names; false for anything else.
bool parseLens(const std::string& s, LearnOptions::Lens* out);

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
  double noise_px = 0;                          ///< detection noise (per-axis sigma, px) estimated from
                                                ///< stage A's residuals (the lowest of the starts tried); 0 without stage A
  int starts_tried = 0;                         ///< full fits run before one explained the data
  std::vector<int> unplaced_features;           ///< features training could not place (seen < 2 times)
  std::vector<int> distorted_cameras;           ///< cameras given a lens distortion
  /// Pairs of consecutive axes drawn toward the arm's design (LearnOptions::axis_tolerance_rad),
  /// as "2-3 parallel", "1-2 perpendicular, intersecting" (joints 1-based).
  std::vector<std::string> axes;
  /// The forecast of the model's mean error on new samples (from the training distribution of
  /// configurations), over the detection noise's own: 1 is the noise floor. It is what the
  /// training data can tell: each sample's detections predicted, to first order, by the fit to
  /// the other samples (leave one sample out). NaN without stage C (the nofull ablation).
  double expected_ratio = std::numeric_limits<double>::quiet_NaN();
  /// The same forecast for each camera's detections (by the same law over the samples in which
  /// it detects something; NaN: none): a camera that sees the marker in few samples stands out
  /// here, where the overall forecast hides it. Empty without a forecast.
  std::vector<double> camera_expected_ratio;
  /// Training detections the other samples cannot predict (left out of expected_ratio): a
  /// direction of the model that only their own sample determines.
  std::size_t unpredictable = 0;
  /// About how many samples of the same kind would bring expected_ratio to 1.05 (its excess
  /// taken to shrink as A / (samples - c), both from the training data); the sample count when
  /// it is there already.
  int samples_for_105 = 0;
  /// refit(): the factor on the small-change prior's spreads the samples chose (1, or
  /// RefitPrior::wide); learn(): 1.
  double prior_scale = 1;
  /// The forecast as a mean error in px (forecastMeanPx); NaN without a forecast.
  double forecastMeanPx() const { return dvs::forecastMeanPx(noise_px, expected_ratio); }
};

/// Learns a model. The noise level of the detections is estimated from stage A (a free pose per
/// sample); a fit whose training error is far above it (> 1.5 x its mean + 0.01 px), or that sets
/// aside as outliers many observations stage A explains, is a failed start, and the next start
/// (other reflection or plane branch, other camera; o.max_starts in all) is tried.
/// Throws std::invalid_argument with a clear message when the data cannot determine the model
/// (too few samples: says how many are needed; no start found; every start failed: says why).
Model learn(const Dataset& d, const LearnOptions& o, LearnSummary* summary = nullptr);

/// learn()'s fit from `start` alone instead of the starts learn() makes from the detections:
/// stage A (its free poses read the noise level), then stage C from `start` itself (no stage B:
/// the kinematics are given), the outlier rounds, the draw to the design, the judge and the
/// forecast. For a model of the same arm, cameras and features learned before (a warm start), or
/// the true model of a synthetic dataset (the optimum nearest the truth: how far the data alone
/// take the learner, dvs sweep's truth_start). The gauge is start's: its first camera holds the
/// world frame, its features the scale. A lens distortion of the start is held as it is, unless
/// the lens test (LearnOptions::lens auto) or lens on fits it again. Throws std::invalid_argument
/// as learn() does, when `start` has another number of joints, cameras or features than d, for
/// LearnMethod::NoFull (no stage C), or when the fit from it fails the judge (no other start is
/// tried).
Model learnFrom(const Model& start, const Dataset& d, const LearnOptions& o, LearnSummary* summary = nullptr);

/// Smallest number of usable samples the learner accepts for this dataset's shape.
int minimumSamples(const Dataset& d);

}  // namespace dvs
