// The simulated world against its own truth: the MJCF reproduces the true DH chain, the true
// model predicts the detected corners to the detector's accuracy without bias (the tags as the
// texture draws them), collisions are seen, and every change to the world is followed by
// truth().
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "dvs/model.hpp"
#include "dvs/scenario.hpp"
#include "dvs_mujoco/mujoco_world.hpp"
#include "mujoco/sim_residuals.hpp"
#include "test_paths.hpp"

namespace dvs::sim {
namespace {

const std::string kScenarios = std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios";

using test::babble;
using test::Residuals;
using test::residuals;

class ShippedWorld : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedWorld, TrueModelPredictsDetectionsToDetectorAccuracy) {
  const Scenario s = loadScenario(kScenarios + "/" + GetParam() + ".yaml");
  MujocoWorld w(s.world);
  ASSERT_TRUE(w.setJoints(w.home())) << "home is in collision";
  // the marker is in view of every camera at home, with most corners found
  const auto at_home = w.observe();
  for (int c = 0; c < 2; ++c)
    EXPECT_GE(std::count_if(at_home.begin(), at_home.end(), [&](const Observation& o) { return o.camera == c; }), 8)
        << "camera " << c << " at home";

  const auto data = babble(w, 25, 5);
  ASSERT_EQ(data.size(), 25u);
  const Residuals t = residuals(w.truth(), data);
  std::printf("[ info ] %s: %d corners, true model mean %.3f median %.3f px, signed u %+.4f v %+.4f px, "
              "outward %+.4f px\n",
              GetParam(), t.count, t.mean, t.median, t.signed_u, t.signed_v, t.outward);
  EXPECT_GE(t.count, 25 * 8);          // babbling keeps the marker mostly in view
  EXPECT_LT(t.mean, 0.3);              // DESIGN: detector noise floor mean ~0.2, median ~0.1
  EXPECT_LT(t.median, 0.2);
  EXPECT_LT(std::abs(t.signed_u), 0.05);  // no half-pixel convention error
  EXPECT_LT(std::abs(t.signed_v), 0.05);
  // the tags are where the texture draws them: a model of the nominal 0.075 m tags, which the
  // 256-texel faces draw 0.31% larger, read +0.106 to +0.112 px outward here (the corners
  // 25-40 px from their tags' centres); as drawn, +0.030 to +0.038 (the rest is grazing views);
  // the radial errors' spread (0.27 px rms) over about 400 corners leaves 0.013 px of chance
  EXPECT_LT(std::abs(t.outward), 0.07);

  // the datasheet model is measurably wrong
  const Residuals nom = residuals(w.nominal(), data);
  EXPECT_GT(nom.mean, 3 * t.mean);
  // and its marker is the designed one: the true model's with the nominal kinematics reads
  // the nominal tags' outward offset again (0.106-0.112 px against 0.030-0.038 as drawn)
  Model designed = w.truth();
  designed.features = w.nominal().features;
  EXPECT_GT(residuals(designed, data).outward, t.outward + 0.05);
}

TEST_P(ShippedWorld, FlangeFollowsTheTrueDhChain) {
  const Scenario s = loadScenario(kScenarios + "/" + GetParam() + ".yaml");
  MujocoWorld w(s.world);
  const Model truth = w.truth();
  Workspace ws(truth);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 10; ++k) {
    Eigen::VectorXd q = w.home();
    for (int i = 0; i < q.size(); ++i) q[i] += 0.8 * u(rng);
    w.setJoints(q);
    forward(truth, w.joints(), ws);
    const Iso3 diff = endEffector(ws).inverse() * w.flangePose();
    EXPECT_LT(diff.translation().norm(), 1e-9);
    EXPECT_LT((diff.rotation() - Mat3::Identity()).norm(), 1e-9);
  }
}

INSTANTIATE_TEST_SUITE_P(Robots, ShippedWorld, ::testing::Values("ur5", "xarm6", "baxter"));

