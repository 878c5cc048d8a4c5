// The experiment runner as a library function (dvs/runner.hpp) and its parts: the babble
// collector, runScenario on a small model-world scenario.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "dvs/controllers.hpp"
#include "dvs/formats.hpp"
#include "dvs/runner.hpp"
#include "dvs/scenario.hpp"

namespace dvs {
namespace {

namespace fs = std::filesystem;

/// A scenario file in a fresh folder (robots resolve through dataDir(): the shipped tables).
std::string writeScenario(const std::string& name, const std::string& servo_controllers,
                          const std::string& collect = "{samples: 30, babble_rad: 0.3}") {
  const fs::path dir = fs::temp_directory_path() / ("dvs_runner_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path p = dir / (name + ".yaml");
  std::ofstream(p) << "name: " << name << "\nseed: 5\nworld:\n  robot: ur5\n"
                   << "  marker: {cube_size: 0.07, tag_size: 0.058, ids: [0, 1, 2], faces: [front, right, up]}\n"
                   << "  cameras:\n"
                   << "    - {name: left, position: [1.496, -0.634, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30}\n"
                   << "    - {name: right, position: [1.524, 0.160, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30}\n"
                   << "collect: " << collect << "\nlearn: {test_samples: 20}\n"
                   << "servo:\n  trials: 3\n  controllers: " << servo_controllers << "\n"
                   << "  settle_steps: 3\n  max_steps: 120\n  targets: {sigma_rad: 0.2, min_visible: 8}\n";
  return p.string();
}

RunOptions coreOptions() {
  RunOptions o;
  addCoreControllers(o.controllers);
  o.views = false;
  return o;
}

TEST(CollectBabble, KeepsSamplesWhereHalfTheFeaturesAreSeenAndIsSeeded) {
  const Scenario sc = loadScenario(writeScenario("babble", "[broyden]"));
  SimWorld a = makeModelSimWorld(sc.world, 1), b = makeModelSimWorld(sc.world, 1);
  BabbleOptions o;
  o.samples = 15;
  std::mt19937_64 ra(9), rb(9);
  BabbleStats st;
  int calls = 0;
  const Dataset da = collectBabble(*a.world, o, ra, &st, [&](Sample&, int k, const BabbleStats&) { EXPECT_EQ(k, calls++); });
  const Dataset db = collectBabble(*b.world, o, rb);
  ASSERT_EQ(da.samples.size(), 15u);
  EXPECT_EQ(calls, 15);
  EXPECT_GE(st.attempts, 15);
  ASSERT_EQ(db.samples.size(), 15u);
  const JointLimits lim = a.world->limits();
  for (std::size_t k = 0; k < da.samples.size(); ++k) {
    EXPECT_EQ(da.samples[k].q, db.samples[k].q);  // same seed, same draws
    std::set<int> seen;
    for (const Observation& ob : da.samples[k].obs) seen.insert(ob.feature);
    EXPECT_GE(2 * static_cast<int>(seen.size()), da.features);
    EXPECT_TRUE((da.samples[k].q.array() >= lim.lower.array()).all() && (da.samples[k].q.array() <= lim.upper.array()).all());
  }
}

TEST(RunScenario, LearnsAndServosInTheModelWorldTheSameWayTwice) {
  const Scenario sc = loadScenario(writeScenario("small", "[learned-inference, broyden]"));
  RunOptions o = coreOptions();
  int trial_reports = 0;
  o.progress = [&](const RunProgress& p) { trial_reports += p.phase == RunProgress::Phase::Trial; };
  const RunResult r = runScenario(sc, o);
  ASSERT_EQ(r.variants.size(), 1u);
  const VariantResult& v = r.variants[0];
  EXPECT_EQ(r.backend, "model");
  ASSERT_TRUE(v.learned_ok) << v.learn_error;
  EXPECT_EQ(v.samples, 30);
  EXPECT_EQ(v.test_samples, 20);
  // noise 0.15 px per axis: the true model's mean error is 0.15 sqrt(pi/2) = 0.19 px
  // (the learner's accuracy is learn_test's business: here, a model that explains new samples)
  EXPECT_LT(v.test_mean_px, 2.0 * 0.15 * std::sqrt(M_PI / 2));
  ASSERT_EQ(v.stats.size(), 2u);
  EXPECT_EQ(v.trials.size(), 6u);
  EXPECT_EQ(trial_reports, 6);
  EXPECT_EQ(v.stats[0].name, "learned-inference");
  EXPECT_EQ(v.stats[0].converged, 3) << "learned-inference should reach every target";
  const RunResult again = runScenario(sc, coreOptions());
  ASSERT_EQ(again.variants[0].trials.size(), v.trials.size());
  for (std::size_t k = 0; k < v.trials.size(); ++k) EXPECT_EQ(again.variants[0].trials[k].error_px, v.trials[k].error_px);
}

// A variant's own marker gives its samples their squares: a two-tag marker where the
// scenario's has three (its squares named features the two tags do not have, and learning failed
// inside the fit), and a four-tag one.
TEST(RunScenario, AVariantsMarkerGivesItsSamplesTheirSquares) {
  const std::string path = writeScenario("variant_markers", "[learned-inference]");
  std::ofstream(path, std::ios::app)
      << "variants:\n"
      << "  - {name: two, world: {marker: {cube_size: 0.07, tag_size: 0.058, ids: [0, 1], faces: [front, up]}}}\n"
      << "  - {name: four, world: {marker: {cube_size: 0.07, tag_size: 0.058, ids: [0, 1, 2, 3], "
         "faces: [front, right, up, left]}}}\n";
  const RunResult r = runScenario(loadScenario(path), coreOptions());
  ASSERT_EQ(r.variants.size(), 2u);
  for (const VariantResult& v : r.variants) {
    ASSERT_TRUE(v.learned_ok) << v.name << ": " << v.learn_error;
    EXPECT_LT(v.test_mean_px, 2.0 * 0.15 * std::sqrt(M_PI / 2)) << v.name;  // as in the test above
  }
}

// collect.up_to: learn from collect.samples, then collect what the forecast asks for (1.05x the
// noise floor), up to up_to in all. From 15 samples of this world the forecast is 1.091x and
// asks for 22, from those 1.054x and 23, and from 23 1.048x: a model learned from the samples
// asked for is forecast at 1.05x (to 0.012, as Learn.SaysHowManySamplesWouldReachTheFloor
// measures it). A limit below what is asked is kept.
TEST(RunScenario, CollectsTheSamplesTheForecastAsksForUpToTheLimit) {
  {
    const Scenario sc = loadScenario(writeScenario("upto", "[broyden]", "{samples: 15, up_to: 120}"));
    const RunResult r = runScenario(sc, coreOptions());
    const VariantResult& v = r.variants.at(0);
    ASSERT_TRUE(v.learned_ok) << v.learn_error;
    ASSERT_GE(v.collect_rounds.size(), 2u);
    EXPECT_EQ(v.collect_rounds[0].samples, 15);
    EXPECT_GT(v.collect_rounds[0].expected_ratio, 1.05);
    EXPECT_GT(v.samples, 15);
    EXPECT_LE(v.samples, 120);
    EXPECT_EQ(v.collect_rounds.back().samples, v.samples);
    EXPECT_EQ(v.samples, v.collect_rounds[v.collect_rounds.size() - 2].samples_for_105);
    EXPECT_LT(v.learn.expected_ratio, 1.05 + 0.012);
    EXPECT_EQ(v.learn.expected_ratio, v.collect_rounds.back().expected_ratio);
  }
  {
    const Scenario sc = loadScenario(writeScenario("upto_cap", "[broyden]", "{samples: 15, up_to: 17}"));
    const VariantResult v = runScenario(sc, coreOptions()).variants.at(0);
    ASSERT_TRUE(v.learned_ok) << v.learn_error;
    EXPECT_EQ(v.samples, 17);
    EXPECT_EQ(v.collect_rounds.size(), 2u);
  }
  try {
    loadScenario(writeScenario("upto_bad", "[broyden]", "{samples: 30, up_to: 20}"));
    ADD_FAILURE() << "up_to below samples was accepted";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("collect.up_to"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("upto_bad.yaml:"), std::string::npos) << e.what();
  }
}

// Stop reasons are counted by reason and detail: two reasons of the controller's own are two counts.
TEST(SummarizeTrials, CountsStopReasonsWithTheirDetail) {
  std::vector<TrialResult> ts(5);
  for (TrialResult& t : ts) t.controller = "durable";
  ts[0].stop_reason = StopReason::Converged;
  ts[0].converged = true;
  ts[1].stop_reason = ts[2].stop_reason = ts[3].stop_reason = StopReason::Controller;
  ts[1].stop_detail = ts[2].stop_detail = "unexplained_change";
  ts[3].stop_detail = "marker_lost";
  ts[4].controller = "broyden";
  const ControllerStats s = summarizeTrials("durable", ts);
  EXPECT_EQ(s.trials, 4);
  EXPECT_EQ(s.converged, 1);
  const std::map<std::pair<StopReason, std::string>, int> expected{{{StopReason::Converged, ""}, 1},
                                                                  {{StopReason::Controller, "unexplained_change"}, 2},
                                                                  {{StopReason::Controller, "marker_lost"}, 1}};
  EXPECT_EQ(s.reasons, expected);
}

// The kind of change each event makes, and the change kinds as summary.json names them.
TEST(ChangeKindOf, EveryEventAndTheirNamesJoined) {
  EXPECT_EQ(changeKindOf(EventKind::BumpCamera), ChangeKind::camera_moved);
  EXPECT_EQ(changeKindOf(EventKind::AddCamera), ChangeKind::camera_added);
  EXPECT_EQ(changeKindOf(EventKind::RefocusCamera), ChangeKind::camera_refocused);
  EXPECT_EQ(changeKindOf(EventKind::SwapMarker), ChangeKind::marker_swapped);
  EXPECT_EQ(changeKindOf(EventKind::ChangeKinematics), ChangeKind::kinematics_changed);
  EXPECT_EQ(toString(std::vector<ChangeKind>{ChangeKind::camera_moved}), "camera_moved");
  EXPECT_EQ(toString(std::vector<ChangeKind>{ChangeKind::camera_moved, ChangeKind::camera_refocused}),
            "camera_moved+camera_refocused");
}

TEST(RunScenario, RefusesAControllerThatIsNotRegisteredNamingTheLine) {
  const Scenario sc = loadScenario(writeScenario("unknown", "[broyden, warp-drive]"));
  try {
    runScenario(sc, coreOptions());
    FAIL() << "no throw";
  } catch (const FormatError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unknown.yaml:"), std::string::npos) << m;
    EXPECT_NE(m.find("warp-drive"), std::string::npos) << m;
  }
}

// Without servo.controllers the default list runs; a controller of it that this dvs was built
// without (as the sanitizer build has no ViSP) is refused before anything runs, and says so.
TEST(RunScenario, RefusesADefaultControllerThatWasNotBuilt) {
  const std::string path = writeScenario("defaults", "[broyden]");
  std::string text;
  {
    std::ifstream in(path);
    std::stringstream b;
    b << in.rdbuf();
    text = b.str();
  }
  const std::string line = "  controllers: [broyden]\n";
  ASSERT_NE(text.find(line), std::string::npos);
  text.erase(text.find(line), line.size());
  std::ofstream(path) << text;
  RunOptions o = coreOptions();
  addUnavailableControllers(o.controllers, {"learned-jacobian", "calibrated-visp"}, "needs the ViSP plugin",
                            ControllerModel::Learned);
  int phases = 0;
  o.progress = [&](const RunProgress&) { ++phases; };
  try {
    runScenario(loadScenario(path), o);
    ADD_FAILURE() << "the default list ran without its controllers";
  } catch (const FormatError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("defaults.yaml: controller 'learned-jacobian' of the default servo.controllers"), std::string::npos)
        << m;
    EXPECT_NE(m.find("needs the ViSP plugin"), std::string::npos) << m;
  }
  EXPECT_EQ(phases, 0) << "something ran before the refusal";
}

TEST(ModelFromWorldSpec, NominalAndTrueDifferOnlyInTheDhTable) {
  const Scenario sc = loadScenario(writeScenario("spec", "[broyden]"));
  const Model t = modelFromWorldSpec(sc.world, ModelSource::True), n = modelFromWorldSpec(sc.world, ModelSource::Nominal);
  EXPECT_EQ(t.numCameras(), 2);
  EXPECT_EQ(t.numFeatures(), 12);
  EXPECT_GT((t.dh - n.dh).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(t.features, n.features);
  EXPECT_EQ(t.cameras[1].extrinsics, n.cameras[1].extrinsics);
}

}  // namespace
}  // namespace dvs
