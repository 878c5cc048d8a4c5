// The servo loop's stop reasons and limits, and the core controllers (broyden,
// learned-inference) converging in a ModelWorld driven by the true model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "dvs/model_world.hpp"
#include "dvs/servo.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"
#include "servo_rig.hpp"

namespace dvs {
namespace {

// the servo bench of tests/servo_rig.hpp with this file's seeds
struct Rig : test::ServoRig {
  explicit Rig(const std::string& robot = "ur5", double noise = 0.1) : ServoRig(robot, noise, 21, 5) {}
};

class ConstantController : public Controller {
 public:
  explicit ConstantController(Eigen::VectorXd v, std::string fail = {}) : v_(std::move(v)), fail_(std::move(fail)) {}
  std::string name() const override { return "constant"; }
  std::string step(const ControlInput&, Eigen::VectorXd& qdot) override {
    qdot = v_;
    return fail_;
  }

 private:
  Eigen::VectorXd v_;
  std::string fail_;
};

/// Delegates to a world but detects nothing after `good` observations.
class BlindingWorld : public World {
 public:
  BlindingWorld(World& w, int good) : w_(w), good_(good) {}
  int dof() const override { return w_.dof(); }
  int numFeatures() const override { return w_.numFeatures(); }
  std::vector<CameraInfo> cameras() const override { return w_.cameras(); }
  JointLimits limits() const override { return w_.limits(); }
  Eigen::VectorXd home() const override { return w_.home(); }
  Eigen::VectorXd joints() const override { return w_.joints(); }
  bool setJoints(const Eigen::VectorXd& q) override { return w_.setJoints(q); }
  std::vector<Observation> observe() override {
    if (count_++ >= good_) return {};
    return w_.observe();
  }

 private:
  World& w_;
  int good_, count_ = 0;
};

TEST(FeatureTable, MeanErrorOverMatchedFeaturesOnly) {
  FeatureTable a, b;
  a.resize(2, 3);
  b.resize(2, 3);
  a.fill({{0, 0, 10, 10}, {0, 1, 0, 0}, {1, 2, 5, 5}});
  b.fill({{0, 0, 13, 14}, {1, 2, 5, 6}, {1, 0, 1, 1}});
  int n = 0;
  EXPECT_NEAR(meanFeatureError(a, b, &n), (5.0 + 1.0) / 2, 1e-12);
  EXPECT_EQ(n, 2);
  b.fill({});
  EXPECT_TRUE(std::isnan(meanFeatureError(a, b, &n)));
  EXPECT_EQ(n, 0);
}

// A target given as joints keeps the features its camera would see there: the pixels between
// the first and last pixel centres of each image.
TEST(Servo, PredictedInImageKeepsThePixelsInsideEachImage) {
  Rig r;
  std::vector<Observation> all;
  for (int c = 0; c < r.truth.numCameras(); ++c)
    for (int f = 0; f < r.truth.numFeatures(); ++f) all.push_back({c, f, 0, 0});
  Model m = r.truth;
  const std::vector<Observation> every = predictedObservations(m, r.home, all);
  // camera 0 cut to the left of its middle prediction: about half of its features fall outside
  std::vector<double> us;
  for (const Observation& o : every)
    if (o.camera == 0) us.push_back(o.u);
  ASSERT_GE(us.size(), 6u);
  std::sort(us.begin(), us.end());
  m.cameras[0].width = static_cast<int>(std::floor(us[us.size() / 2])) + 1;
  const std::vector<Observation> kept = predictedInImage(m, r.home, all);
  std::size_t inside = 0;
  for (const Observation& o : every) inside += insideImage(m.cameras[static_cast<std::size_t>(o.camera)], o.u, o.v);
  EXPECT_EQ(kept.size(), inside);
  EXPECT_LT(kept.size(), every.size());
  for (const Observation& o : kept) EXPECT_TRUE(insideImage(m.cameras[static_cast<std::size_t>(o.camera)], o.u, o.v));
  EXPECT_FALSE(insideImage(m.cameras[0], -0.01, 10));
  EXPECT_TRUE(insideImage(m.cameras[0], m.cameras[0].width - 1, m.cameras[0].height - 1));
  EXPECT_FALSE(insideImage(m.cameras[0], 10, m.cameras[0].height - 0.99));
}

TEST(Servo, VelocityScalingKeepsDirection) {
  Eigen::VectorXd v(3), vmax(3);
  v << 2, -1, 0.5;
  vmax << 1, 1, 1;
  scaleToVelocityLimits(v, vmax);
  EXPECT_NEAR(v[0], 1, 1e-12);
  EXPECT_NEAR(v[1], -0.5, 1e-12);
  EXPECT_NEAR(v[2], 0.25, 1e-12);
}

TEST(Servo, StopReasons) {
  Rig s;
  std::mt19937_64 rng(1);
  Eigen::VectorXd qt;
  std::vector<Observation> target;
  ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.2, 8, rng, qt, target));
  ServoOptions o;
  o.max_steps = 20;
  const int n = s.truth.dof();

