// Robot descriptions and scenario files: the shipped data loads with the published numbers,
// and every kind of bad input names the file, the line and the key.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "dvs/formats.hpp"
#include "dvs/model.hpp"
#include "dvs/robot.hpp"
#include "dvs/scenario.hpp"
#include "test_paths.hpp"

namespace dvs {
namespace {

const std::string kScenarios = std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios";

// A scratch scenario folder with robots/ copied from the source tree, so relative robot
// names resolve there.
class ScenarioFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::string(DVS_BINARY_DIR) + "/test_scratch/robot_scenario_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    ASSERT_EQ(std::system(("rm -rf '" + dir_ + "' && mkdir -p '" + dir_ + "/robots' && cp " + kScenarios +
                           "/robots/*.yaml '" + dir_ + "/robots/'")
                              .c_str()),
              0);
  }
  std::string write(const std::string& name, const std::string& text) {
    const std::string p = dir_ + "/" + name;
    std::ofstream(p) << text;
    return p;
  }
  // The message of the FormatError thrown by loading `text` as a scenario.
  std::string errorOf(const std::string& text) {
    const std::string p = write("s.yaml", text);
    try {
      loadScenario(p);
    } catch (const FormatError& e) {
      return e.what();
    }
    return "(no error)";
  }
  std::string dir_;
};

const char* kGood =
    "seed: 3\n"                                                                             // 1
    "world:\n"                                                                              // 2
    "  robot: ur5\n"                                                                        // 3
    "  cameras:\n"                                                                          // 4
    "    - {name: a, position: [1.5, 0, 1], look_at: [0.4, 0, 0.4]}\n"                      // 5
    "    - {name: b, position: [1.5, 0.5, 1], look_at: [0.4, 0, 0.4], fovy: 25}\n";         // 6

TEST(Robot, ShippedRobotsHaveThePublishedTables) {
  const RobotDescription ur5 = loadRobot(kScenarios + "/robots/ur5.yaml");
  ASSERT_EQ(ur5.dof(), 6);
  EXPECT_DOUBLE_EQ(ur5.dh_nominal(0, 1), 0.089159);
  EXPECT_DOUBLE_EQ(ur5.dh_nominal(1, 2), -0.425);
  EXPECT_DOUBLE_EQ(ur5.dh_nominal(2, 2), -0.39225);
  EXPECT_DOUBLE_EQ(ur5.dh_nominal(3, 1), 0.10915);
  EXPECT_DOUBLE_EQ(ur5.dh_nominal(4, 1), 0.09465);
  EXPECT_DOUBLE_EQ(ur5.dh_nominal(5, 1), 0.0823);
  EXPECT_NEAR(ur5.dh_nominal(0, 3), M_PI / 2, 1e-12);
  EXPECT_NEAR(ur5.dh_nominal(4, 3), -M_PI / 2, 1e-12);

  const RobotDescription xarm = loadRobot(kScenarios + "/robots/xarm6.yaml");
  ASSERT_EQ(xarm.dof(), 6);
  EXPECT_DOUBLE_EQ(xarm.dh_nominal(0, 1), 0.267);
  EXPECT_NEAR(xarm.dh_nominal(1, 2), std::hypot(0.2845, 0.0535), 1e-5);  // manual: 289.48866 mm
  EXPECT_NEAR(xarm.dh_nominal(1, 0), -std::atan2(0.2845, 0.0535), 1e-6);
  EXPECT_DOUBLE_EQ(xarm.dh_nominal(3, 1), 0.3425);

  const RobotDescription baxter = loadRobot(kScenarios + "/robots/baxter.yaml");
  ASSERT_EQ(baxter.dof(), 7);
  EXPECT_DOUBLE_EQ(baxter.dh_nominal(0, 1), 0.27035);
  EXPECT_DOUBLE_EQ(baxter.dh_nominal(0, 2), 0.069);
  EXPECT_DOUBLE_EQ(baxter.dh_nominal(6, 1), 0.229525);
  EXPECT_GT(baxter.base[2], 0.1);  // on a pedestal

  for (const RobotDescription* r : {&ur5, &xarm, &baxter}) {
    SCOPED_TRACE(r->name);
    // the true robot differs from the datasheet by a few mm and a fraction of a degree per link
    for (int i = 0; i < r->dof(); ++i) {
      EXPECT_LE(std::abs(r->dh_deviation(i, 1)), 0.005);
      EXPECT_LE(std::abs(r->dh_deviation(i, 2)), 0.005);
      EXPECT_LE(std::abs(r->dh_deviation(i, 0)), 0.5 * M_PI / 180);
      EXPECT_LE(std::abs(r->dh_deviation(i, 3)), 0.5 * M_PI / 180);
    }
    EXPECT_GT(r->dh_deviation.cwiseAbs().sum(), 0.01);
    EXPECT_TRUE((r->home.array() >= r->lower.array()).all() && (r->home.array() <= r->upper.array()).all());
    EXPECT_TRUE((r->max_velocity.array() > 0).all());
    EXPECT_LT((r->dhTrue() - r->dh_nominal - r->dh_deviation).norm(), 1e-15);
  }
}

