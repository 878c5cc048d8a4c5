// The durable controller (dvs/durable.hpp) with a servo of the core inside (the paper's
// learned-inference), so that it is exercised without the ViSP plugin too (the sanitizer build
// has no plugin): scenarios/durable.yaml shortened to 12 trials, a change every two trials, in
// the model world. Each change must be named within 3 frames with the right module first; the
// full checks (held-out ratios, convergence, the stale baselines) are in tests/visp.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <filesystem>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "dvs/durable.hpp"
#include "dvs/fit.hpp"
#include "dvs/formats.hpp"
#include "dvs/runner.hpp"
#include "dvs/scenario.hpp"
#include "test_paths.hpp"

namespace dvs {
namespace {

struct ShortRun {
  RunResult result;
  Model last;  ///< the last model the durable controller servoed with
};

// scenarios/durable.yaml in 12 trials, with the durable controller around learned-inference;
// `tag_corners` as the runner sets it (true) or not; the changes when the file says, or all
// after `event_step` control steps of their trials (0: before them); `edits` replace text of the
// file (a change's size).
ShortRun runShortDurable(bool tag_corners, int max_excitation_frames = DurableOptions().max_excitation_frames,
                         int event_step = -1, const std::vector<std::pair<std::string, std::string>>& edits = {}) {
  ShortRun out;
  std::ifstream in(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/durable.yaml");
  std::stringstream all;
  all << in.rdbuf();
  std::string text = all.str();
  auto replace = [&](const std::string& a, const std::string& b) {
    const std::size_t at = text.find(a);
    ASSERT_NE(at, std::string::npos) << a;
    text.replace(at, a.size(), b);
  };
  replace("trials: 40", "trials: 12");
  for (const auto& [a, b] : edits) replace(a, b);
  replace("controllers: [durable, learned-jacobian, calibrated-visp, broyden]", "controllers: [durable-inference]");
  const std::string step = event_step > 0 ? ", step: " + std::to_string(event_step) : "";
  for (const auto& [from, to] : {std::pair<int, int>{5, 2}, {12, 4}, {19, 6}, {26, 8}, {33, 10}}) {
    const std::string at = "{trial: " + std::to_string(from);
    const std::size_t begin = text.find(at), end = text.find('}', begin);
    if (begin == std::string::npos || end == std::string::npos) {
      ADD_FAILURE() << "durable.yaml has no event " << at << "...}";
      return out;
    }
    const std::string was = text.substr(begin, end + 1 - begin);  // with the file's step
    replace(was, "{trial: " + std::to_string(to) + (event_step < 0 ? was.substr(at.size(), was.size() - at.size() - 1) : step) + "}");
  }
  // one folder per process and run: ctest runs the tests of this file side by side
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("dvs_durable_core_test_" + std::to_string(::getpid()) + (tag_corners ? "_tags" : "_free"));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "durable_short.yaml") << text;

  RunOptions o;
  addCoreControllers(o.controllers);
  Model* last = &out.last;
  o.controllers.add({"durable-inference", "durable around learned-inference", ControllerModel::Learned,
                     [tag_corners, last, max_excitation_frames](const ControllerContext& c) -> std::unique_ptr<Controller> {
                       DurableOptions d;
                       d.detector.noise_px = c.noise_px;
                       d.learn.seed = c.seed;
                       d.tag_corners = tag_corners && c.tag_corners;
                       if (c.learned_ratio >= 1) d.model_ratio = c.learned_ratio;
                       d.max_excitation_frames = max_excitation_frames;
                       const double gain = c.gain;
                       return makeDurableController(
                           *c.learned,
                           [gain, last](const Model& m) {
                             *last = m;
                             return makeLearnedInferenceController(m, gain);
                           },
                           d);
                     },
                     ""});
  o.views = false;
  out.result = runScenario(loadScenario((dir / "durable_short.yaml").string()), o);
  std::filesystem::remove_all(dir);
  return out;
}

TEST(DurableWithACoreServo, NamesEveryChangeWithTheRightModule) {
  const ShortRun run = runShortDurable(true);
  const VariantResult& v = run.result.variants.at(0);
  EXPECT_EQ(v.durable_controller, "durable-inference");
  ASSERT_EQ(v.changes.size(), 5u);
  for (const ChangeResult& c : v.changes) {
    SCOPED_TRACE(c.description);
    EXPECT_GE(c.detected_after_frames, 1);
    EXPECT_LE(c.detected_after_frames, 3);
    EXPECT_EQ(c.module_first, c.expected_module);
    EXPECT_EQ(c.stopped, DurableStop::None) << toString(c.stopped);
    // the camera's bump (1.9 cm, 1.9 degrees) is the size of change the refit's prior expects
    EXPECT_EQ(c.prior_scale, 1.0);
  }
  // it excites only from a detection to the refit that resumes the task (the frame of the
  // refit included: its state is recorded as the frame began)
  long detected = -1;
  std::size_t next = 0, excited = 0;
  const std::vector<DurableEvent>& events = v.durable_log.events;
  for (const DurableFrame& f : v.durable_log.frames) {
    for (; next < events.size() && events[next].frame < f.frame; ++next) {
      if (events[next].what == DurableAction::Detected) detected = events[next].frame;
      if (events[next].what == DurableAction::Refit) detected = -1;
    }
    if (f.state == DurableState::Excite) {
      ++excited;
      EXPECT_GE(detected, 0) << "frame " << f.frame << " excites with no detection pending";
    }
  }
  EXPECT_GE(excited, 5u * 5);  // a few frames for each of the five changes
  if (::testing::Test::HasFailure())
    for (const DurableEvent& e : v.durable_log.events) std::cerr << e.frame << " " << toString(e.what) << " " << e.detail << "\n";
}

// A refit resumes the task only when its forecast on the poses the task went to is within
// DurableOptions::forecast_margin of the model's own forecast (or its frames reached
// max_excitation_frames); a new camera from its first 5 frames is forecast above that (about
// 1.2x: 5 frames near one pose) and takes more frames first, which the log says. A refit that
// reaches the cap resumes with what it has, and says so.
TEST(DurableWithACoreServo, ResumesWhenTheRefitIsForecastNearTheModelsOwnError) {
  const ShortRun run = runShortDurable(true);
  const VariantResult& v = run.result.variants.at(0);
  const DurableOptions defaults;
  ASSERT_TRUE(v.learned_ok);
  const double learned = v.learn.expected_ratio;
  ASSERT_GE(learned, 1.0);
  double model_ratio = learned;  // the forecast of the model the controller servoed with
  int more_frames = 0, refits = 0;
  for (const DurableEvent& e : v.durable_log.events) {
    SCOPED_TRACE(std::to_string(e.frame) + " " + toString(e.what) + " " + e.detail);
    if (e.what == DurableAction::Detected) continue;
    if (e.what == DurableAction::Escalated && e.detail.rfind("more frames: ", 0) == 0 &&
        e.detail.find("is forecast at") != std::string::npos) {
      ++more_frames;
      if (e.module == DurableModule::NewCamera) {
        EXPECT_NE(e.detail.find("from 5 frames"), std::string::npos);
      }
    }
    if (e.what != DurableAction::Refit) {
      if (e.what == DurableAction::Refined && std::isfinite(e.forecast_ratio)) model_ratio = e.forecast_ratio;
      continue;
    }
    ++refits;
    ASSERT_TRUE(std::isfinite(e.forecast_ratio));
    EXPECT_GE(e.forecast_ratio, 1.0);
    if (e.samples < defaults.max_excitation_frames) {
      EXPECT_LE(e.forecast_ratio, defaults.forecast_margin * std::max(1.0, model_ratio) + 1e-9);
    }
    model_ratio = e.forecast_ratio;
  }
  EXPECT_EQ(refits, 5);
  EXPECT_GE(more_frames, 1) << "the new camera from 5 frames";

  // with a cap of 6 frames, the links' refit (12 excitation frames, forecast about 1.3x)
  // resumes at once, and says how well it knows them
  const ShortRun capped = runShortDurable(true, 6);
  int said = 0;
  for (const DurableEvent& e : capped.result.variants.at(0).durable_log.events)
    if (e.what == DurableAction::Refit && e.detail.find("resumed at the cap of 6 frames with a forecast of") != std::string::npos) {
      ++said;
      EXPECT_GT(e.forecast_ratio, DurableOptions().forecast_margin) << e.detail;
    }
  EXPECT_GE(said, 1);
}

// A camera knocked three times further than durable.yaml's bump (5.6 cm, 5.6 degrees) is refitted
// under the prior's wide size (RefitPrior::wide), which summary.json's `prior_scale` and the
// report then show; the task goes on, every trial after it converging. The bump of the file
// itself keeps the bump's size (NamesEveryChangeWithTheRightModule).
TEST(DurableWithACoreServo, AKnockFarLargerThanABumpIsRefittedUnderTheWidePrior) {
  const ShortRun run = runShortDurable(true, DurableOptions().max_excitation_frames, -1,
                                       {{"translation_mm: [15, -10, 5], rotation_deg: [1.0, -1.5, 0.5]",
                                         "translation_mm: [45, -30, 15], rotation_deg: [3.0, -4.5, 1.5]"}});
  const VariantResult& v = run.result.variants.at(0);
  ASSERT_FALSE(v.changes.empty());
  const ChangeResult& c = v.changes.front();
  EXPECT_LE(c.detected_after_frames, 3);
  EXPECT_EQ(c.module_first, DurableModule::CameraPose);
  EXPECT_EQ(c.prior_scale, RefitPrior().wide);
  EXPECT_EQ(c.stopped, DurableStop::None) << toString(c.stopped);
  EXPECT_EQ(c.converged_after, c.trials_after);
  if (::testing::Test::HasFailure())
    for (const DurableEvent& e : v.durable_log.events) std::cerr << e.frame << " " << toString(e.what) << " " << e.detail << "\n";
}

// The durable controller's first detection at or after frame `from`; null when none.
const DurableEvent* firstDetection(const VariantResult& v, long from) {
  for (const DurableEvent& e : v.durable_log.events)
    if (e.what == DurableAction::Detected && e.frame >= from) return &e;
  return nullptr;
}

// Change c, `step` control steps into its trial, was named within 3 frames with the right
// module first, in trial `named_in`.
void expectNamed(const VariantResult& v, const ChangeResult& c, int step, int named_in) {
  EXPECT_EQ(c.step, step);
  EXPECT_GE(c.detected_after_frames, 1);
  EXPECT_LE(c.detected_after_frames, 3);
  EXPECT_EQ(c.module_first, c.expected_module);
  const DurableEvent* detected = firstDetection(v, c.frame);
  ASSERT_NE(detected, nullptr);
  EXPECT_EQ(detected->trial, named_in);
}

// Changes during a trial (`at: {trial: N, step: 6}`): the trial of every controller is paused
// after 6 control steps, the world changes, and each trial goes on. The durable controller
// names each change within 3 frames of it, in that trial, with the right module first, and the
// trial in which the world changed still converges.
TEST(DurableWithACoreServo, NamesAChangeDuringATrialAndThatTrialConverges) {
  const ShortRun run = runShortDurable(true, DurableOptions().max_excitation_frames, 6);
  const VariantResult& v = run.result.variants.at(0);
  ASSERT_EQ(v.changes.size(), 5u);
  for (const ChangeResult& c : v.changes) {
    SCOPED_TRACE(c.description);
    expectNamed(v, c, 6, c.trial);  // in that very trial
    EXPECT_EQ(std::count_if(v.events.begin(), v.events.end(),
                            [&](const std::string& e) {
                              return e == c.description + " (trial " + std::to_string(c.trial) + ", after step 6)";
                            }),
              1);
    EXPECT_EQ(c.stopped, DurableStop::None) << toString(c.stopped);
    const auto during = std::find_if(v.trials.begin(), v.trials.end(), [&](const TrialResult& t) { return t.trial == c.trial; });
    ASSERT_NE(during, v.trials.end());
    EXPECT_GT(during->steps, 6) << "the trial ended before the change";
    EXPECT_TRUE(during->converged) << toString(during->stop_reason, during->stop_detail) << ", " << during->final_px << " px";
    EXPECT_EQ(c.converged_after, c.trials_after);
  }
  // 140 steps into a trial, every trial has converged: the change is met at the next trial
  const ShortRun late = runShortDurable(true, DurableOptions().max_excitation_frames, 140);
  const VariantResult& lv = late.result.variants.at(0);
  ASSERT_EQ(lv.changes.size(), 5u);
  for (const ChangeResult& c : lv.changes) {
    SCOPED_TRACE(c.description);
    expectNamed(lv, c, 140, c.trial + 1);
  }
}

// The runner's markers are AprilTags (ControllerContext::tag_corners): the swapped marker's three
// new tags are learned online as squares (kTagSquareTolerance of their diagonal), as dvs learn
// keeps a collected dataset's tags. Without it the same frames leave them free points.
TEST(DurableWithACoreServo, LearnsTheNewMarkersTagsAsSquares) {
  auto shapes = [](const Model& m) {
    std::vector<double> out;
    for (int t = 3; t < 6; ++t) {
      Vec3 p[4];
      for (int k = 0; k < 4; ++k) p[k] = m.features.col(4 * t + k);
      out.push_back(detail::squareShape(p).norm());
    }
    return out;
  };
  const ShortRun squares = runShortDurable(true), loose = runShortDurable(false);
  ASSERT_EQ(squares.last.numFeatures(), 24) << "the old marker's 3 tags and the new one's";
  ASSERT_EQ(loose.last.numFeatures(), 24);
  // measured 0.4-0.8e-3 with the squares, 1.5-7.8e-3 without
  const std::vector<double> kept = shapes(squares.last), free = shapes(loose.last);
  for (int t = 0; t < 3; ++t) EXPECT_LT(kept[t], 2 * kTagSquareTolerance) << "new tag " << t;
  EXPECT_GT(*std::max_element(free.begin(), free.end()), 2 * kTagSquareTolerance) << "the check cannot tell";
}

// The module each kind of change calls for, and the names of the stops the controller makes.
TEST(DurableModule, ExpectedForEachKindOfChange) {
  EXPECT_EQ(expectedModule(ChangeKind::camera_moved), DurableModule::CameraPose);
  EXPECT_EQ(expectedModule(ChangeKind::camera_added), DurableModule::NewCamera);
  EXPECT_EQ(expectedModule(ChangeKind::camera_refocused), DurableModule::CameraIntrinsics);
  EXPECT_EQ(expectedModule(ChangeKind::marker_swapped), DurableModule::NewFeatures);
  EXPECT_EQ(expectedModule(ChangeKind::kinematics_changed), DurableModule::Kinematics);
  EXPECT_STREQ(toString(DurableStop::None), "");
  EXPECT_STREQ(toString(DurableStop::UnexplainedChange), "unexplained_change");
  EXPECT_STREQ(toString(DurableStop::MarkerLost), "marker_lost");
  EXPECT_STREQ(toString(DurableStop::ArmStalled), "arm_stalled");
}

// The names summary.json and the report show for what the controller did.
TEST(DurableAction, NamesOfTheLog) {
  EXPECT_STREQ(toString(DurableAction::Detected), "detected");
  EXPECT_STREQ(toString(DurableAction::Refit), "refit");
  EXPECT_STREQ(toString(DurableAction::Escalated), "escalated");
  EXPECT_STREQ(toString(DurableAction::Verified), "verified");
  EXPECT_STREQ(toString(DurableAction::Refined), "refined");
  EXPECT_STREQ(toString(DurableAction::Failed), "failed");
  EXPECT_STREQ(toString(DurableAction::Lost), "lost");
  EXPECT_STREQ(toString(DurableAction::Stalled), "stalled");
  EXPECT_EQ(stopOf(DurableAction::Failed), DurableStop::UnexplainedChange);
  EXPECT_EQ(stopOf(DurableAction::Lost), DurableStop::MarkerLost);
  EXPECT_EQ(stopOf(DurableAction::Stalled), DurableStop::ArmStalled);
  EXPECT_EQ(stopOf(DurableAction::Refit), DurableStop::None);
  EXPECT_STREQ(toString(DurableState::Excite), "excite");
  EXPECT_STREQ(toString(DurableState::Fit), "fit");
  EXPECT_STREQ(toString(std::optional<DurableModule>()), "none");
  EXPECT_STREQ(toString(std::optional<DurableModule>(DurableModule::Kinematics)), "kinematics");
  // the scenarios fit inline (frames counted, the same numbers on any machine); a live loop
  // fits in the background
  EXPECT_FALSE(DurableOptions().background_fits);
  EXPECT_TRUE(liveDurableOptions().background_fits);
}

// A bad option is refused with its name, before any frame.
TEST(DurableOptions, ABadOptionIsRefusedByName) {
  EXPECT_EQ(DurableOptions().validate(), "");
  EXPECT_EQ(liveDurableOptions().validate(), "");
  DurableOptions o;
  o.max_stalled_frames = 0;
  EXPECT_NE(o.validate().find("max_stalled_frames"), std::string::npos) << o.validate();
  o = DurableOptions();
  o.max_lost_frames = 0;
  EXPECT_NE(o.validate().find("max_lost_frames"), std::string::npos) << o.validate();
  o = DurableOptions();
  o.excite_gain = 1.5;
  EXPECT_NE(o.validate().find("excite_gain"), std::string::npos) << o.validate();
}

}  // namespace
}  // namespace dvs