  ConstantController nan(Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(runServoTrial(*s.world, nan, s.home, qt, target, o).stop_reason, StopReason::NanCommand);

  ConstantController refuses(Eigen::VectorXd::Zero(n), "no_idea");
  const TrialResult refused = runServoTrial(*s.world, refuses, s.home, qt, target, o);
  EXPECT_EQ(refused.stop_reason, StopReason::Controller);
  EXPECT_EQ(refused.stop_detail, "no_idea");
  EXPECT_EQ(toString(refused.stop_reason, refused.stop_detail), "controller:no_idea");

  ConstantController still(Eigen::VectorXd::Zero(n));
  TrialResult r = runServoTrial(*s.world, still, s.home, qt, target, o);
  EXPECT_EQ(r.stop_reason, StopReason::StepLimit);
  EXPECT_EQ(r.stop_detail, "");
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.error_px.size(), 21u);

  EXPECT_EQ(runServoTrial(*s.world, still, s.home, qt, {}, o).stop_reason, StopReason::TargetNotVisible);

  // No progress for stall_steps steps: stopped early.
  ServoOptions ostall = o;
  ostall.max_steps = 100;
  ostall.stall_steps = 30;
  r = runServoTrial(*s.world, still, s.home, qt, target, ostall);
  EXPECT_EQ(r.stop_reason, StopReason::Stalled);
  EXPECT_EQ(r.steps, 30);

  // Standing at the target converges after settle_steps (noise 0.1 px << tolerance).
  r = runServoTrial(*s.world, still, qt, qt, target, o);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.steps, o.settle_steps - 1);

  // Features lost mid-trial (the camera goes blind after 4 observations): stopped, and said so.
  BlindingWorld blind(*s.world, 4);
  o.max_steps = 100;
  r = runServoTrial(blind, still, s.home, qt, target, o);
  EXPECT_EQ(r.stop_reason, StopReason::FeaturesLost);
  EXPECT_EQ(r.steps, 4);  // observations 0..3 seen, the 5th (after step 4) is empty
  Eigen::VectorXd spin = Eigen::VectorXd::Zero(n);
  spin[0] = 100;
  ConstantController away(spin);
  // The velocity limit (1 rad/s) held at every step: dt = 0.1 -> at most 0.1 rad per step.
  o.record_joints = true;
  o.max_steps = 3;
  r = runServoTrial(*s.world, away, s.home, qt, target, o);
  ASSERT_GE(r.q_path.size(), 2u);
  EXPECT_NEAR(r.q_path[1][0] - r.q_path[0][0], 0.1, 1e-12);
}

// The names trials.csv and summary.json show.
TEST(Servo, StopReasonNames) {
  EXPECT_EQ(toString(StopReason::Converged), "converged");
  EXPECT_EQ(toString(StopReason::StepLimit), "step_limit");
  EXPECT_EQ(toString(StopReason::FeaturesLost), "features_lost");
  EXPECT_EQ(toString(StopReason::TargetNotVisible), "target_not_visible");
  EXPECT_EQ(toString(StopReason::StartNotVisible), "start_not_visible");
  EXPECT_EQ(toString(StopReason::NanCommand), "nan_command");
  EXPECT_EQ(toString(StopReason::Controller, "unexplained_change"), "controller:unexplained_change");
  EXPECT_EQ(toString(StopReason::Stalled), "stalled");
  EXPECT_EQ(toString(StopReason::SettledOffTarget), "settled_off_target");
  EXPECT_EQ(toString(StopReason::UnknownController), "unknown_controller");
  EXPECT_EQ(toString(StopReason::NoLearnedModel), "no_learned_model");
  EXPECT_EQ(toString(StopReason::Error, "bad joints"), "error:bad joints");
}

