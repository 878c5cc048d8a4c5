// Scenarios (scenarios/*.yaml): a simulated world (robot, marker, cameras), data collection
// settings, and raw sections that belong to the scenario runner.
//
//   name: ur5                      # optional
//   description: "..."             # optional
//   seed: 7
//   world:
//     robot: ur5                   # scenarios/robots/ur5.yaml, or a path relative to the scenarios folder
//     # or a URDF (urdf.hpp; path relative to this file), the marker on link `flange`:
//     # robot: {urdf: robots/arm6.urdf, flange: tool0, home_deg: [...], base: [x, y, z, rx_deg, ry_deg, rz_deg]}
//     marker: {cube_size: 0.06, tag_size: 0.05, ids: [0, 1, 2], faces: [front, right, up], offset: [0, 0, 0.03]}
//     cameras:
//       - {name: left, position: [x, y, z], look_at: [x, y, z], up: [0, 0, 1], fovy: 30, width: 640, height: 480}
//   collect: {samples: 50, babble_rad: 0.3}
//   # or: collect {samples: 20, up_to: 150}: after the 20, more samples while the learner's
//   # forecast asks for them (LearnSummary::samples_for_105), up to 150 in all (dvs run)
//   learn: ...  servo: ...  events: ...  variants: ...   # kept raw, not validated here
//
// Unknown keys, wrong types, missing values and unknown robots are FormatErrors naming the
// file, the line and the key path ("FILE:LINE: unknown key 'k' in 'world.cameras[1]'").
// No MuJoCo types here: the simulated world (plugins/mujoco) is built from a WorldSpec.
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "dvs/formats.hpp"
#include "dvs/model.hpp"
#include "dvs/robot.hpp"

namespace dvs {

/// Marker: a cube on the flange with AprilTag tag36h11 tags on some of its faces.
/// Faces are named in the flange frame e: front +x, back -x, left +y, right -y, up +z
/// (away from the flange), down -z. Tag k (id ids[k]) is on faces[k]; its corners are
/// features 4k .. 4k+3 in the detector's corner order.
struct MarkerSpec {
  double cube_size = 0.06;  ///< edge length (metres)
  double tag_size = 0.05;   ///< edge of the tag's black border square (metres); <= cube_size
  std::vector<int> ids{0, 1, 2};
  std::vector<std::string> faces{"front", "right", "up"};
  Vec3 offset{0, 0, 0.03};  ///< cube centre in the flange frame (default: sitting on the flange)

