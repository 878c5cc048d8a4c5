// A simulated robot seen by fixed cameras: MuJoCo 2.2 kinematics and collisions, OSMesa
// off-screen rendering, AprilTag detection. Built from a WorldSpec (dvs/scenario.hpp).
//
// The MJCF is generated from the robot's TRUE DH table (nominal + deviation): one body per
// joint with a hinge about its z axis (body i's frame is DH frame i-1 turned by q_i), capsules
// along d and a, a flange body whose frame is the DH flange frame e, and the marker cube on it
// with tag36h11 textures written straight into the cube texture. Collisions are checked
// between links more than two bodies apart and between links and the floor (z = 0).
//
// Frames: w world (z up, floor z = 0), b robot mount (wTb = robot.base), e flange, c camera in
// ViSP's convention (x right, y down, z forward; MuJoCo's camera is this turned 180 deg
// about x). Pixels follow the dataset convention (FORMATS.md: centre of the top-left pixel is
// (0, 0)).
//
// No MuJoCo or OSMesa type appears here: the implementation lives behind a pimpl, so the
// scenario runner can include this header with the core alone.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "dvs/model.hpp"
#include "dvs/scenario.hpp"
#include "dvs/world.hpp"

namespace dvs::sim {

struct MujocoWorldOptions {
  bool shadows = false;  ///< shadows cost 2-6x render time and help nothing here
  /// Off-screen multisampling (MJCF quality/offsamples). 4 costs ~3x render time with
  /// llvmpipe and did not change the corner accuracy measured on UR5 data (0.18 px mean).
  int multisamples = 0;
};

class MujocoWorld : public World {
 public:
  /// Builds the world. `detector` finds the features in each rendered image; when null, an
  /// AprilTag tag36h11 detector (plugins/apriltag) configured from spec.marker is used and
  /// kept in step with setMarker(). Throws std::runtime_error with one clear message when
  /// OSMesa or the GL context cannot be created, std::invalid_argument for a bad spec.
  explicit MujocoWorld(const WorldSpec& spec, std::unique_ptr<Detector> detector = nullptr,
                       const MujocoWorldOptions& options = {});
  ~MujocoWorld() override;
  MujocoWorld(const MujocoWorld&) = delete;
  MujocoWorld& operator=(const MujocoWorld&) = delete;

  // dvs::World
  int dof() const override;
  /// retiredFeatures() + the current marker's 4 per tag.
  int numFeatures() const override;
  std::vector<CameraInfo> cameras() const override;
  JointLimits limits() const override;
  Eigen::VectorXd home() const override;
  Eigen::VectorXd joints() const override;
  /// Clamps q to the limits, moves the robot; false when it is in collision.
  bool setJoints(const Eigen::VectorXd& q) override;
  /// Renders every camera and runs the detector on each image (translated as
  /// refocusCamera says); features numbered as truth() says.
  std::vector<Observation> observe() override;
  /// Image of camera `camera` at the current joints (rendered when stale), the one observe()
  /// detects in.
  bool image(int camera, Image& out) override;

  /// The true generative model (FORMATS.md): true DH, base = mount pose, features = the tag
  /// corners in the flange frame, intrinsics from fovy and size (then refocusCamera's exact
  /// scale and shift), extrinsics cTw (ViSP convention). Features: those of the markers that
  /// swapMarker took off (no longer detected, kept at their old positions), then the current
  /// marker's, tag k corner c at (retired + 4k + c), detector corner order. Follows every
  /// change below.
  Model truth() const;
  /// The datasheet model: nominal DH, the current marker's corners as designed (its spec's
  /// tag size; truth() has them as the texture draws them, 0.3% larger for the shipped cubes)
  /// and the same cameras as truth() (what a calibrated baseline would use).
  Model nominal() const;
  /// MuJoCo's own pose of the flange body wTe at the current joints (should equal the true
  /// model's forward kinematics; exposed to test the DH-to-MJCF conversion).
  Iso3 flangePose() const;
  /// Pairs of bodies ("link3", "flange", "world", ...) in contact at the current joints.
  std::vector<std::pair<std::string, std::string>> contacts() const;
  /// The spec the world currently implements (after changes).
  const WorldSpec& spec() const;
  /// The MJCF text currently loaded (for debugging).
  std::string mjcf() const;

