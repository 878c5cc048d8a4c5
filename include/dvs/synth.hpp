// Synthetic robots, cameras, features and datasets with a known true model (dvs synth, tests).
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "dvs/formats.hpp"

namespace dvs {

/// What to synthesize. The robot is a named DH table ("ur5", "xarm6", "baxter") or "random".
struct SynthOptions {
  std::string robot = "ur5";
  int cameras = 2;                 ///< 1..4
  int features = 12;               ///< 1..64
  int samples = 50;
  double noise_px = 0.3;           ///< Gaussian pixel noise (standard deviation per axis)
  double drop_rate = 0.05;         ///< fraction of detections randomly dropped
  double outlier_rate = 0.0;       ///< fraction of detections replaced by a wrong pixel
  double empty_rate = 0.0;         ///< fraction of samples in which nothing is detected
  double focal_scale = 1.5;        ///< fx = focal_scale * width (when not random)
  bool random_focal = false;       ///< draw focal_scale in [0.8, 3]
  int width = 640, height = 480;
  double babble_rad = 0.3;         ///< std of joint babbling around home
  double feature_spread = 0.04;    ///< half-size of the feature cloud (metres)
  bool marker_cube = false;        ///< features are 3 AprilTag-like faces of a cube (needs 12)
  bool planar = false;             ///< features lie in one plane (like a single tag's corners)
  bool seen_only = false;          ///< keep only samples with enoughDetections() (as dvs collect does)
  double round_px = 0.0;           ///< if > 0, round pixels to this step (e.g. 1 = whole pixels)
  Eigen::Vector4d distortion = Eigen::Vector4d::Zero();  ///< every camera's lens [k1, k2, p1, p2] (model.hpp)
  std::uint64_t seed = 1;
};

/// A true model for the options (robot, cameras looking at the workspace, features).
Model synthModel(const SynthOptions& o, std::mt19937_64& rng);

/// Home configuration used for babbling for a synthesized robot.
Eigen::VectorXd synthHome(const Model& truth, const SynthOptions& o);

/// Samples a dataset from `truth`: joints babbled around `home`, pixels with noise, drops and
/// outliers. Only samples where the features are in front of every camera are kept (and, with
/// o.seen_only, only those with enoughDetections() of the present features); features outside
/// an image are not observed, nor those with present[j] == 0 (`present` empty: all).
Dataset synthDataset(const Model& truth, const Eigen::VectorXd& home, const SynthOptions& o, int samples,
                     std::mt19937_64& rng, const std::vector<char>& present = {});

/// Held-out samples of the same world: synthDataset's, without wrong detections, so that a
/// test set's floor is the noise's (the rule of dvs synth --test-out, dvs sweep and the tests).
/// Drawn from `rng` where it stands: after the training samples, for the same seed's numbers.
Dataset synthHeldOut(const Model& truth, const Eigen::VectorXd& home, const SynthOptions& o, int samples,
                     std::mt19937_64& rng, const std::vector<char>& present = {});

/// Extrinsics cTw (ViSP convention: x right, y down, z forward) of a camera at `eye` looking
/// at `target`: z toward the target, x = z x up_hint, y = z x x.
Vec6 lookAtExtrinsics(const Vec3& eye, const Vec3& target, const Vec3& up_hint);

/// Nominal DH table of a named robot (rows [theta_offset, d, a, alpha]); throws on unknown name.
Eigen::Matrix<double, Eigen::Dynamic, 4> namedRobotDh(const std::string& name);

}  // namespace dvs
