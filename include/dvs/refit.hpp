// Online re-learning of one module of a learned model (paper section V-C): after a bumped
// camera, a new or refocused camera, a new marker or a changed link, only that module is fitted
// to a few new samples; the modules that stay fixed keep the model's gauge.
//
// What one sample determines with the rest of the model fixed: a moved camera's pose (PnP on
// the predicted 3-D points), a new camera's pose and intrinsics (DLT on non-coplanar predicted
// points), a new feature (triangulated by the cameras that see it). From one or two noisy
// samples a known module is only pinned well with a prior that the change is small: the old
// model is the prior's mean (MAP), with spreads the size of a bump, or five times that when the
// samples make a larger change likelier (RefitPrior).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "dvs/formats.hpp"
#include "dvs/learn.hpp"

namespace dvs {

/// The small-change prior of refit(): each free parameter of a module the model already has is
/// drawn toward its old value, as if it were Gaussian with these spreads (or `wide` times
/// these, below). The camera's are a bump's (1-3 cm and 1-3 degrees in a random direction are
/// about 1.2 cm and 0.02 rad per axis, under 1% of a camera's 1-2 m). New cameras and new
/// features have no prior but what cameras and markers usually are (below). Lengths are
/// relative (the learned model's unit is its own).
struct RefitPrior {
  bool enabled = true;
  double noise_px = 0.3;         ///< per-axis pixel noise assumed of the detections (weighs the prior)
  double camera_shift = 0.01;    ///< a camera's centre: fraction of its distance to the features
  double camera_turn_rad = 0.02; ///< a camera's orientation (about 1 degree)
  double focal = 0.05;           ///< fx, fy: relative
  double principal_px = 10;      ///< cx, cy: pixels
  double feature_shift = 1.0;    ///< a known feature: fraction of the features' RMS radius
  double link_length = 0.002;    ///< DH d, a and the base position: fraction of the arm's reach
                                 ///< (mm-level on a 1 m arm; a tool adapter goes to the structure)
  double link_angle_rad = 0.003; ///< DH theta_offset, alpha and the base orientation
  /// A new camera, what cameras usually are: square pixels (fy/fx = 1 with this relative
  /// spread) and the principal point near the image centre (this fraction of the width).
  double new_camera_aspect = kCameraAspectTolerance;
  double new_camera_principal = kCameraPrincipalTolerance;
  /// The corners of a square tag (Dataset::squares) stay a square (of free pose and size) to
  /// this fraction of its diagonal: a printed tag is square to a tenth of a millimetre. Applied
  /// whenever one of its corners is free, with the prior or without it.
  double square_tolerance = kTagSquareTolerance;
  /// A second, larger size of change: every spread above times `wide` (a camera moved 5-15 cm,
  /// set up again). Before its final fit refit() keeps the size that the samples make more
  /// likely (the evidence of each, the fit linearised at its solution), when every free
  /// parameter has a prior (no new camera or feature). 1: the spreads as given. Measured (dvs
  /// adapt, 20 seeds, UR5 / xArm 6, a moved camera from 2 planned samples): 1.185 / 1.171x the
  /// floor after the bumps (the one prior of 5% and 0.05 rad before: 1.270 / 1.227),
  /// 1.73 / 1.52 after bumps five times larger (the bump's size alone: 2.55 / 2.47).
  double wide = 5;
  /// Returns an empty string when valid, else what is wrong.
  std::string validate() const;
};

/// The modules of a model that refit() may change; the rest stays as it is.
struct RefitModules {
  std::vector<int> cameras;   ///< the poses (extrinsics) of these cameras (indices): a bump
  bool intrinsics = false;    ///< also the intrinsics of those cameras (a refocused one)
  bool structure = false;     ///< the features on the end effector
  bool kinematics = false;    ///< base pose and DH table
  RefitPrior prior;           ///< how far the chosen modules may have moved
};

/// Where refit() forecasts the refitted model's error on new samples (as learn() does for a
/// model it learns): the joint configurations the task goes to (the frames it saw before the
/// change, or babbled configurations like the training samples').
struct RefitForecast {
  std::vector<Eigen::VectorXd> at;  ///< empty: no forecast
  /// The old model's own forecast over the floor (its LearnSummary::expected_ratio, a model
  /// file's learned.expected_ratio; 1 when not known): what the modules that stay fixed err by,
  /// to which the refitted module's uncertainty adds.
  double model_ratio = 1;
};

/// Online re-learning of one module: re-fits only the chosen modules of `m` to the samples of
/// `d`, starting from m, with learn()'s robust loss and outlier rejection and the small-change
/// prior of `which.prior`; the model's gauge is kept by the modules that stay fixed.
///
/// `d` may have more cameras or more features than `m` (cameras and feature indices beyond the
/// model's are new: an added camera, a swapped marker). A new camera is placed by DLT resection
/// on the 3-D points the model predicts, a new feature by linear triangulation from the cameras
/// the model knows, then both are refined (pose and intrinsics, position) with the chosen
/// modules. A new feature seen only once, or only from one viewpoint (its rays less than 2
/// degrees apart in the end-effector frame: the arm held still), is put on its ray at the depth
/// of the marker's other features and held near them by a prior of the marker's size: a guess,
/// which the summary lists in unplaced_features (as one that cannot be placed at all). The corners of a square tag
/// (d.squares) stay a square; a corner whose three tag-mates are placed is placed by its
/// square, seen or not. The returned model has
/// d's cameras and features; cameras are matched by index, and the first m.numCameras() of d
/// must carry the model's names and image sizes.
///
/// Throws std::invalid_argument when nothing is chosen and nothing is new, everything is (use
/// learn()), d has fewer cameras or features than m or another dof, a camera's name or size
/// differs, a new camera sees fewer than 6 placed features, none of d's new features can be
/// placed (the message counts why: seen once, from one viewpoint, rays behind), or d has too few observations for the chosen parameters once the new modules are
/// placed (those it could not place count neither their unknowns nor their detections; the
/// message says how many are needed), or a forecast configuration has another number of joints
/// than the model.
///
/// With `forecast.at`, summary->expected_ratio and camera_expected_ratio forecast the refitted
/// model's mean error at those configurations over the noise floor: the free parameters'
/// covariance from the fit's information (its pixels and the prior), carried to each detection
/// the model predicts there, sqrt(model_ratio^2 + v) for a detection whose variance per axis is
/// v times the noise's (first order; the prior's noise_px taken as the detections' noise).
/// It covers the features d's samples see (a marker swapped away is in the model still, not in
/// the world); features they could not place are left out, as evaluation leaves them out.
Model refit(const Model& m, const Dataset& d, const RefitModules& which, const LearnOptions& o,
            LearnSummary* summary = nullptr, const RefitForecast& forecast = {});

}  // namespace dvs