class Ur5World : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { spec_ = new WorldSpec(loadScenario(kScenarios + "/ur5.yaml").world); }
  static void TearDownTestSuite() { delete spec_; }
  static WorldSpec* spec_;
};
WorldSpec* Ur5World::spec_ = nullptr;

TEST_F(Ur5World, CollisionsWithFloorAndSelf) {
  MujocoWorld w(*spec_);
  EXPECT_TRUE(w.setJoints(w.home()));
  EXPECT_TRUE(w.contacts().empty());
  // shoulder turned down: the arm goes through the floor
  Eigen::VectorXd q = w.home();
  q[1] = 0.6;
  EXPECT_FALSE(w.setJoints(q));
  bool floor = false;
  for (const auto& [a, b] : w.contacts()) floor = floor || a == "world" || b == "world";
  EXPECT_TRUE(floor);
  // elbow folded all the way: the wrist hits the base link
  q = w.home();
  q[1] = -2.0;
  q[2] = 3.0;
  EXPECT_FALSE(w.setJoints(q));
  bool self = false;
  for (const auto& [a, b] : w.contacts()) self = self || (a != "world" && b != "world");
  EXPECT_TRUE(self);
  // limits are enforced
  q = w.home();
  q[2] = 10;
  w.setJoints(q);
  EXPECT_DOUBLE_EQ(w.joints()[2], spec_->robot.upper[2]);
  EXPECT_THROW(w.setJoints(Eigen::VectorXd::Zero(5)), std::invalid_argument);
}

TEST_F(Ur5World, ImagesAreTopDown) {
  WorldSpec spec = *spec_;
  spec.cameras.resize(1);
  spec.cameras[0].position = Vec3(2.5, 0, 0.6);
  spec.cameras[0].look_at = Vec3(0, 0, 0.6);  // horizontal: sky above, floor below
  spec.cameras[0].width = 320;
  spec.cameras[0].height = 240;
  MujocoWorld w(spec);
  Image img;
  ASSERT_TRUE(w.image(0, img));
  ASSERT_EQ(img.width, 320);
  ASSERT_EQ(img.height, 240);
  ASSERT_EQ(img.rgb.size(), 320u * 240 * 3);
  auto rowMean = [&](int r) {
    double s = 0;
    for (int i = 0; i < img.width * 3; ++i) s += img.rgb[r * img.width * 3 + i];
    return s / (img.width * 3);
  };
  EXPECT_GT(rowMean(img.height - 1), rowMean(0) + 40);  // the lit floor is at the bottom
  EXPECT_FALSE(w.image(1, img));
}