TEST(Robot, ResolvesNamesAndPaths) {
  EXPECT_EQ(resolveRobotPath("ur5", kScenarios), kScenarios + "/robots/ur5.yaml");
  EXPECT_EQ(resolveRobotPath("robots/ur5", kScenarios), kScenarios + "/robots/ur5.yaml");
  EXPECT_EQ(resolveRobotPath("robots/ur5.yaml", kScenarios), kScenarios + "/robots/ur5.yaml");
  EXPECT_EQ(resolveRobotPath(kScenarios + "/robots/xarm6.yaml", "/nonexistent"), kScenarios + "/robots/xarm6.yaml");
  EXPECT_EQ(resolveRobotPath("no_such_robot", kScenarios), "");
  EXPECT_EQ(resolveRobotPath("", kScenarios), "");
}

TEST(Scenario, ShippedScenariosLoad) {
  for (const char* name : {"ur5", "xarm6", "baxter"}) {
    SCOPED_TRACE(name);
    const Scenario s = loadScenario(kScenarios + "/" + name + ".yaml");
    EXPECT_EQ(s.name, name);
    EXPECT_EQ(s.world.robot.name, name);
    ASSERT_EQ(s.world.cameras.size(), 2u);
    EXPECT_EQ(s.world.marker.numFeatures(), 12);
    EXPECT_EQ(s.collect.samples, 50);
    EXPECT_DOUBLE_EQ(s.collect.babble_rad, 0.3);
    for (const CameraSpec& c : s.world.cameras) {
      EXPECT_LE(c.fovy, 30);
      // a tag seen face-on from the camera's distance to its look-at point spans >= 25 px
      double fx, fy, cx, cy;
      intrinsicsFromSpec(c, fx, fy, cx, cy);
      EXPECT_GE(fy * s.world.marker.tag_size / (c.look_at - c.position).norm(), 25.0);
    }
  }
}

TEST_F(ScenarioFiles, DefaultsAndRawSections) {
  const std::string p = write("minimal.yaml", std::string(kGood) + "events:\n  - {at: 5, do: bump}\nlearn: {method: dvs}\n");
  const Scenario s = loadScenario(p);
  EXPECT_EQ(s.name, "minimal");
  EXPECT_EQ(s.seed, 3u);
  EXPECT_EQ(s.world.robot.name, "ur5");
  EXPECT_EQ(s.world.marker.ids, (std::vector<int>{0, 1, 2}));
  EXPECT_NEAR(s.world.marker.offset.z(), s.world.marker.cube_size / 2, 1e-12);
  EXPECT_EQ(s.world.cameras[0].width, 640);
  EXPECT_EQ(s.world.cameras[0].fovy, 30);
  EXPECT_EQ(s.world.cameras[1].fovy, 25);
  EXPECT_EQ(s.collect.samples, 50);
  ASSERT_TRUE(s.events.IsDefined());
  ASSERT_TRUE(s.events.IsSequence());
  EXPECT_EQ(s.events[0]["do"].as<std::string>(), "bump");
  EXPECT_EQ(s.events.Mark().line + 1, 8);  // the runner can name lines too
  EXPECT_TRUE(s.learn.IsDefined());
  EXPECT_FALSE(s.servo.IsDefined());
  EXPECT_FALSE(s.variants.IsDefined());
}

