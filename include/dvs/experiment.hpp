// The scenario runner's own sections (dvs run): learn, servo, events, variants. Parsed
// strictly with dvs/yaml_util.hpp: errors are FormatErrors "FILE:LINE: ..." naming the key.
// docs/scenarios.md is the reference for every key of a scenario file; the defaults:
//
//   learn:  {method: dvs, max_iterations: 400, huber_px: 2, outlier_px: 1.5, test_samples: 20, lens: auto}
//   servo:
//     trials: 10
//     controllers: [learned-jacobian, calibrated-visp, learned-inference, broyden]
//     tolerance_px: 1.0      # converged when the mean feature error stays below this...
//     settle_steps: 3        # ...for this many steps
//     max_steps: 150
//     dt: 0.1                # control period (s)
//     gain: 3.0              # lambda (1/s), every controller
//     min_features: 4        # fewer matched features stop a trial ("features_lost")
//     stall_steps: 30        # no 1% progress in this many steps stops a trial ("stalled"; 0: never)
//     targets: {sigma_rad: 0.25, min_visible: 8, given_as: pixels}
//              # random reachable start/target around home. given_as: pixels (the target's
//              # detections, default) | joints (the target configuration: each model-based
//              # controller turns it into pixels with its own model; broyden gets the pixels)
//     calibration: {kind: errors, focal_pct: 1, principal_px: 3, extrinsic_mm: 5,
//                   extrinsic_deg: 0.5, kinematics: nominal, marker: nominal}
//                  # kind: exact (the true model) | errors (true model perturbed as given);
//                  # kinematics/marker: nominal (datasheet, the marker as designed) | true
//   events:       # world changes; `at`: after_calibration (default) | before_servo | {trial: N[, step: K]}
//     - {at: after_calibration, bump_camera: {camera: left, translation_mm: [12, 8, 0], rotation_deg: [0, 1.5, 0]}}
//   variants:     # run everything again per entry, each overriding keys of `world` and `servo`
//     - {name: ur5, world: {robot: ur5}}
//     - {name: xarm6, world: {robot: xarm6, cameras: [...]}, servo: {calibration: {kind: exact}}}
// A camera bump's translation and rotation are in the camera's own frame (ViSP convention).
#pragma once

#include <yaml-cpp/yaml.h>

#include <random>
#include <string>
#include <vector>

#include "dvs/controllers.hpp"
#include "dvs/learn.hpp"
#include "dvs/model.hpp"
#include "dvs/scenario.hpp"
#include "dvs/servo.hpp"

