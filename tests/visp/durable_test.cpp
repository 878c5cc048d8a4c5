// The durable controller (dvs/durable.hpp) in the shipped scenarios/durable.yaml, run in the
// model world (the true model plus 0.15 px Gaussian pixel noise, no rendering): five changes
// of the world during one 40-trial task. The bounds are issue 8's targets, as ratios to the
// true model's error on the same held-out samples of the changed world (the noise floor).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>

#include "dvs/durable.hpp"
#include "dvs/runner.hpp"
#include "dvs/scenario.hpp"
#include "dvs_visp/visp_controllers.hpp"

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
  const std::map<std::string, std::string> expected = {{"camera_moved", "camera_pose"},
                                                       {"camera_added", "new_camera"},
                                                       {"camera_refocused", "camera_intrinsics"},
                                                       {"marker_swapped", "new_features"},
                                                       {"kinematics_changed", "kinematics"}};
  for (const ChangeResult& c : v.changes) {
    SCOPED_TRACE(c.description);
    EXPECT_EQ(c.expected_module, expected.at(c.kind));
    EXPECT_GE(c.detected_after_frames, 1);
    EXPECT_LE(c.detected_after_frames, 3);
    // 5 changes: the 90% allows no miss
    EXPECT_EQ(c.module_first, c.expected_module);
    EXPECT_TRUE(c.stopped.empty()) << c.stopped;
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
    EXPECT_LE(c.ratioAfter(), c.kind == "kinematics_changed" ? 1.2 : 1.1) << c.after_px << " px vs floor " << c.floor_px;
    // the unadapted model is pixels off where it can still predict at all
    if (std::isfinite(c.stale_px)) EXPECT_GT(c.stale_px, 10 * c.floor_px);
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

TEST(DurableOptions, RefusesSettingsThatCannotWork) {
  DurableOptions o;
  EXPECT_EQ(o.validate(), "");
  o.simpler_margin = 0.5;
  EXPECT_NE(o.validate(), "");
  o = DurableOptions();
  o.excitation_rad = 0;
  EXPECT_NE(o.validate(), "");
  Model m;
  EXPECT_THROW(makeDurableController(m, ServoFactory(), DurableOptions()), std::invalid_argument);
}

}  // namespace
}  // namespace dvs