TEST_F(ScenarioFiles, ErrorsNameFileLineAndKey) {
  const std::string f = dir_ + "/s.yaml:";
  EXPECT_EQ(errorOf(std::string(kGood) + "colect: {samples: 3}\n").rfind(f + "7: unknown key 'colect' in '<top level>'", 0), 0u)
      << errorOf(std::string(kGood) + "colect: {samples: 3}\n");
  std::string bad = kGood;
  bad.replace(bad.find("fovy: 25"), 8, "fov: 25");
  EXPECT_EQ(errorOf(bad).rfind(f + "6: unknown key 'fov' in 'world.cameras[1]'", 0), 0u) << errorOf(bad);
  bad = kGood;
  bad.replace(bad.find("fovy: 25"), 8, "fovy: wide");
  EXPECT_EQ(errorOf(bad).rfind(f + "6: expected a number for 'world.cameras[1].fovy', got 'wide'", 0), 0u) << errorOf(bad);
  bad = kGood;
  bad.replace(bad.find("position: [1.5, 0.5, 1], "), 25, "");
  EXPECT_EQ(errorOf(bad).rfind(f + "6: missing value for 'world.cameras[1].position'", 0), 0u) << errorOf(bad);
  bad = kGood;
  bad.replace(bad.find("[1.5, 0, 1]"), 11, "[1.5, 0]");
  EXPECT_EQ(errorOf(bad).rfind(f + "5: expected a list of 3 numbers for 'world.cameras[0].position'", 0), 0u) << errorOf(bad);
  bad = kGood;
  bad.replace(bad.find("robot: ur5"), 10, "robot: ur55");
  EXPECT_EQ(errorOf(bad).rfind(f + "3: unknown robot 'ur55' for 'world.robot'", 0), 0u) << errorOf(bad);
  bad = kGood;
  bad.replace(bad.find("seed: 3"), 7, "seed: x");
  EXPECT_EQ(errorOf(bad).rfind(f + "1: expected an integer for 'seed'", 0), 0u) << errorOf(bad);
  EXPECT_EQ(errorOf("world: {robot: ur5, cameras: []}\n").rfind(f + "1: missing value for 'seed'", 0), 0u)
      << errorOf("world: {robot: ur5, cameras: []}\n");
  EXPECT_EQ(errorOf("seed: 1\nworld: {robot: ur5, cameras: []}\n").rfind(f + "2: expected a list of 1 to 4 cameras for 'world.cameras'", 0),
            0u);
  EXPECT_EQ(errorOf(std::string(kGood) + "  marker: {ids: [1, 2], faces: [up, up]}\n").rfind(f + "7: 'world.marker.faces[1]': face 'up' is used twice", 0), 0u)
      << errorOf(std::string(kGood) + "  marker: {ids: [1, 2], faces: [up, up]}\n");
  EXPECT_EQ(errorOf(std::string(kGood) + "  marker: {ids: [1, 2, 3], faces: [up, front]}\n").rfind(f + "7: 'world.marker': 3 tag ids but 2 faces", 0), 0u)
      << errorOf(std::string(kGood) + "  marker: {ids: [1, 2, 3], faces: [up, front]}\n");
  EXPECT_EQ(errorOf(std::string(kGood) + "  marker: {ids: [1, 2, 3], faces: [up, front, top]}\n").rfind(f + "7: 'world.marker.faces[2]': unknown face 'top'", 0), 0u);
  EXPECT_EQ(errorOf("seed: 1\nworld: [\n").rfind(f + "", 0), 0u);
  EXPECT_NE(errorOf("seed: 1\nworld: [\n").find("YAML syntax error"), std::string::npos);
  EXPECT_EQ(errorOf(std::string(kGood) + "    - {name: a, position: [2, 0, 1], look_at: [0, 0, 0]}\n").rfind(f + "7: 'world.cameras[2]': camera name 'a' is used twice", 0), 0u);
  EXPECT_EQ(errorOf(std::string(kGood) + "    - {name: c, position: [2, 0, 1], look_at: [2, 0, 1]}\n").rfind(f + "7: 'world.cameras[2]': look_at equals position", 0), 0u);
  try {
    loadScenario(dir_ + "/missing.yaml");
    FAIL() << "no error for a missing file";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), dir_ + "/missing.yaml: cannot open file");
  }
}