TEST(Servo, CommandedTargetsAreJudgedAgainstTheTrueTarget) {
  Rig s;
  std::mt19937_64 rng(6);
  Eigen::VectorXd qt;
  std::vector<Observation> target;
  ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.2, 8, rng, qt, target));
  // Standing at the target while commanded pixels 5 px to the right: the controller "settles"
  // (it is where it was told) but the trial is not converged.
  std::vector<Observation> shifted = target;
  for (Observation& o : shifted) o.u += 5;
  ConstantController still(Eigen::VectorXd::Zero(s.truth.dof()));
  ServoOptions o;
  TrialResult r = runServoTrial(*s.world, still, qt, qt, target, o, &target);
  EXPECT_TRUE(r.converged);
  r = runServoTrial(*s.world, still, qt, qt, shifted, o, &target);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.stop_reason, StopReason::SettledOffTarget);
  EXPECT_NEAR(r.final_px, 5.0, 0.5);
  // predictedObservations reproduces the (noise-free) pixels of the true model.
  const auto pred = predictedObservations(s.truth, qt, target);
  ASSERT_EQ(pred.size(), target.size());
  for (std::size_t k = 0; k < pred.size(); ++k) EXPECT_NEAR(pred[k].u, target[k].u, 1.0);
}

TEST(Servo, BroydenConvergesWithTheTrueWorld) {
  Rig s;
  std::mt19937_64 rng(2);
  auto ctl = makeBroydenController(s.truth.dof(), 3.0);
  ServoOptions o;
  o.max_steps = 150;
  int converged = 0;
  const int trials = 6;
  for (int t = 0; t < trials; ++t) {
    Eigen::VectorXd q0, qt;
    std::vector<Observation> start, target;
    ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.15, 12, rng, qt, target));
    ASSERT_TRUE(sampleVisibleConfiguration(*s.world, qt, 0.1, 12, rng, q0, start));
    const TrialResult r = runServoTrial(*s.world, *ctl, q0, qt, target, o);
    converged += r.converged;
    if (r.converged) {
      EXPECT_LT(r.final_px, 1.0);
    }
  }
  EXPECT_GE(converged, trials - 1);
}

TEST(Servo, LearnedInferenceWithTheTrueModelConverges) {
  Rig s;
  std::mt19937_64 rng(4);
  auto ctl = makeLearnedInferenceController(s.truth, 5.0);
  ServoOptions o;
  o.max_steps = 100;
  for (int t = 0; t < 4; ++t) {
    Eigen::VectorXd q0, qt;
    std::vector<Observation> start, target;
    ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.2, 12, rng, qt, target));
    ASSERT_TRUE(sampleVisibleConfiguration(*s.world, s.home, 0.2, 12, rng, q0, start));
    const TrialResult r = runServoTrial(*s.world, *ctl, q0, qt, target, o);
    EXPECT_TRUE(r.converged) << "trial " << t << ": " << toString(r.stop_reason, r.stop_detail) << " final " << r.final_px;
    EXPECT_LT(r.final_px, 1.0);
    // With the true model, the joints end where the target was taken (noise 0.1 px).
    EXPECT_LT((r.q_final - qt).cwiseAbs().maxCoeff(), 0.01);
  }
}

/// A seeded goal (q_target, its detections) and a start near it, drawn in `w`.
struct Goal {
  Eigen::VectorXd q0, qt;
  std::vector<Observation> target;
};
Goal drawGoal(World& w, const Eigen::VectorXd& home) {
  std::mt19937_64 rng(2);
  Goal g;
  std::vector<Observation> start;
  EXPECT_TRUE(sampleVisibleConfiguration(w, home, 0.15, 12, rng, g.qt, g.target));
  EXPECT_TRUE(sampleVisibleConfiguration(w, g.qt, 0.1, 12, rng, g.q0, start));
  return g;
}