  // Changes while running (each rebuilds what it must; joints are kept).
  /// Puts camera `index` at `position` looking at `look_at` (world frame, metres).
  void moveCamera(int index, const Vec3& position, const Vec3& look_at);
  /// Moves camera `index` by a pose expressed in its own (ViSP) frame: wTc <- wTc * cTc_new.
  void moveCameraBy(int index, const Iso3& cTc_new);
  /// Sets camera `index`'s pose wTc (ViSP camera convention) directly.
  void setCameraPose(int index, const Iso3& wTc);
  /// Current pose wTc of camera `index` (ViSP convention).
  Iso3 cameraPose(int index) const;
  /// Adds a camera, numbered after the others (truth() lists it last); returns its index.
  /// Works mid-run: the joints and the other cameras are kept. Throws std::invalid_argument
  /// for a repeated name, a size <= 0, fovy outside (0, 180) or a degenerate pose.
  int addCamera(const CameraSpec& camera);
  /// Changes camera `index`'s intrinsics: fx, fy <- focal_scale * (fx, fy), (cx, cy) <-
  /// (cx, cy) + principal_shift_px (pixels). MuJoCo 2.2 has only fovy, so the camera's fovy
  /// becomes 2 atan((H/2) / fy); truth() reports fx, fy, cx, cy exactly as computed here (the
  /// renderer works in float). MuJoCo cannot move the principal point: the rendered image is
  /// translated by the total shift before detection, by exact subpixel bilinear
  /// interpolation (pixels from outside the rendered image are black), so a point at u in
  /// the unshifted image lies at u + shift; image() returns the translated image. Changes
  /// accumulate. Throws std::out_of_range for a bad index, std::invalid_argument for
  /// focal_scale <= 0, a non-finite shift or a resulting fovy outside (0, 180).
  void refocusCamera(int index, double focal_scale, const Vec2& principal_shift_px);
  /// Puts a different marker on the flange and renumbers from scratch: features are the new
  /// marker's corners 0 .. 4k-1 (a marker swapped out before is forgotten). For a change
  /// during a run use swapMarker().
  void setMarker(const MarkerSpec& marker);
  /// Swaps the marker during a run (world_change.hpp's marker_swapped): the new marker's
  /// features are numbered after all the old ones, so numFeatures() grows by the new count;
  /// the old features stay in truth() at their positions but are no longer detected. The
  /// world's own detector is told the new ids; a caller's detector must number the current
  /// marker's corners 4k + c itself (the world adds the offset). Throws
  /// std::invalid_argument for a marker without tags or with a face per id missing.
  void swapMarker(const MarkerSpec& marker);
  /// Number of features of markers swapped out (the offset of the current marker's).
  int retiredFeatures() const;
  /// Sets the true robot's deviation of link `link` ([theta_offset, d, a, alpha], radians
  /// and metres) from the nominal table.
  void setLinkDeviation(int link, const Eigen::Vector4d& deviation);
  /// Sets the true DH row of link `link`, keeping the nominal table (deviation = dh - nominal).
  void setLinkTrueDh(int link, const Eigen::Vector4d& dh);
  /// Adds dh_delta (dof x 4: [theta_offset, d, a, alpha] per link, radians and metres) to the
  /// true DH table, rebuilding once; nominal() is unchanged. Throws std::invalid_argument for
  /// another row count or a non-finite entry.
  void changeKinematics(const Eigen::Matrix<double, Eigen::Dynamic, 4>& dh_delta);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dvs::sim
