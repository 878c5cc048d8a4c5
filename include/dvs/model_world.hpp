// A World whose observations come from a known ("true") Model: pixels are the model's
// projections plus seeded Gaussian noise, kept only inside the image and in front of the
// camera. For tests and for runs without MuJoCo. Joints are clamped to the limits; there is no
// collision model (setJoints always returns true).
#pragma once

#include <cstdint>
#include <random>

#include "dvs/model.hpp"
#include "dvs/world.hpp"
#include "dvs/world_change.hpp"

namespace dvs {

struct ModelWorldOptions {
  double noise_px = 0.2;       ///< std of the pixel noise per axis (0 = exact)
  double drop_rate = 0.0;      ///< probability that a detection is dropped
  double border_px = 2.0;      ///< detections closer than this to the image border are dropped
  std::uint64_t seed = 1;
};

class ModelWorld final : public World {
 public:
  /// `truth` is validated (std::invalid_argument); limits must have dof entries (or be empty:
  /// then +-2 pi and 1 rad/s); home must have dof entries.
  ModelWorld(Model truth, JointLimits limits, Eigen::VectorXd home, const ModelWorldOptions& o = {});

  int dof() const override { return truth_.dof(); }
  int numFeatures() const override { return truth_.numFeatures(); }
  std::vector<CameraInfo> cameras() const override;
  JointLimits limits() const override { return limits_; }
  Eigen::VectorXd home() const override { return home_; }
  Eigen::VectorXd joints() const override { return q_; }
  bool setJoints(const Eigen::VectorXd& q) override;
  std::vector<Observation> observe() override;
  /// A schematic image: dark background, each visible feature a bright 5x5 square.
  bool image(int camera, Image& out) override;

  /// The model that generates the pixels (change it to move a camera, a feature, a link).
  const Model& truth() const { return truth_; }
  /// Replaces the true model by one of the same shape (throws std::invalid_argument otherwise).
  void setTruth(const Model& m);
  /// Changes the world during a task (world_change.hpp): a camera moved, added or refocused, a
  /// marker swapped (its old features are no longer detected, the new ones are numbered after
  /// them), links changed. Joints are kept. Throws std::invalid_argument as applyChange().
  void change(const WorldChange& c);
  /// Which features are on the robot (one entry per feature of truth()).
  const std::vector<char>& present() const { return present_; }

 private:
  Model truth_;
  JointLimits limits_;
  Eigen::VectorXd home_, q_;
  std::vector<char> present_;
  ModelWorldOptions opt_;
  Workspace ws_;
  std::mt19937_64 rng_;
};

/// Extrinsics cTw of a camera moved by `t_c` (metres) and turned by the rotation vector `r_c`
/// (radians), both expressed in the camera's own frame: wTc' = wTc * [R(r_c) t_c].
Vec6 bumpedExtrinsics(const Vec6& cTw, const Vec3& t_c, const Vec3& r_c);

}  // namespace dvs