  int numTags() const { return static_cast<int>(ids.size()); }
  int numFeatures() const { return 4 * numTags(); }
};

/// Outward normal and in-face axes of a named cube face ("front" +x, "back" -x, "left" +y,
/// "right" -y, "up" +z, "down" -z) in the cube (= flange) frame: `right` and `up` are the
/// directions of the tag bitmap's +column and -row (its top) as seen from outside; the "up" of
/// a side face is +z, that of the up/down faces +x. Throws std::invalid_argument otherwise.
void markerFaceAxes(const std::string& face, Vec3& normal, Vec3& right, Vec3& up);

/// Tag corners of a marker in the flange frame (3 x 4k): feature 4k + c is corner c of tag k
/// in the detector's order (tag bitmap bottom-left, bottom-right, top-right, top-left, seen
/// from outside the cube).
Eigen::Matrix3Xd markerCorners(const MarkerSpec& marker);
/// The marker's tags as squares of features (Dataset::squares): {4k, 4k+1, 4k+2, 4k+3}.
std::vector<Square> markerSquares(const MarkerSpec& marker);

/// A fixed pinhole camera looking from `position` at `look_at` (world frame, metres), with
/// `up` giving the image's up direction, vertical field of view `fovy` in degrees.
struct CameraSpec {
  std::string name;
  Vec3 position{1, 0, 1};
  Vec3 look_at{0, 0, 0.5};
  Vec3 up{0, 0, 1};
  double fovy = 30;
  int width = 640, height = 480;
  Eigen::Vector4d distortion = Eigen::Vector4d::Zero();  ///< lens [k1, k2, p1, p2] (model.hpp); zero: pinhole
};

struct WorldSpec {
  RobotDescription robot;
  MarkerSpec marker;
  std::vector<CameraSpec> cameras;
};

/// Most samples a scenario collects (collect.samples, learn.test_samples, dvs collect --samples).
inline constexpr int kMaxRunSamples = 100000;

struct CollectSpec {
  int samples = 50;
  double babble_rad = 0.3;  ///< standard deviation of the Gaussian babble per joint (radians)
  /// When > 0 (>= samples): the runner learns from `samples`, then collects the samples the
  /// learner's forecast says would bring its error to 1.05x the noise floor and learns again,
  /// up to this many samples in all. 0: exactly `samples`.
  int up_to = 0;
};

struct Scenario {
  std::string path;        ///< the file it was loaded from
  std::string name;        ///< defaults to the file's stem
  std::string description;
  unsigned seed = 0;
  WorldSpec world;
  CollectSpec collect;
  /// Raw sections for the runner, not validated here; an absent section has IsDefined() false.
  /// Marks (line numbers) of the file are kept, so the runner can report "FILE:LINE:" too.
  YAML::Node learn{YAML::NodeType::Undefined}, servo{YAML::NodeType::Undefined}, events{YAML::NodeType::Undefined},
      variants{YAML::NodeType::Undefined};
};

/// Loads and validates a scenario file. Throws FormatError.
Scenario loadScenario(const std::string& path);

/// Parses a `world:` map. `ctx_path` is the node's key path for messages (e.g. "world" or
/// "variants[2].world"); `scenarios_dir` resolves the robot reference. Throws FormatError.
WorldSpec parseWorldSpec(const YAML::Node& node, const std::string& file, const std::string& scenarios_dir,
                         const std::string& ctx_path = "world");

/// Parses one camera map (the runner uses it for events that add a camera).
CameraSpec parseCameraSpec(const YAML::Node& node, const std::string& file, const std::string& ctx_path);

/// Parses one marker map (events that put a different marker on the flange).
MarkerSpec parseMarkerSpec(const YAML::Node& node, const std::string& file, const std::string& ctx_path);

/// The folder of the shipped scenarios and robot tables: $DVS_DATA_DIR when set, else found
/// from where this library (or the running program) lies: PREFIX/share/durablevs/scenarios for
/// an installed dvs or a program linked with the installed library, the source tree's
/// scenarios/ for a build inside it. Nothing is compiled in. Throws std::runtime_error
/// saying what to set when none is found.
std::string dataDir();

/// The folder holding the scenario files, for resolving robot names: the scenario's own
/// folder if it has robots/, else dataDir().
std::string scenariosDirFor(const std::string& scenario_path);

/// Camera pose in the world (ViSP convention: x right, y down, z forward) from a spec:
/// wTc with z along look_at - position and y along -up projected. Throws
/// std::invalid_argument if look_at == position or up is parallel to the view direction.
Iso3 cameraPoseFromSpec(const CameraSpec& c);

/// Where a model's kinematics or marker geometry come from.
enum class ModelSource {
  Nominal,  ///< the datasheet (DH table, marker drawing)
  True,     ///< the true world
};
const char* toString(ModelSource s);  ///< "nominal" | "true"

/// The generative model of a world spec: base = the robot's mount pose, DH = the true table
/// (nominal + deviation) or the nominal one, features = the marker's tag corners, cameras from
/// their specs (intrinsics from fovy and size, extrinsics cTw).
Model modelFromWorldSpec(const WorldSpec& w, ModelSource kinematics);

/// The model camera of a spec: intrinsics from fovy and size, extrinsics cTw.
Camera cameraFromSpec(const CameraSpec& c);

/// Pinhole intrinsics from the field of view and size: fy = fx = (H/2)/tan(fovy/2),
/// principal point in the dataset pixel convention (centre of the top-left pixel = 0):
/// cx = W/2 - 0.5, cy = H/2 - 0.5.
void intrinsicsFromSpec(const CameraSpec& c, double& fx, double& fy, double& cx, double& cy);

}  // namespace dvs