TEST_F(ScenarioFiles, RobotFileErrorsNameTheRobotFile) {
  const std::string rp = write("robots/bent.yaml",
                               "name: bent\n"
                               "links:\n"
                               "  - {d: 0.1, a: 0, alpha_deg: 90, lower_deg: -90, upper_deg: 90}\n"
                               "  - {d: 0.1, a: 0.3, alpha_deg: 0, lower_deg: -90, upper_deg: 90, home_deg: 95}\n");
  try {
    loadRobot(rp);
    FAIL() << "home outside the limits accepted";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(rp + ":4: 'links[1].home_deg' is outside the joint limits", 0), 0u) << e.what();
  }
  write("robots/bent.yaml", "name: bent\nlinks:\n  - {d: 0.1, a: 0, alpha_deg: 90, lower_deg: -90, upper_deg: 90, deviation: {dd: 1}}\n");
  try {
    loadRobot(rp);
    FAIL() << "unknown deviation key accepted";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(rp + ":3: unknown key 'dd' in 'links[0].deviation'", 0), 0u) << e.what();
  }
}

TEST_F(ScenarioFiles, WorldSpecVariantWithAnotherRobot) {
  const YAML::Node n = YAML::Load("robot: xarm6\ncameras:\n  - {name: a, position: [1.5, 0, 1], look_at: [0.4, 0, 0.4]}\n");
  const WorldSpec w = parseWorldSpec(n, "inline", dir_, "variants[0].world");
  EXPECT_EQ(w.robot.name, "xarm6");
  EXPECT_EQ(w.cameras.size(), 1u);
  try {
    parseWorldSpec(YAML::Load("robot: xarm6\ncameras: [{name: a, position: [1, 0, 1], look_at: [0, 0, 0], zoom: 2}]\n"), "inline", dir_,
                   "variants[0].world");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("inline:2: unknown key 'zoom' in 'variants[0].world.cameras[0]'", 0), 0u) << e.what();
  }
}

TEST(Scenario, CameraPoseLooksAtItsTargetWithUpUp) {
  CameraSpec c;
  c.position = Vec3(1.5, -0.4, 1.2);
  c.look_at = Vec3(0.3, 0.1, 0.5);
  const Iso3 wTc = cameraPoseFromSpec(c);
  EXPECT_NEAR((wTc.rotation().transpose() * wTc.rotation() - Mat3::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(wTc.rotation().determinant(), 1, 1e-12);
  Camera cam;
  cam.width = c.width;
  cam.height = c.height;
  intrinsicsFromSpec(c, cam.fx, cam.fy, cam.cx, cam.cy);
  EXPECT_NEAR(cam.fy, 240 / std::tan(15 * M_PI / 180), 1e-9);
  EXPECT_DOUBLE_EQ(cam.cx, 319.5);  // dataset convention: centre of the top-left pixel is 0
  EXPECT_DOUBLE_EQ(cam.cy, 239.5);
  const Iso3 cTw = wTc.inverse();
  Vec2 uv;
  ASSERT_TRUE(projectPoint(cam, cTw, c.look_at, uv));
  EXPECT_NEAR(uv.x(), cam.cx, 1e-9);
  EXPECT_NEAR(uv.y(), cam.cy, 1e-9);
  // a point above the target appears higher in the image (smaller v)
  ASSERT_TRUE(projectPoint(cam, cTw, c.look_at + Vec3(0, 0, 0.1), uv));
  EXPECT_LT(uv.y(), cam.cy - 10);
  EXPECT_NEAR(uv.x(), cam.cx, 1e-6);
  c.up = (c.look_at - c.position).normalized();
  EXPECT_THROW(cameraPoseFromSpec(c), std::invalid_argument);
}

}  // namespace
}  // namespace dvs
