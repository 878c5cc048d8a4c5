// The scenario runner's own sections (dvs run): learn, servo, events, variants. Parsed
// strictly with dvs/yaml_util.hpp: errors are FormatErrors "FILE:LINE: ..." naming the key.
//
//   learn:  {method: dvs, max_iterations: 400, huber_px: 2, outlier_px: 6, test_samples: 20}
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
//                  # kinematics/marker: nominal (datasheet) | true
//   events:       # world changes; `at`: after_calibration (default) | before_servo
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
};
/// What changes in the world.
enum class EventKind {
  BumpCamera,  ///< a camera moves by a small pose in its own frame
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

struct EventSpec {
  EventTime at = EventTime::AfterCalibration;
  EventKind kind = EventKind::BumpCamera;
  std::string camera;                    ///< camera name (or index as text)
  Vec3 translation_m = Vec3::Zero();     ///< in the camera frame
  Vec3 rotation_rad = Vec3::Zero();      ///< rotation vector in the camera frame
  std::string describe() const;
};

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
