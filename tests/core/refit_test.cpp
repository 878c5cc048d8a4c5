// Re-learning chosen modules of a learned model (dvs/refit.hpp): a bumped camera from a few
// new samples with everything else kept, and the data and choices it refuses.
#include <gtest/gtest.h>

#include <random>

#include "dvs/evaluate.hpp"
#include "dvs/learn.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

using test::Case;
using test::makeCase;

// Online re-learning of one module: a camera bumped by 1.5 cm and 1.5 degrees after learning
// is recovered from 5 new samples, with everything else left as it was.
TEST(Refit, BumpedCameraIsRecoveredFromFiveSamples) {
  SynthOptions o;
  o.seed = 51;
  const Case c = makeCase(o, 50);
  const Model learned = learn(c.train, LearnOptions());
  Model bumped = c.truth;
  Iso3 bump = Iso3::Identity();  // c'Tc, in the camera's own frame
  bump.linear() = rotationFromVector(Vec3(0, 1.5 * M_PI / 180, 0));
  bump.translation() = Vec3(0.015, 0, 0);
  bumped.cameras[1].extrinsics = isoToPose(bump * poseToIso(bumped.cameras[1].extrinsics));
  std::mt19937_64 rng(52);
  const Eigen::VectorXd home = synthHome(bumped, o);
  const Dataset fresh = synthDataset(bumped, home, o, 5, rng);
  const Dataset test = synthDataset(bumped, home, o, 100, rng);
  const double floor = evaluate(bumped, test).overall.mean;
  // the change is plain to see in the bumped camera's error (the noise floor is ~0.4 px)
  EXPECT_GT(evaluate(learned, test).per_camera[1].mean, 10 * floor);
  RefitModules which;
  which.cameras = {1};
  const Model after = refit(learned, fresh, which, LearnOptions());
  EXPECT_LE(evaluate(after, test).overall.mean / floor, 1.15);
  EXPECT_EQ(after.cameras[0].extrinsics, learned.cameras[0].extrinsics);
  EXPECT_EQ(after.dh, learned.dh);
  EXPECT_EQ(after.features, learned.features);
}

TEST(Refit, RefusesTooLittleDataAndEmptyChoices) {
  SynthOptions o;
  o.seed = 53;
  const Case c = makeCase(o, 30);
  const Model learned = learn(c.train, LearnOptions());
  Dataset one = c.test;
  one.samples.resize(1);
  one.samples[0].obs.resize(3);
  RefitModules which;
  which.kinematics = true;
  try {
    refit(learned, one, which, LearnOptions());
    FAIL() << "refit the kinematics from 3 detections";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("are needed"), std::string::npos) << e.what();
  }
  EXPECT_THROW(refit(learned, c.test, RefitModules{}, LearnOptions()), std::invalid_argument);
}

TEST(Refit, RefusesADatasetWhoseCamerasDoNotMatch) {
  SynthOptions so;
  std::mt19937_64 rng(5);
  const Model truth = synthModel(so, rng);
  Dataset d = synthDataset(truth, synthHome(truth, so), so, 3, rng);
  d.cameras[0].name = "other";
  RefitModules which;
  which.cameras = {0};
  LearnOptions lo;
  try {
    refit(truth, d, which, lo);
    FAIL() << "refit accepted a renamed camera";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'other'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dvs
