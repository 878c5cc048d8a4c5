// Inference in a model (dvs/infer.hpp): pose from image, joints from pose, joints from image,
// on a hand-made UR5 with two cameras. Exact pixels must give the configuration back to
// numerical precision; noisy pixels an error of the size the noise allows.
#include <gtest/gtest.h>

#include <random>

#include "core/test_models.hpp"
#include "dvs/infer.hpp"
#include "dvs/servo.hpp"

namespace dvs {
namespace {

struct InferRig {
  Model m = test::makeModel(test::ur5Dh(), 2, 12, 21);
  Eigen::VectorXd home = (Eigen::VectorXd(6) << 0.1, -1.2, 1.4, -1.6, -1.5, 0.2).finished();
  std::vector<Observation> all;
  InferRig() {
    for (int c = 0; c < 2; ++c)
      for (int j = 0; j < 12; ++j) all.push_back({c, j, 0, 0});
  }
  /// Pixels at q (every camera-feature pair in front of the cameras), with noise of std `px`.
  std::vector<Observation> pixels(const Eigen::VectorXd& q, double px, std::mt19937_64& rng) const {
    std::vector<Observation> o = predictedObservations(m, q, all);
    std::normal_distribution<double> N(0.0, px);
    for (Observation& ob : o) {
      ob.u += N(rng);
      ob.v += N(rng);
    }
    return o;
  }
};

TEST(Infer, JointsFromExactPixelsAreExact) {
  InferRig r;
  std::mt19937_64 rng(1);
  for (int k = 0; k < 5; ++k) {
    const Eigen::VectorXd q = r.home + test::randomJoints(6, 0.3, rng);
    const Eigen::VectorXd q0 = q + test::randomJoints(6, 0.05, rng);
    const InferResult res = jointsFromImage(r.m, r.pixels(q, 0, rng), q0);
    ASSERT_TRUE(res.ok);
    EXPECT_LT((res.q - q).cwiseAbs().maxCoeff(), 1e-7);
    EXPECT_LT(res.mean_px, 1e-6);
    EXPECT_EQ(res.used, 24);
  }
}

// Detections of a camera or feature the model lacks (a camera added to the world, a new
// marker) are left out: the answer is that of the known ones alone.
TEST(Infer, ObservationsTheModelLacksAreLeftOut) {
  InferRig r;
  std::mt19937_64 rng(3);
  const Eigen::VectorXd q = r.home + test::randomJoints(6, 0.3, rng);
  const Eigen::VectorXd q0 = q + test::randomJoints(6, 0.05, rng);
  const std::vector<Observation> known = r.pixels(q, 0.3, rng);
  std::vector<Observation> more = known;
  more.insert(more.begin(), Observation{2, 0, 100.0, 100.0});  // a third camera
  more.push_back(Observation{0, 12, 320.0, 240.0});           // a thirteenth feature
  more.push_back(Observation{-1, 3, 1.0, 1.0});
  const InferResult a = jointsFromImage(r.m, known, q0), b = jointsFromImage(r.m, more, q0);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_EQ(b.used, a.used);
  EXPECT_LT((a.q - b.q).cwiseAbs().maxCoeff(), 1e-12);
  Workspace ws(r.m);
  forward(r.m, q, ws);
  const Vec6 pose = isoToPose(endEffector(ws));
  const InferResult pa = poseFromImage(r.m, known, pose), pb = poseFromImage(r.m, more, pose);
  EXPECT_EQ(pb.used, pa.used);
  EXPECT_LT((pa.q - pb.q).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Infer, JointsFromNoisyPixelsAreWithinTheNoise) {
  InferRig r;
  std::mt19937_64 rng(2);
  const Eigen::VectorXd q = r.home + test::randomJoints(6, 0.3, rng);
  const InferResult res = jointsFromImage(r.m, r.pixels(q, 0.3, rng), q + test::randomJoints(6, 0.05, rng));
  ASSERT_TRUE(res.ok);
  // the residual of a good fit is the noise: 0.3 sqrt(pi/2) = 0.38 px mean, less the 6 fitted dof
  EXPECT_GT(res.mean_px, 0.2);
  EXPECT_LT(res.mean_px, 0.5);
  EXPECT_LT((res.q - q).cwiseAbs().maxCoeff(), 0.01);
}

TEST(Infer, PoseFromImageThenJointsFromPoseGiveTheConfiguration) {
  InferRig r;
  std::mt19937_64 rng(3);
  const Eigen::VectorXd q = r.home + test::randomJoints(6, 0.3, rng);
  Workspace ws(r.m);
  forward(r.m, q, ws);
  const Vec6 wTe = isoToPose(endEffector(ws));
  Vec6 start = wTe;
  start.head<3>() += Vec3(0.02, -0.01, 0.01);
  start.tail<3>() += Vec3(0.03, 0.02, -0.04);
  const InferResult pose = poseFromImage(r.m, r.pixels(q, 0, rng), start);
  ASSERT_TRUE(pose.ok);
  EXPECT_LT((poseToIso(pose.q).matrix() - endEffector(ws).matrix()).cwiseAbs().maxCoeff(), 1e-7);
  const InferResult joints = jointsFromPose(r.m, pose.q, q + test::randomJoints(6, 0.05, rng));
  ASSERT_TRUE(joints.ok);
  EXPECT_LT((joints.q - q).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Infer, TooFewObservationsAreNotOk) {
  InferRig r;
  std::mt19937_64 rng(4);
  std::vector<Observation> two = r.pixels(r.home, 0, rng);
  two.resize(2);  // 4 equations for 6 joints
  EXPECT_FALSE(jointsFromImage(r.m, two, r.home).ok);
}

}  // namespace
}  // namespace dvs
