// The scenario runner's sections (dvs/experiment.hpp): what each key of a servo, events and
// variants section turns into, the errors that name the file, line and key, the events'
// random parts drawn from the seed, and the calibrated baseline's errors of exactly the size
// asked for.
#include <gtest/gtest.h>

#include <cmath>

#include "dvs/experiment.hpp"
#include "dvs/formats.hpp"
#include "test_models.hpp"

namespace dvs {
namespace {

// The FormatError of f(), or "" when it throws none.
template <typename F>
std::string formatError(F&& f) {
  try {
    f();
  } catch (const FormatError& e) {
    return e.what();
  }
  return "";
}

TEST(Experiment, ServoSectionOverridesOnlyTheKeysItGives) {
  const YAML::Node n = YAML::Load(
      "trials: 7\n"
      "controllers: [broyden]\n"
      "tolerance_px: 0.5\n"
      "targets: {sigma_rad: 0.2, given_as: joints}\n"
      "calibration: {kind: errors, focal_pct: 2, kinematics: nominal}\n");
  ServoSpec defaults;
  defaults.gain = 4.5;
  const ServoSpec s = parseServoSpec(n, "s.yaml", defaults);
  EXPECT_EQ(s.trials, 7);
  EXPECT_EQ(s.controllers, std::vector<std::string>{"broyden"});
  EXPECT_DOUBLE_EQ(s.options.tolerance_px, 0.5);
  EXPECT_DOUBLE_EQ(s.targets.sigma_rad, 0.2);
  EXPECT_EQ(s.targets.given_as, TargetSpace::Joints);
  EXPECT_EQ(s.calibration.kind, CalibrationKind::Errors);
  EXPECT_DOUBLE_EQ(s.calibration.focal_pct, 2.0);
  EXPECT_EQ(s.calibration.kinematics, ModelSource::Nominal);
  EXPECT_EQ(s.calibration.marker, ModelSource::Nominal);  // not given: a calibration with errors takes the datasheet
  EXPECT_EQ(parseServoSpec(YAML::Load("calibration: {kind: exact}"), "s.yaml").calibration.marker, ModelSource::True);
  EXPECT_DOUBLE_EQ(s.gain, 4.5);                       // not given: the defaults passed in
  EXPECT_EQ(s.targets.min_visible, defaults.targets.min_visible);
}

TEST(Experiment, BadServoKeysNameTheFileLineAndKey) {
  const std::string typo = formatError([] { parseServoSpec(YAML::Load("trials: 3\ntrails: 4\n"), "s.yaml"); });
  EXPECT_EQ(typo.rfind("s.yaml:2: ", 0), 0u) << typo;
  EXPECT_NE(typo.find("'trails'"), std::string::npos) << typo;
  const std::string range = formatError([] { parseServoSpec(YAML::Load("trials: 0\n"), "s.yaml"); });
  EXPECT_EQ(range.rfind("s.yaml:1: ", 0), 0u) << range;
  EXPECT_NE(range.find("trials"), std::string::npos) << range;
  const std::string kind =
      formatError([] { parseServoSpec(YAML::Load("calibration:\n  kind: roughly\n"), "s.yaml"); });
  EXPECT_EQ(kind.rfind("s.yaml:2: ", 0), 0u) << kind;
  EXPECT_NE(kind.find("roughly"), std::string::npos) << kind;
}

TEST(Experiment, EventsDuringTheTaskAndTheirUnits) {
  const YAML::Node n = YAML::Load(
      "- {at: before_servo, bump_camera: {camera: left, translation_mm: [12, 0, -4], rotation_deg: [0, 90, 0]}}\n"
      "- {at: {trial: 12}, refocus_camera: {camera: right, focal_pct: 5, principal_px: [4, -3]}}\n"
      "- {at: {trial: 20}, change_kinematics: {links: [{link: 2, d_mm: 2, a_mm: -3}], tool_mm: 30}}\n");
  const std::vector<EventSpec> ev = parseEvents(n, "e.yaml");
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].at, EventTime::BeforeServo);
  EXPECT_EQ(ev[0].kind, EventKind::BumpCamera);
  EXPECT_EQ(ev[0].camera, "left");
  EXPECT_LT((ev[0].translation_m - Vec3(0.012, 0, -0.004)).norm(), 1e-15);
  EXPECT_NEAR(ev[0].rotation_rad.y(), M_PI / 2, 1e-15);
  EXPECT_EQ(ev[1].at, EventTime::AtTrial);
  EXPECT_EQ(ev[1].trial, 12);
  EXPECT_DOUBLE_EQ(ev[1].focal_scale, 1.05);
  EXPECT_EQ(ev[1].principal_shift_px, Vec2(4, -3));
  EXPECT_EQ(ev[2].kind, EventKind::ChangeKinematics);

