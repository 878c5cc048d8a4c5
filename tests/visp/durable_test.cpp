// The durable controller (dvs/durable.hpp) in the shipped scenarios/durable.yaml, run in the
// model world (the true model plus 0.15 px Gaussian pixel noise, no rendering): five changes
// of the world during one 40-trial task. The bounds are issue 8's targets, as ratios to the
// true model's error on the same held-out samples of the changed world (the noise floor).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>

#include "dvs/durable.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/learn.hpp"
#include "dvs/runner.hpp"
#include "dvs/scenario.hpp"
#include "dvs_visp/visp_controllers.hpp"
#include "test_paths.hpp"

namespace dvs {
namespace {

const std::string kDurable = std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/durable.yaml";

RunResult runDurable() {
  RunOptions o;
  visp::addVispControllers(o.controllers);
  addCoreControllers(o.controllers);
  o.views = false;
  return runScenario(loadScenario(kDurable), o);
}

const RunResult& result() {
  static const RunResult r = runDurable();
  return r;
}

TEST(DurableScenario, NamesEveryChangeWithinThreeFramesAndTheRightModuleFirst) {
  const VariantResult& v = result().variants.at(0);
  ASSERT_EQ(v.durable_controller, "durable");
  ASSERT_EQ(v.changes.size(), 5u);
  const std::map<ChangeKind, DurableModule> expected = {{ChangeKind::camera_moved, DurableModule::CameraPose},
                                                        {ChangeKind::camera_added, DurableModule::NewCamera},
                                                        {ChangeKind::camera_refocused, DurableModule::CameraIntrinsics},
                                                        {ChangeKind::marker_swapped, DurableModule::NewFeatures},
                                                        {ChangeKind::kinematics_changed, DurableModule::Kinematics}};
  for (const ChangeResult& c : v.changes) {
    SCOPED_TRACE(c.description);
    ASSERT_EQ(c.kinds.size(), 1u);
    EXPECT_EQ(c.expected_module, expected.at(c.kinds[0]));
    EXPECT_GE(c.detected_after_frames, 1);
    EXPECT_LE(c.detected_after_frames, 3);
    // 5 changes: the 90% allows no miss
    EXPECT_EQ(c.module_first, c.expected_module);
    EXPECT_EQ(c.stopped, DurableStop::None) << toString(c.stopped);
  }
}

TEST(DurableScenario, ReLearnsEachModuleNearTheFloorAndKeepsServoing) {
  const VariantResult& v = result().variants.at(0);
  ASSERT_TRUE(v.learned_ok);
  for (const ChangeResult& c : v.changes) {
    SCOPED_TRACE(c.description);
    ASSERT_GE(c.heldout, 20);
    ASSERT_TRUE(std::isfinite(c.floor_px) && c.floor_px > 0);
    // the refitted model on held-out samples of the changed world: issue 8's 1.2x (kinematics)
    // and 1.1x (the others, from 5 samples or more; the task gives it more)
    EXPECT_LE(c.ratioAfter(), c.kinds == std::vector<ChangeKind>{ChangeKind::kinematics_changed} ? 1.2 : 1.1) << c.after_px << " px vs floor " << c.floor_px;
    // the durable controller said so itself: its last refit's forecast (on the poses the task
    // went to before the change) is the measured ratio to within half the 1.1x target's
    // excess (measured 1.007-1.043, forecast 1.016-1.029; 30 held-out samples)
    EXPECT_NEAR(c.forecast_ratio, c.ratioAfter(), 0.05);
    // the unadapted model is pixels off where it can still predict at all
    if (std::isfinite(c.stale_px)) {
      EXPECT_GT(c.stale_px, 10 * c.floor_px);
    }
    // at least 95% of the trials after each change converge under 1 px
    ASSERT_GT(c.trials_after, 0);
    EXPECT_GE(c.converged_after, 0.95 * c.trials_after) << c.converged_after << "/" << c.trials_after;
  }
}

TEST(DurableScenario, TheStaleModelsMissTheTargetsAfterTheFirstChange) {
  const VariantResult& v = result().variants.at(0);
  const int first_change = v.changes.at(0).trial;
  std::map<std::string, int> converged_after, trials_after;
  for (const TrialResult& t : v.trials) {
    if (t.trial < first_change) continue;
    ++trials_after[t.controller];
    converged_after[t.controller] += t.converged;
  }
  EXPECT_GE(converged_after["durable"], 0.95 * trials_after["durable"]);
  // a stale calibration and an unadapted learned model: a bumped camera alone moves the
  // targets by pixels, far beyond the 1 px tolerance
  EXPECT_LE(converged_after["learned-jacobian"], 0.2 * trials_after["learned-jacobian"]);
  EXPECT_LE(converged_after["calibrated-visp"], 0.2 * trials_after["calibrated-visp"]);
}

TEST(DurableScenario, IsSeeded) {
  const RunResult again = runDurable();
  const VariantResult &a = result().variants.at(0), &b = again.variants.at(0);
  ASSERT_EQ(a.trials.size(), b.trials.size());
  for (std::size_t i = 0; i < a.trials.size(); ++i) EXPECT_EQ(a.trials[i].final_px, b.trials[i].final_px) << i;
  ASSERT_EQ(a.changes.size(), b.changes.size());
  for (std::size_t i = 0; i < a.changes.size(); ++i) EXPECT_EQ(a.changes[i].after_px, b.changes[i].after_px);
}

/// A model world whose detections a test spoils: 1% false detections (moved 10-30 px), a
/// camera that loses the marker for some frames, or a camera that returns only noise.
class SpoiledWorld final : public World {
 public:
  SpoiledWorld(World& w, std::uint64_t seed) : w_(w), rng_(seed) {}
  int dof() const override { return w_.dof(); }
  int numFeatures() const override { return w_.numFeatures(); }
  std::vector<CameraInfo> cameras() const override { return w_.cameras(); }
  JointLimits limits() const override { return w_.limits(); }
  Eigen::VectorXd home() const override { return w_.home(); }
  Eigen::VectorXd joints() const override { return w_.joints(); }
  bool setJoints(const Eigen::VectorXd& q) override { return w_.setJoints(q); }
  std::vector<Observation> observe() override {
    ++frame;
    std::uniform_real_distribution<double> U(0.0, 1.0);
    std::vector<Observation> out;
    for (Observation o : w_.observe()) {
      if (o.camera == 1 && frame >= lose_from && frame < lose_to) continue;
      if (o.camera == noise_camera) {
        o.u = 640 * U(rng_);
        o.v = 480 * U(rng_);
      } else if (U(rng_) < false_rate) {
        const double r = 10 + 20 * U(rng_), a = 2 * M_PI * U(rng_);
        o.u += r * std::cos(a);
        o.v += r * std::sin(a);
      }
      out.push_back(o);
    }
    return out;
  }
  long frame = 0, lose_from = -1, lose_to = -1;
  int noise_camera = -1;
  double false_rate = 0;