// A trial paused and resumed is the same trial: the same steps, errors and joints as one run
// straight through (two worlds of the same seed draw the same pixel noise).
TEST(ServoTrial, PausedAndResumedIsTheSameTrial) {
  Rig pick, a, b;
  const auto [q0, qt, target] = drawGoal(*pick.world, pick.home);
  ServoOptions o;
  o.record_joints = true;
  auto ca = makeBroydenController(a.truth.dof(), 3.0), cb = makeBroydenController(b.truth.dof(), 3.0);
  const TrialResult straight = runServoTrial(*a.world, *ca, q0, qt, target, o);
  ServoTrial t(*b.world, *cb, q0, qt, target, o);
  for (int k : {1, 4, 5, 11}) {
    t.runUntil(k);
    ASSERT_FALSE(t.finished());
    EXPECT_EQ(t.steps(), k);
  }
  t.runUntil(o.max_steps);
  ASSERT_TRUE(t.finished());
  const TrialResult& paused = t.result();
  EXPECT_TRUE(straight.converged);
  EXPECT_EQ(paused.stop_reason, straight.stop_reason);
  EXPECT_EQ(paused.steps, straight.steps);
  EXPECT_EQ(paused.error_px, straight.error_px);
  ASSERT_EQ(paused.q_path.size(), straight.q_path.size());
  EXPECT_EQ(paused.q_final, straight.q_final);
}

// The world changes during a trial: a camera is bumped at step 6. The frame after the change
// is seen in the changed world and measured against the goal's pixels there; Broyden, shown
// the new target image, probes again and reaches it; a controller commanded by a model's
// prediction of the old pixels, and inferring its joints with the model of the old world,
// does not reach the goal.
TEST(ServoTrial, AChangeDuringTheTrialIsMeasuredAgainstTheGoalInTheChangedWorld) {
  Rig s;
  const auto [q0, qt, target] = drawGoal(*s.world, s.home);
  WorldChange bump;
  bump.kind = ChangeKind::camera_moved;
  bump.camera = 0;
  bump.translation_m = Vec3(0.015, -0.01, 0.005);
  bump.rotation_rad = Vec3(0.02, -0.025, 0.01);
  ServoOptions o;
  auto broyden = makeBroydenController(s.truth.dof(), 3.0);
  ServoTrial t(*s.world, *broyden, q0, qt, target, o);
  t.runUntil(6);
  ASSERT_FALSE(t.finished());
  s.world->change(bump);
  s.world->setJoints(qt);
  const std::vector<Observation> goal = s.world->observe();
  // the bump moves the goal's pixels in camera 0 by pixels (2 degrees: tens of pixels)
  FeatureTable old_goal, new_goal;
  old_goal.resize(2, 12);
  new_goal.resize(2, 12);
  old_goal.fill(target);
  new_goal.fill(goal);
  ASSERT_GT(meanFeatureError(old_goal, new_goal), 5.0);
  t.worldChanged(goal);
  ASSERT_EQ(t.result().error_px.size(), 7u);  // the frame of step 6, observed again
  t.runUntil(o.max_steps);
  EXPECT_TRUE(t.result().converged) << toString(t.result().stop_reason, t.result().stop_detail);
  EXPECT_LT(t.result().final_px, o.tolerance_px);
  EXPECT_GT(t.result().steps, 6 + s.truth.dof());  // it probed each joint again

  // Commanded by the true model's pixels of the world before the change, and inferring with it.
  Rig r;
  const std::vector<Observation> old_pixels = predictedObservations(r.truth, qt, target);
  auto inference = makeLearnedInferenceController(r.truth, 5.0);
  ServoTrial c(*r.world, *inference, q0, qt, target, o, &old_pixels);
  c.runUntil(6);
  ASSERT_FALSE(c.finished());
  r.world->change(bump);
  r.world->setJoints(qt);
  c.worldChanged(r.world->observe());
  c.runUntil(o.max_steps);
  EXPECT_FALSE(c.result().converged) << toString(c.result().stop_reason);
  EXPECT_GT(c.result().final_px, 2 * o.tolerance_px);
}

}  // namespace
}  // namespace dvs
