// Online change detection: the learned model watches its own prediction error, frame by
// frame, and says when the world changed and which module to re-learn (see refit() in
// refit.hpp).
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "dvs/formats.hpp"
#include "dvs/refit.hpp"
#include "dvs/ring.hpp"

namespace dvs {

struct ChangeDetectorOptions {
  double noise_px = 0.3;  ///< the model's usual mean pixel error (e.g. its held-out error)
  int window = 3;         ///< frames whose median error decides (a change is seen after ~window/2+1 frames)
  double factor = 4.0;    ///< a camera has changed when its windowed error exceeds factor x noise_px ...
  double min_px = 1.0;    ///< ... and at least this many pixels
};

/// Keeps the last `window` frames' error per camera: the median pixel error of the camera's
/// detections of known features in that frame (a frame with fewer than 3 counts as unseen), so
/// that a few false detections do not move it. Detections of a camera or of features the model
/// does not have are counted too: in most of the window's frames, they are a new camera or a
/// new marker.
class ChangeDetector {
 public:
  ChangeDetector(const Model& m, const ChangeDetectorOptions& o);
  /// Adds a frame (joints and detections); true when a change is seen in it.
  bool add(const Eigen::VectorXd& q, const std::vector<Observation>& obs);
  /// Median over the window of each camera's mean error (NaN: camera saw nothing lately).
  const std::vector<double>& cameraErrors() const { return median_; }
  /// Cameras whose error has risen.
  std::vector<int> changedCameras() const;
  /// Detections from a camera the model does not have, in most of the window's frames.
  bool newCamera() const;
  /// Detections of features the model does not have, in most of the window's frames.
  bool newFeatures() const;
  /// What to re-learn: the changed cameras' poses when some cameras stayed right; the
  /// structure when every camera with detections changed (a new marker or tool, or a changed
  /// link: then refit the kinematics too if the structure alone does not bring it back).
  RefitModules suggestion() const;
  /// Every camera with detections lately has changed (none stayed right): the arm or the
  /// marker, not a camera (suggestion()'s structure).
  bool everySeeingCameraChanged() const;
  /// One line for a person: which cameras, how many pixels.
  std::string describe() const;
  /// The last frame's error per camera (the median over its detections of known features; NaN
  /// when it had fewer than 3), and whether it held detections of an unknown camera or features.
  const std::vector<double>& frameErrors() const { return last_; }
  bool frameNewCamera() const { return !new_camera_.empty() && new_camera_.back(); }
  bool frameNewFeatures() const { return !new_features_.empty() && new_features_.back(); }
  /// The last frame disagreed with the model: some camera's error above the threshold, or
  /// detections of an unknown camera or features.
  bool frameSuspect() const;
  /// The error above which a camera counts as changed: max(min_px, factor x noise_px).
  double threshold() const;
  const Model& model() const { return model_; }

 private:
  /// Whether more than half of a window's frames held true.
  bool most(const Ring<char>& w) const;
  /// An error above the threshold (NaN: unseen, not above).
  bool above(double e) const { return std::isfinite(e) && e > threshold(); }
  Model model_;
  ChangeDetectorOptions o_;
  Workspace ws_;
  // the last `window` frames, in fixed storage (a frame allocates nothing once the detector is made)
  std::vector<Ring<double>> history_;       // per camera: its frames' median errors
  std::vector<double> median_;              // per camera: the median of history_ (NaN: empty)
  Ring<char> new_camera_, new_features_;
  std::vector<std::vector<double>> frame_;  // scratch: this frame's errors per camera
  std::vector<double> sorted_;              // scratch: a window's values, for its median
  std::vector<double> last_;                // this frame's median per camera
};

}  // namespace dvs