TEST_F(Ur5World, ChangesAreFollowedByTruth) {
  MujocoWorld w(*spec_);
  const Model before = w.truth();

  // a bumped camera
  w.moveCameraBy(0, Iso3(Eigen::AngleAxisd(0.03, Vec3::UnitY())) * Eigen::Translation3d(0.02, -0.01, 0.0));
  auto data = babble(w, 10, 1);
  EXPECT_LT(residuals(w.truth(), data).mean, 0.35);
  EXPECT_GT(residuals(before, data).mean, 5.0);

  // a camera moved to a new place
  const CameraSpec c1 = w.spec().cameras[1];
  w.moveCamera(1, c1.position + Vec3(0, 0.2, 0.1), c1.look_at);
  EXPECT_NEAR((w.cameraPose(1).translation() - (c1.position + Vec3(0, 0.2, 0.1))).norm(), 0, 1e-12);
  data = babble(w, 10, 2);
  EXPECT_LT(residuals(w.truth(), data).mean, 0.35);

  // an added camera
  CameraSpec extra = c1;
  extra.name = "extra";
  extra.position = c1.position + Vec3(-0.2, 0.4, 0.3);
  ASSERT_EQ(w.addCamera(extra), 2);
  EXPECT_EQ(w.cameras().size(), 3u);
  EXPECT_EQ(w.truth().numCameras(), 3);
  data = babble(w, 10, 3);
  int seen_by_extra = 0;
  for (const auto& [q, obs] : data)
    for (const auto& o : obs) seen_by_extra += o.camera == 2;
  EXPECT_GT(seen_by_extra, 20);
  EXPECT_LT(residuals(w.truth(), data).mean, 0.35);
  EXPECT_THROW(w.addCamera(extra), std::invalid_argument);

  // a different marker: two tags with other ids, bigger
  MarkerSpec mk;
  mk.cube_size = 0.1;
  mk.tag_size = 0.085;
  mk.ids = {20, 21};
  mk.faces = {"up", "front"};
  mk.offset = Vec3(0, 0, 0.06);
  w.setMarker(mk);
  EXPECT_EQ(w.numFeatures(), 8);
  EXPECT_EQ(w.truth().numFeatures(), 8);
  data = babble(w, 10, 4);
  int n = 0;
  for (const auto& [q, obs] : data)
    for (const auto& o : obs) {
      EXPECT_LT(o.feature, 8);
      ++n;
    }
  EXPECT_GT(n, 40);
  EXPECT_LT(residuals(w.truth(), data).mean, 0.35);

  // a longer forearm
  const Model before_link = w.truth();
  Eigen::Vector4d dev = spec_->robot.dh_deviation.row(2).transpose();
  dev[2] -= 0.02;  // a is negative on the UR5: 2 cm longer
  w.setLinkDeviation(2, dev);
  EXPECT_NEAR(w.truth().dh(2, 2), spec_->robot.dh_nominal(2, 2) + dev[2], 1e-15);
  EXPECT_EQ(w.nominal().dh(2, 2), spec_->robot.dh_nominal(2, 2));
  data = babble(w, 10, 5);
  EXPECT_LT(residuals(w.truth(), data).mean, 0.35);
  EXPECT_GT(residuals(before_link, data).mean, 5.0);
  w.setLinkTrueDh(2, spec_->robot.dhTrue().row(2).transpose());
  EXPECT_NEAR(w.truth().dh(2, 2), spec_->robot.dhTrue()(2, 2), 1e-15);

  EXPECT_THROW(w.moveCamera(7, Vec3::Zero(), Vec3::Ones()), std::out_of_range);
  EXPECT_THROW(w.setLinkDeviation(6, dev), std::out_of_range);
}

TEST_F(Ur5World, TwoWorldsInOneProcessRenderTheirOwnScenes) {
  MujocoWorld a(*spec_);
  WorldSpec other = *spec_;
  other.marker.ids = {30, 31, 32};
  MujocoWorld b(other);
  // interleaved use: each world must render with its own GL context and textures
  for (int k = 0; k < 2; ++k) {
    const auto oa = a.observe();
    const auto ob = b.observe();
    EXPECT_GE(oa.size(), 16u);
    EXPECT_EQ(oa.size(), ob.size());  // same scene, only the tag ids differ
    a.setJoints(a.home() + Eigen::VectorXd::Constant(6, 0.02 * (k + 1)));
    b.setJoints(b.home() + Eigen::VectorXd::Constant(6, 0.02 * (k + 1)));
  }
}

TEST(MarkerCorners, SquaresOnTheirFaces) {
  MarkerSpec mk;
  const Eigen::Matrix3Xd F = markerCorners(mk);
  ASSERT_EQ(F.cols(), 12);
  const Vec3 normals[3] = {Vec3::UnitX(), -Vec3::UnitY(), Vec3::UnitZ()};  // front, right, up
  for (int k = 0; k < 3; ++k) {
    for (int c = 0; c < 4; ++c) {
      const Vec3 p = F.col(4 * k + c), q = F.col(4 * k + (c + 1) % 4);
      EXPECT_NEAR((p - q).norm(), mk.tag_size, 1e-12);
      EXPECT_NEAR((p - mk.offset).dot(normals[k]), mk.cube_size / 2, 1e-12);
    }
    // counter-clockwise seen from outside: (c1 - c0) x (c2 - c1) points out of the cube
    const Vec3 n = (F.col(4 * k + 1) - F.col(4 * k)).cross(F.col(4 * k + 2) - F.col(4 * k + 1));
    EXPECT_GT(n.dot(normals[k]), 0);
  }
}

}  // namespace
}  // namespace dvs::sim
