// The ViSP controllers: what vpServo uses (-L cVf fJe) equals the learned model's own pixel
// Jacobian; both controllers converge in a ModelWorld; 6 and 7 joints.
#include <gtest/gtest.h>

#include <cmath>

#include "dvs/model_world.hpp"
#include "dvs/servo.hpp"
#include "dvs/synth.hpp"
#include "servo_rig.hpp"
#include "dvs_visp/visp_controllers.hpp"

namespace dvs {
namespace {

// the servo bench of tests/servo_rig.hpp with this file's seeds
struct VispRig : test::ServoRig {
  explicit VispRig(const std::string& robot, double noise = 0.1, std::uint64_t seed = 31) : ServoRig(robot, noise, seed, 9) {}
};

Eigen::MatrixXd modelPixelJacobian(const Model& m, const Eigen::VectorXd& q) {
  Workspace ws(m);
  forward(m, q, ws);
  const int M = m.numFeatures();
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(2 * m.numCameras() * M, m.dof());
  Eigen::Matrix<double, 2, Eigen::Dynamic> dq(2, m.dof());
  for (int c = 0; c < m.numCameras(); ++c)
    for (int j = 0; j < M; ++j) {
      Vec2 uv;
      EXPECT_TRUE(projectWithJointJacobian(m, ws, c, j, uv, dq));
      J.middleRows(2 * (c * M + j), 2) = dq;
    }
  return J;
}

Eigen::MatrixXd finiteDifferencePixelJacobian(const Model& m, const Eigen::VectorXd& q) {
  Workspace ws(m);
  const int M = m.numFeatures();
  Eigen::MatrixXd J(2 * m.numCameras() * M, m.dof());
  const double h = 1e-6;
  for (int k = 0; k < m.dof(); ++k) {
    Eigen::VectorXd qp = q, qm = q;
    qp[k] += h;
    qm[k] -= h;
    for (int c = 0; c < m.numCameras(); ++c)
      for (int j = 0; j < M; ++j) {
        Vec2 a, b;
        forward(m, qp, ws);
        project(m, ws, c, j, a);
        forward(m, qm, ws);
        project(m, ws, c, j, b);
        J.block(2 * (c * M + j), k, 2, 1) = (a - b) / (2 * h);
      }
  }
  return J;
}

class VispJacobian : public ::testing::TestWithParam<std::string> {};

TEST_P(VispJacobian, TaskJacobianEqualsTheModelsPixelJacobian) {
  VispRig s(GetParam());
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0.0, 0.2);
  for (int rep = 0; rep < 3; ++rep) {
    Eigen::VectorXd q = s.home;
    for (int i = 0; i < q.size(); ++i) q[i] += N(rng);
    const Eigen::MatrixXd Jv = visp::learnedTaskJacobianFromVisp(s.truth, q);
    const Eigen::MatrixXd Jm = modelPixelJacobian(s.truth, q);
    const Eigen::MatrixXd Jfd = finiteDifferencePixelJacobian(s.truth, q);
    ASSERT_EQ(Jv.rows(), Jm.rows());
    ASSERT_EQ(Jv.cols(), Jm.cols());
    EXPECT_LT((Jv - Jm).norm() / Jm.norm(), 1e-9) << GetParam();
    EXPECT_LT((Jv - Jfd).norm() / Jm.norm(), 1e-6) << GetParam();
    // A wrong sign (the classic eye-to-hand mistake) would be caught.
    EXPECT_GT((-Jv - Jm).norm() / Jm.norm(), 1.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Robots, VispJacobian, ::testing::Values("ur5", "xarm6", "baxter"));

struct Outcome {
  int converged = 0, trials = 0;
  double worst_final = 0;
};

Outcome servoTrials(VispRig& s, Controller& ctl, int trials, std::uint64_t seed, ServoOptions o = {}) {
  std::mt19937_64 rng(seed);
  Outcome out;
  for (int t = 0; t < trials; ++t) {
    Eigen::VectorXd q0, qt;
    std::vector<Observation> start, target;
    EXPECT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.25, 12, rng, qt, target));
    EXPECT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.25, 12, rng, q0, start));
    const TrialResult r = runServoTrial(*s.world, ctl, q0, qt, target, o);
    ++out.trials;
    out.converged += r.converged;
    if (std::isfinite(r.final_px)) out.worst_final = std::max(out.worst_final, r.final_px);
  }
  return out;
}

