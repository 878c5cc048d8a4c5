// The small interfaces behind which the plugins live. The core never includes ViSP, MuJoCo or
// AprilTag: a simulated world (plugins/mujoco), a model-driven world (model_world.hpp) or a
// user's real robot implement World; detectors implement Detector.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "dvs/formats.hpp"

namespace dvs {

/// An 8-bit RGB image, rows top to bottom.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  ///< width * height * 3
};

/// Joint limits of a robot (radians, radians per second).
struct JointLimits {
  Eigen::VectorXd lower, upper, max_velocity;
};

/// A robot seen by fixed cameras. Joints are positioned directly (kinematic simulation or a
/// position-controlled robot); observe() returns the detected features in every camera.
class World {
 public:
  virtual ~World() = default;
  virtual int dof() const = 0;
  virtual int numFeatures() const = 0;
  virtual std::vector<CameraInfo> cameras() const = 0;
  virtual JointLimits limits() const = 0;
  virtual Eigen::VectorXd home() const = 0;
  virtual Eigen::VectorXd joints() const = 0;
  /// Moves the robot to q (inside the limits). Returns false if that configuration is in
  /// collision (self or floor); the robot is still moved.
  virtual bool setJoints(const Eigen::VectorXd& q) = 0;
  /// Detections of every camera at the current joints.
  virtual std::vector<Observation> observe() = 0;
  /// The current image of one camera, if this world renders (false otherwise).
  virtual bool image(int /*camera*/, Image& /*out*/) { return false; }
};

/// Finds features in one camera image.
class Detector {
 public:
  virtual ~Detector() = default;
  virtual std::vector<Observation> detect(const Image& img, int camera_index) = 0;
};

}  // namespace dvs