namespace dvs {

/// How the calibrated baseline was calibrated.
enum class CalibrationKind {
  Exact,   ///< the true model
  Errors,  ///< the true model perturbed as a CalibrationSpec says
};
/// How a servo target is given to the controllers.
enum class TargetSpace {
  Pixels,  ///< the target's detections
  Joints,  ///< the target configuration: each model-based controller predicts its pixels
};
/// When a world change happens.
enum class EventTime {
  AfterCalibration,  ///< after the baseline is calibrated, before collection and learning
  BeforeServo,       ///< after learning, before the servo trials
  AtTrial,           ///< during the task: before trial EventSpec::trial (0-based) of every controller,
                     ///< or after EventSpec::step control steps of it
};
/// What changes in the world (the five kinds; see world_change.hpp for the model world).
enum class EventKind {
  BumpCamera,        ///< a camera moves by a small pose in its own frame
  AddCamera,         ///< a new camera, never seen by the model, numbered after the others
  RefocusCamera,     ///< a camera's focal length and principal point change
  SwapMarker,        ///< another marker on the flange: new features, numbered after the old ones
  ChangeKinematics,  ///< link lengths and offsets change (a tool adapter, a repaired joint)
};

/// The names used in scenario files ("exact", "nominal", "pixels", "after_calibration", ...).
const char* toString(CalibrationKind k);
const char* toString(TargetSpace t);
const char* toString(EventTime t);
const char* toString(EventKind k);

/// Bounds of the servo section, checked before anything is allocated: trials and steps per
/// trial, and their product over the controllers (every step is recorded, ~100 bytes each).
inline constexpr int kMaxTrials = 10000;
inline constexpr int kMaxServoSteps = 10000;
inline constexpr long long kMaxServoRecordSteps = 5000000;


struct CalibrationSpec {
  CalibrationKind kind = CalibrationKind::Exact;
  double focal_pct = 0;            ///< relative focal error (percent, random sign per axis)
  double principal_px = 0;         ///< principal point error (pixels, random direction)
  double extrinsic_mm = 0;         ///< camera position error (mm, random direction)
  double extrinsic_deg = 0;        ///< camera orientation error (degrees, random axis)
  ModelSource kinematics = ModelSource::True;
  ModelSource marker = ModelSource::True;
  /// One line for a report: kind, errors, sources.
  std::string describe() const;
};

struct TargetSpec {
  double sigma_rad = 0.25;  ///< std of start and target joints around home
  int min_visible = 8;      ///< features each camera must see at start and target
  TargetSpace given_as = TargetSpace::Pixels;
};

struct ServoSpec {
  int trials = 10;
  std::vector<std::string> controllers{"learned-jacobian", "calibrated-visp", "learned-inference", "broyden"};
  ServoOptions options;
  double gain = 3.0;
  TargetSpec targets;
  CalibrationSpec calibration;
};

struct LearnSpec {
  LearnOptions options;
  int test_samples = 20;  ///< extra samples for the held-out reconstruction error
};

/// One change of the world. In a scenario file:
///   events:
///     - {at: before_servo, bump_camera: {camera: left, translation_mm: [20, 0, 0], rotation_deg: [0, 2, 0]}}
///     - {at: {trial: 12, step: 20}, add_camera: {name: top, position: [..], look_at: [..], fovy: 40}}
///     - {at: {trial: 20}, refocus_camera: {camera: right, focal_pct: 5, principal_px: [4, -3]}}
///     - {at: {trial: 28}, swap_marker: {ids: [3, 4, 5], tag_size: 0.04, faces: [front, right, up]}}
///     - {at: {trial: 36}, change_kinematics: {links: [{link: 2, d_mm: 2, a_mm: -3}], random_mm: 1, tool_mm: 30}}
struct EventSpec {
  EventTime at = EventTime::AfterCalibration;
  int trial = 0;                         ///< AtTrial: the trial before which (or during which) it happens
  /// AtTrial: 0 before the trial; K > 0 after K control steps of it, in the trial of every
  /// controller (one that ended sooner meets the change at its next trial)
  int step = 0;
  EventKind kind = EventKind::BumpCamera;
  std::string camera;                    ///< bump_camera, refocus_camera: camera name (or index as text)
  Vec3 translation_m = Vec3::Zero();     ///< bump_camera: in the camera frame
  Vec3 rotation_rad = Vec3::Zero();      ///< bump_camera: rotation vector in the camera frame
  double focal_scale = 1.0;              ///< refocus_camera: fx, fy multiplied by this (1 + focal_pct/100)
  Vec2 principal_shift_px = Vec2::Zero();///< refocus_camera: added to cx, cy
  CameraSpec new_camera;                 ///< add_camera
  MarkerSpec new_marker;                 ///< swap_marker
  /// change_kinematics: rows [link, theta_offset, d, a, alpha] (link 0-based; radians, metres)
  /// added to the true DH table, as the file gives them.
  std::vector<Eigen::Matrix<double, 5, 1>> link_deltas;
  double random_m = 0;                   ///< change_kinematics: each link's d and a also move by +-random_m (seeded)
  double tool_m = 0;                     ///< change_kinematics: a tool adapter: the last link's d grows by this
  /// change_kinematics, resolved for a robot (resolveEvent): dof x 4 additions to the DH table.
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh_delta;
  /// What changes and when ("bump camera 'left' by 18.7 mm, 1.87 deg (trial 5, after step 8)").
  std::string describe() const;
  /// What changes only.
  std::string describeChange() const;
};

/// When a change during the task happens, for a person: "before trial 12", "trial 5, after step 8".
std::string atTrialText(int trial, int step);

/// The event with its random parts drawn (change_kinematics: dh_delta from link_deltas,
/// random_m and tool_m for a robot of `dof` joints). Throws std::invalid_argument when a link
/// index is out of range.
EventSpec resolveEvent(const EventSpec& e, int dof, std::mt19937_64& rng);

struct VariantSpec {
  std::string name;
  YAML::Node world;  ///< keys overriding the scenario's world (a map, or null)
  YAML::Node servo;  ///< keys overriding the scenario's servo section (a map, or null)
};

/// `base` (a map or undefined) with the keys of `over` replacing its own; the values are the
/// original nodes (shared), so that their line numbers survive.
YAML::Node overrideKeys(const YAML::Node& base, const YAML::Node& over);

LearnSpec parseLearnSpec(const YAML::Node& n, const std::string& file);
/// Parses a servo map; keys absent from `n` keep their value in `defaults` (a variant's servo
/// map overrides the scenario's). `ctx_path` names the map in messages. Controller names are
/// checked against `controllers` when given (else any name is accepted here).
ServoSpec parseServoSpec(const YAML::Node& n, const std::string& file, const ServoSpec& defaults = {},
                         const std::string& ctx_path = "servo", const ControllerRegistry* controllers = nullptr);
/// Refuses servo settings the world cannot meet, before any work: `targets.min_visible` or
/// `min_features` above the marker's `features`. Throws FormatError "FILE: 'CTX.key' ...".
void checkServoFitsWorld(const ServoSpec& s, int features, const std::string& file,
                         const std::string& ctx_path = "servo");
std::vector<EventSpec> parseEvents(const YAML::Node& n, const std::string& file);
std::vector<VariantSpec> parseVariants(const YAML::Node& n, const std::string& file);

/// The model a calibrated baseline works with: cameras from `truth` (perturbed as `c` says,
/// with `rng`), kinematics and features from `truth` or `nominal`. Throws
/// std::invalid_argument if the shapes of truth and nominal differ.
Model calibratedModel(const Model& truth, const Model& nominal, const CalibrationSpec& c, std::mt19937_64& rng);

/// Index of camera `ref` (a name, or a number) in `m`; throws std::invalid_argument.
int cameraIndex(const Model& m, const std::string& ref);

}  // namespace dvs