 private:
  World& w_;
  std::mt19937_64 rng_;
};

struct Rig {
  Scenario sc = loadScenario(kDurable);
  SimWorld sw = makeModelSimWorld(sc.world, 21);
  Model learned;
  double noise_px = 0;
  Rig() {
    std::mt19937_64 rng(22);
    BabbleOptions b;
    const Dataset train = collectBabble(*sw.world, b, rng);
    b.samples = 30;
    const Dataset test = collectBabble(*sw.world, b, rng);
    learned = learn(train, LearnOptions());
    noise_px = evaluate(learned, test).overall.mean;
  }
  std::unique_ptr<DurableController> durable() const {
    DurableOptions o;
    o.detector.noise_px = noise_px;
    return makeDurableController(learned, [](const Model& m) { return visp::makeLearnedJacobianController(m, 3.0); }, o);
  }
};

/// Trials to random targets given as joints (the durable's model predicts their pixels) until
/// `frames` frames have passed; returns the trials.
std::vector<TrialResult> servoFor(World& w, Controller& ctl, const Model& model, long frames, std::mt19937_64& rng) {
  ServoOptions so;
  so.settle_steps = 5;
  std::vector<TrialResult> out;
  long seen = 0;
  while (seen < frames) {
    Eigen::VectorXd q0, qt;
    std::vector<Observation> start, target;
    if (!sampleVisibleConfiguration(w, w.home(), 0.25, 8, rng, qt, target) ||
        !sampleVisibleConfiguration(w, w.home(), 0.25, 8, rng, q0, start))
      continue;
    const std::vector<Observation> cmd = predictedObservations(ctl.model() ? *ctl.model() : model, qt, target);
    out.push_back(runServoTrial(w, ctl, q0, qt, target, so, &cmd));
    seen += out.back().steps;  // the frames the controller was given
  }
  return out;
}

// Issue 8: no false alarm in at least 5,000 frames of an unchanged world with detector noise,
// 1% false detections, and a camera losing the marker for a while. The detector's scale is
// the learned model's own held-out error.
TEST(DurableController, NoFalseAlarmInFiveThousandFramesOfAnUnchangedWorld) {
  const Rig rig;
  SpoiledWorld w(*rig.sw.world, 23);
  w.false_rate = 0.01;
  w.lose_from = 1500;
  w.lose_to = 1800;
  auto ctl = rig.durable();
  std::mt19937_64 rng(24);
  const std::vector<TrialResult> trials = servoFor(w, *ctl, rig.learned, 5000, rng);
  EXPECT_GE(ctl->log().frames.size(), 5000u);
  for (const DurableEvent& e : ctl->log().events) ADD_FAILURE() << "frame " << e.frame << ": " << toString(e.what) << " " << e.detail;
  // The watchdog costs the task nothing: the same learned servo without it, in the same spoiled
  // world, converges as often (a false detection of 10-30 px among 24 features lifts the mean
  // error above 1 px for that frame, for both alike).
  SpoiledWorld w2(*rig.sw.world, 23);
  w2.false_rate = 0.01;
  w2.lose_from = 1500;
  w2.lose_to = 1800;
  auto plain = visp::makeLearnedJacobianController(rig.learned, 3.0);
  std::mt19937_64 rng2(24);
  const std::vector<TrialResult> plain_trials = servoFor(w2, *plain, rig.learned, 5000, rng2);
  auto rate = [](const std::vector<TrialResult>& ts) {
    double c = 0;
    for (const TrialResult& t : ts) c += t.converged;
    return c / ts.size();
  };
  EXPECT_GE(rate(trials), rate(plain_trials) - 0.05) << rate(trials) << " vs " << rate(plain_trials);
}

// Bad case: a camera that returns only noise. Nothing explains it; the controller stops the
// trial with a reason instead of servoing on garbage, and never crashes.
TEST(DurableController, StopsWithAReasonWhenACameraReturnsOnlyNoise) {
  const Rig rig;
  SpoiledWorld w(*rig.sw.world, 25);
  w.noise_camera = 1;
  auto ctl = rig.durable();
  std::mt19937_64 rng(26);
  const std::vector<TrialResult> trials = servoFor(w, *ctl, rig.learned, 300, rng);
  ASSERT_FALSE(trials.empty());
  if (std::getenv("DVS_DEBUG"))
    for (const DurableEvent& e : ctl->log().events) std::cerr << e.frame << " " << toString(e.what) << " " << toString(e.module) << " " << e.seconds << " " << e.detail.substr(0, 200) << "\n";
  bool failed = false;
  for (const DurableEvent& e : ctl->log().events) failed = failed || e.what == DurableAction::Failed;
  EXPECT_TRUE(failed);
  EXPECT_EQ(trials.front().stop_reason, StopReason::Controller);
  EXPECT_EQ(trials.front().stop_detail, "unexplained_change");
  // a camera only: its pose and intrinsics are tried, never the arm or the marker
  for (const DurableEvent& e : ctl->log().events)
    EXPECT_TRUE(e.module == DurableModule::CameraPose || e.module == DurableModule::CameraIntrinsics) << toString(e.what) << " " << e.detail;
  // the change stays unexplained: the next trials stop at once, without a new excitation
  for (std::size_t i = 1; i < trials.size(); ++i) {
    EXPECT_EQ(trials[i].stop_reason, StopReason::Controller);
    EXPECT_EQ(trials[i].stop_detail, "unexplained_change");
    EXPECT_LE(trials[i].steps, 4);
  }
}

// Bad cases in a run: two changes at once, and a marker never seen again. The run finishes,
// and each is named with what became of it.
// The bad cases, before a trial (step 0) or 8 control steps into it.
class DurableBadCases : public ::testing::TestWithParam<int> {};

TEST_P(DurableBadCases, NamesTwoChangesAtOnceAndAMarkerNeverSeenAgain) {
  const std::string at3 = GetParam() > 0 ? "{trial: 3, step: " + std::to_string(GetParam()) + "}" : "{trial: 3}";
  const std::string at8 = GetParam() > 0 ? "{trial: 8, step: " + std::to_string(GetParam()) + "}" : "{trial: 8}";
  std::ifstream in(kDurable);
  std::stringstream all;
  all << in.rdbuf();
  std::string text = all.str();
  text = text.substr(0, text.find("events:"));
  text.replace(text.find("trials: 40"), 10, "trials: 14");
  text += "events:\n"
          "  - {at: " + at3 + ", bump_camera: {camera: left, translation_mm: [15, -10, 5], rotation_deg: [1.0, -1.5, 0.5]}}\n"
          "  - {at: " + at3 + ", refocus_camera: {camera: right, focal_pct: 6, principal_px: [5, -4]}}\n"
          "  - {at: " + at8 + ", swap_marker: {ids: [3, 4, 5], offset: [0, 0, 5]}}\n";  // 5 m up: out of every view
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("dvs_durable_bad_" + std::to_string(GetParam()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "durable_bad.yaml") << text;
  RunOptions o;
  visp::addVispControllers(o.controllers);
  addCoreControllers(o.controllers);
  o.views = false;
  const RunResult r = runScenario(loadScenario((dir / "durable_bad.yaml").string()), o);
  const VariantResult& v = r.variants.at(0);
  ASSERT_EQ(v.changes.size(), 2u);
  const ChangeResult &both = v.changes[0], &gone = v.changes[1];
  EXPECT_EQ(both.kinds, (std::vector<ChangeKind>{ChangeKind::camera_moved, ChangeKind::camera_refocused}));
  EXPECT_EQ(toString(both.kinds), "camera_moved+camera_refocused");
  EXPECT_EQ(both.expected_module, DurableModule::Full);
  EXPECT_EQ(both.module_first, DurableModule::Full);  // neither camera module nor the arm explains both cameras
  EXPECT_LE(both.ratioAfter(), 1.2);
  EXPECT_EQ(both.outcome, ChangeOutcome::Adapted);
  EXPECT_EQ(both.outcomeText(), "adapted (full)");
  EXPECT_EQ(gone.kinds, std::vector<ChangeKind>{ChangeKind::marker_swapped});
  EXPECT_FALSE(gone.module_first.has_value());
  EXPECT_EQ(gone.detected_after_frames, -1);
  EXPECT_EQ(gone.converged_after, 0);
  EXPECT_NE(gone.outcomeText().find("not detected"), std::string::npos) << gone.outcomeText();
  // the marker gone during trial 8 ends that trial at once: too few features to servo on
  EXPECT_NE(gone.outcomeText().find(GetParam() > 0 ? "features_lost x1, target_not_visible x5" : "target_not_visible x6"),
            std::string::npos)
      << gone.outcomeText();
  std::filesystem::remove_all(dir);
}
INSTANTIATE_TEST_SUITE_P(BeforeOrDuringATrial, DurableBadCases, ::testing::Values(0, 8));

TEST(DurableOptions, RefusesSettingsThatCannotWork) {
  DurableOptions o;
  EXPECT_EQ(o.validate(), "");
  o.simpler_margin = 0.5;
  EXPECT_NE(o.validate(), "");
  o = DurableOptions();
  o.excitation_rad = 0;
  EXPECT_NE(o.validate(), "");
  o = DurableOptions();
  o.forecast_margin = 1;  // no refit's forecast is ever within it
  EXPECT_NE(o.validate(), "");
  o = DurableOptions();
  o.max_excitation_frames = o.max_frames_kept + 1;  // frames it would not keep
  EXPECT_NE(o.validate(), "");
  o = DurableOptions();
  o.undecided_margin = 1.1;  // past the margin a richer module needs to be chosen
  EXPECT_NE(o.validate(), "");
  o.undecided_margin = 0.99;
  EXPECT_NE(o.validate(), "");
  o = DurableOptions();
  o.model_ratio = 0.9;  // below the noise floor
  EXPECT_NE(o.validate(), "");
  Model m;
  EXPECT_THROW(makeDurableController(m, ServoFactory(), DurableOptions()), std::invalid_argument);
}

}  // namespace
}  // namespace dvs