class VispServo : public ::testing::TestWithParam<std::string> {};

TEST_P(VispServo, LearnedJacobianWithTheTrueModelConverges) {
  VispRig s(GetParam());
  auto ctl = visp::makeLearnedJacobianController(s.truth, 3.0);
  const Outcome r = servoTrials(s, *ctl, 6, 7);
  EXPECT_EQ(r.converged, r.trials) << GetParam();
  EXPECT_LT(r.worst_final, 1.0);
}

TEST_P(VispServo, CalibratedVispWithExactCalibrationConverges) {
  VispRig s(GetParam());
  auto ctl = visp::makeCalibratedVispController(s.truth, 3.0);
  const Outcome r = servoTrials(s, *ctl, 6, 7);
  EXPECT_EQ(r.converged, r.trials) << GetParam();
  EXPECT_LT(r.worst_final, 1.0);
}

INSTANTIATE_TEST_SUITE_P(Robots, VispServo, ::testing::Values("ur5", "baxter"));

TEST(VispServo, OneStepReducesTheErrorInTheRightDirection) {
  VispRig s("ur5", 0.0);
  auto ctl = visp::makeLearnedJacobianController(s.truth, 3.0);
  std::mt19937_64 rng(12);
  Eigen::VectorXd q0, qt;
  std::vector<Observation> start, target;
  ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.05, 12, rng, qt, target));
  ASSERT_TRUE(sampleVisibleConfiguration(*s.world, qt, 0.02, 12, rng, q0, start));
  ServoOptions o;
  o.max_steps = 1;
  o.dt = 0.1;
  const TrialResult r = runServoTrial(*s.world, *ctl, q0, qt, target, o);
  ASSERT_EQ(r.error_px.size(), 2u);
  // Near the target the law is linear: e1 = (1 - lambda dt) e0 = 0.7 e0 (within 5%).
  EXPECT_NEAR(r.error_px[1] / r.error_px[0], 0.7, 0.035);
}

TEST(VispServo, StaleCalibrationMissesJointTargetsTheLearnedModelReaches) {
  // Calibrated on the original camera pose; camera 0 is then bumped by 15 mm / 1.5 deg. The
  // target is a configuration; each controller predicts its pixels with its own model.
  VispRig s("ur5");
  const Model calibrated = s.truth;
  Model bumped = s.truth;
  bumped.cameras[0].extrinsics =
      bumpedExtrinsics(bumped.cameras[0].extrinsics, Vec3(0.012, -0.009, 0), Vec3(0.9, 1.2, 0) * M_PI / 180);
  s.world->setTruth(bumped);
  auto stale = visp::makeCalibratedVispController(calibrated, 3.0);
  auto fresh = visp::makeLearnedJacobianController(bumped, 3.0);  // stands for the model re-learned after the bump
  std::mt19937_64 rng(8);
  for (int t = 0; t < 3; ++t) {
    Eigen::VectorXd q0, qt;
    std::vector<Observation> start, target;
    ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.25, 12, rng, qt, target));
    ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.25, 12, rng, q0, start));
    const std::vector<Observation> cmd_stale = predictedObservations(calibrated, qt, target);
    const std::vector<Observation> cmd_fresh = predictedObservations(bumped, qt, target);
    const TrialResult a = runServoTrial(*s.world, *stale, q0, qt, target, {}, &cmd_stale);
    const TrialResult b = runServoTrial(*s.world, *fresh, q0, qt, target, {}, &cmd_fresh);
    EXPECT_FALSE(a.converged);
    EXPECT_GT(a.final_px, 3.0) << "the stale calibration should leave it several pixels off";
    EXPECT_TRUE(b.converged) << toString(b.stop_reason, b.stop_detail);
    EXPECT_LT(b.final_px, 1.0);
    // With pixel targets the same stale controller converges: IBVS closes the loop on the image.
    const TrialResult c = runServoTrial(*s.world, *stale, q0, qt, target, {});
    EXPECT_TRUE(c.converged) << toString(c.stop_reason, c.stop_detail);
  }
}

TEST(VispBench, ControlStepIsMeasurable) {
  const double s = visp::benchControlStepSeconds(50);
  EXPECT_GT(s, 0);
  EXPECT_TRUE(std::isfinite(s));
}

}  // namespace
}  // namespace dvs