  std::mt19937_64 rng(1);
  const EventSpec r = resolveEvent(ev[2], 6, rng);
  ASSERT_EQ(r.dh_delta.rows(), 6);
  Eigen::Matrix<double, 6, 4> expect = Eigen::Matrix<double, 6, 4>::Zero();
  expect(2, 1) = 0.002;   // d of link 2
  expect(2, 2) = -0.003;  // a of link 2
  expect(5, 1) = 0.030;   // the tool adapter lengthens the last link's d
  EXPECT_LT((r.dh_delta - expect).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_THROW(resolveEvent(ev[2], 2, rng), std::invalid_argument);  // link 2 of a 2-link arm
}

TEST(Experiment, RandomLinkChangesAreSeededAndOfTheSizeAsked) {
  const std::vector<EventSpec> ev =
      parseEvents(YAML::Load("- {at: {trial: 3}, change_kinematics: {random_mm: 2}}\n"), "e.yaml");
  std::mt19937_64 a(7), b(7), c(8);
  const EventSpec ra = resolveEvent(ev[0], 6, a), rb = resolveEvent(ev[0], 6, b), rc = resolveEvent(ev[0], 6, c);
  EXPECT_EQ(ra.dh_delta, rb.dh_delta);
  EXPECT_NE(ra.dh_delta, rc.dh_delta);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(ra.dh_delta(i, 0), 0.0);  // theta and alpha stay
    EXPECT_EQ(ra.dh_delta(i, 3), 0.0);
    for (int col : {1, 2}) {  // d and a move by 1-2 mm, either way
      EXPECT_GE(std::abs(ra.dh_delta(i, col)), 0.001);
      EXPECT_LE(std::abs(ra.dh_delta(i, col)), 0.002);
    }
  }
}

TEST(Experiment, BadEventsNameTheirKey) {
  const std::string none = formatError([] { parseEvents(YAML::Load("- {at: before_servo}\n"), "e.yaml"); });
  EXPECT_NE(none.find("exactly one of"), std::string::npos) << none;
  const std::string nothing =
      formatError([] { parseEvents(YAML::Load("- {at: {trial: 1}, change_kinematics: {tool_mm: 0}}\n"), "e.yaml"); });
  EXPECT_NE(nothing.find("changes nothing"), std::string::npos) << nothing;
  const std::string focal = formatError(
      [] { parseEvents(YAML::Load("- {at: {trial: 1}, refocus_camera: {camera: 0, focal_pct: 120}}\n"), "e.yaml"); });
  EXPECT_EQ(focal.rfind("e.yaml:1: ", 0), 0u) << focal;
  EXPECT_NE(focal.find("events[0].refocus_camera.focal_pct"), std::string::npos) << focal;
}

TEST(Experiment, VariantsOverrideTheirKeysAndNeedDistinctNames) {
  const YAML::Node base = YAML::Load("{robot: ur5, cameras: 2, marker: cube}");
  const std::vector<VariantSpec> v =
      parseVariants(YAML::Load("- {name: a, world: {robot: xarm6}}\n- {name: b}\n"), "v.yaml");
  ASSERT_EQ(v.size(), 2u);
  const YAML::Node w = overrideKeys(base, v[0].world);
  EXPECT_EQ(w["robot"].as<std::string>(), "xarm6");
  EXPECT_EQ(w["cameras"].as<int>(), 2);
  EXPECT_EQ(w["marker"].as<std::string>(), "cube");
  EXPECT_EQ(overrideKeys(base, v[1].world)["robot"].as<std::string>(), "ur5");
  const std::string dup = formatError([] { parseVariants(YAML::Load("- {name: a}\n- {name: a}\n"), "v.yaml"); });
  EXPECT_EQ(dup.rfind("v.yaml:2: ", 0), 0u) << dup;
  EXPECT_NE(dup.find("duplicate variant name 'a'"), std::string::npos) << dup;
}

TEST(Experiment, CalibrationErrorsHaveExactlyTheSizeAsked) {
  const Model truth = test::makeModel(test::ur5Dh(), 2, 6, 3);
  Model nominal = truth;
  nominal.dh(1, 2) += 0.01;
  CalibrationSpec c;
  c.kind = CalibrationKind::Errors;
  c.focal_pct = 1;
  c.principal_px = 3;
  c.extrinsic_mm = 5;
  c.extrinsic_deg = 0.5;
  c.kinematics = ModelSource::Nominal;
  std::mt19937_64 rng(4);
  const Model m = calibratedModel(truth, nominal, c, rng);
  EXPECT_EQ(m.dh, nominal.dh);
  EXPECT_EQ(m.features, truth.features);
  for (int k = 0; k < 2; ++k) {
    const Camera &a = m.cameras[k], &t = truth.cameras[k];
    EXPECT_NEAR(std::abs(a.fx / t.fx - 1), 0.01, 1e-12);
    EXPECT_NEAR(std::abs(a.fy / t.fy - 1), 0.01, 1e-12);
    EXPECT_NEAR(std::hypot(a.cx - t.cx, a.cy - t.cy), 3.0, 1e-9);
    // the camera's pose error, in its own frame: 5 mm and 0.5 degrees
    const Iso3 d = poseToIso(t.extrinsics) * poseToIso(a.extrinsics).inverse();
    EXPECT_NEAR(d.translation().norm(), 0.005, 1e-12);
    EXPECT_NEAR(Eigen::AngleAxisd(d.linear()).angle(), 0.5 * M_PI / 180, 1e-12);
  }
  c.kind = CalibrationKind::Exact;
  const Model exact = calibratedModel(truth, nominal, c, rng);
  EXPECT_EQ(exact.cameras[1].extrinsics, truth.cameras[1].extrinsics);
  EXPECT_THROW(calibratedModel(truth, test::makeModel(test::ur5Dh(), 1, 6, 3), c, rng), std::invalid_argument);
}

TEST(Experiment, CamerasAreNamedOrNumbered) {
  Model m = test::makeModel(test::ur5Dh(), 2, 4, 1);
  m.cameras[0].name = "left";
  m.cameras[1].name = "right";
  EXPECT_EQ(cameraIndex(m, "right"), 1);
  EXPECT_EQ(cameraIndex(m, "0"), 0);
  EXPECT_THROW(cameraIndex(m, "2"), std::invalid_argument);
  try {
    cameraIndex(m, "top");
    ADD_FAILURE() << "an unknown camera accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("cameras: left, right"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dvs
