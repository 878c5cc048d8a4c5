// The learner: each stage, the ablations, the accuracy targets of issue 2 relative to the
// noise floor, robustness and bad input (each initialisation step: init_test.cpp).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <tuple>

#include <random>
#include <utility>

#include "dvs/adapt.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/fit.hpp"
#include "dvs/init.hpp"
#include "dvs/formats.hpp"
#include "dvs/learn.hpp"
#include "dvs/refit.hpp"
#include "dvs/robot.hpp"
#include "dvs/synth.hpp"
#include "synth_case.hpp"
#include "test_paths.hpp"

namespace dvs {
namespace {

using test::Case;
using test::makeCase;
using test::ratioToFloor;

LearnOptions quiet() {
  LearnOptions o;
  return o;
}

/// The mean of x and its standard error (the sample standard deviation over sqrt(size)).
std::pair<double, double> meanAndStandardError(const std::vector<double>& x) {
  const double n = static_cast<double>(x.size());
  double mean = 0, var = 0;
  for (double v : x) mean += v / n;
  for (double v : x) var += (v - mean) * (v - mean) / (n - 1);
  return {mean, std::sqrt(var / n)};
}

// The accuracy targets of issue 2 on cases spanning its range (a few per ctest run; the
// full sweep is measured by hand, see the closing notes).
struct AccuracyCase {
  const char* robot;
  int cameras, features;
  double noise, focal, outliers;
  int samples;
  double max_ratio;
  std::uint64_t seed;
};

void PrintTo(const AccuracyCase& a, std::ostream* os) {
  *os << a.robot << " " << a.cameras << " cam " << a.features << " features noise " << a.noise << " px, "
      << a.samples << " samples, seed " << a.seed;
}

class Accuracy : public ::testing::TestWithParam<AccuracyCase> {};

TEST_P(Accuracy, LearnedModelIsNearTheNoiseFloor) {
  const AccuracyCase& a = GetParam();
  SynthOptions o;
  o.robot = a.robot;
  o.cameras = a.cameras;
  o.features = a.features;
  o.noise_px = a.noise;
  o.focal_scale = a.focal;
  o.outlier_rate = a.outliers;
  o.seed = a.seed;
  const Case c = makeCase(o, a.samples);
  LearnSummary s;
  const Model m = learn(c.train, quiet(), &s);
  const double r = ratioToFloor(m, c);
  EXPECT_LE(r, a.max_ratio) << a.robot << " cams " << a.cameras << " features " << a.features << " noise "
                            << a.noise << " focal " << a.focal << " samples " << a.samples;
  if (a.outliers > 0) {
    // the wrong detections were found: rejected count within a factor of the injected count
    const double injected = a.outliers * c.train.numObservations();
    EXPECT_GT(s.rejected, 0.5 * injected);
    EXPECT_LT(s.rejected, 2.0 * injected + 5);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Issue2, Accuracy,
    ::testing::Values(AccuracyCase{"ur5", 2, 12, 0.3, 1.5, 0.0, 50, 1.10, 11},
                      AccuracyCase{"xarm6", 2, 12, 0.3, 0.8, 0.0, 50, 1.10, 14},
                      AccuracyCase{"baxter", 3, 11, 0.3, 2.0, 0.0, 50, 1.10, 15},
                      AccuracyCase{"random7", 1, 12, 0.3, 1.2, 0.0, 50, 1.10, 17},
                      AccuracyCase{"random", 2, 6, 1.0, 3.0, 0.0, 50, 1.10, 16},
                      AccuracyCase{"ur5", 2, 12, 0.3, 1.5, 0.0, 20, 1.25, 19},
                      AccuracyCase{"ur5", 2, 12, 0.5, 1.5, 0.03, 50, 1.15, 20}));

// Features in one plane cannot be factorised (no 3D structure); the perspective planar start
// (grid over the plane's normal and the focal length) takes over.
TEST(Learn, PlanarFeaturesAreLearnedThroughThePlanarStart) {
  SynthOptions o;
  o.robot = "xarm6";
  o.cameras = 1;
  o.features = 9;
  o.planar = true;
  o.seed = 82;
  const Case c = makeCase(o, 50);
  init::Factorization f[2];
  std::string why;
  EXPECT_FALSE(init::factorizeCamera(c.train, 0, f, &why));
  EXPECT_NE(why.find("planar"), std::string::npos) << why;
  EXPECT_LE(ratioToFloor(learn(c.train, quiet()), c), 1.10);
}

// ---- issue 7: the noise floor on every serial arm and marker, and no silent poor model

// A random 6-DoF arm with axes 2, 3 and 4 parallel (as on UR arms) and a spherical wrist
// (axes 4, 5, 6 through one point), its cameras aimed anew at the features' motion.
Case parallelWristCase(SynthOptions o, int train_samples) {
  o.robot = "random";
  std::mt19937_64 rng(o.seed);
  Case c;
  c.truth = synthModel(o, rng);
  Eigen::Matrix<double, Eigen::Dynamic, 4>& dh = c.truth.dh;
  dh(1, 3) = 0;                       // axis 2 parallel to axis 3
  dh(2, 3) = 0;                       // and to axis 4
  dh(1, 2) = 0.35, dh(2, 2) = 0.3;    // two long parallel links
  dh(3, 2) = 0, dh(4, 2) = 0;         // wrist: no offsets along the common normals
  dh(4, 1) = 0;                       // axes 4, 5, 6 meet
  const Eigen::VectorXd home = synthHome(c.truth, o);
  Workspace ws(c.truth);
  std::normal_distribution<double> N(0, 1);
  Vec3 centre = Vec3::Zero();
  for (int k = 0; k < 100; ++k) {
    Eigen::VectorXd q = home;
    for (int i = 0; i < q.size(); ++i) q[i] += o.babble_rad * N(rng);
    forward(c.truth, q, ws);
    centre += ws.p_w.rowwise().mean() / 100;
  }
  for (Camera& cam : c.truth.cameras) {
    // keep the camera where it is, turn it to the new centre
    const Iso3 wTc = poseToIso(cam.extrinsics).inverse();
    const Vec3 eye = wTc.translation(), z = (centre - eye).normalized();
    Vec3 x = z.cross(-Vec3::UnitZ());
    x.normalize();
    Mat3 wRc;
    wRc << x, z.cross(x), z;
    Iso3 T = Iso3::Identity();
    T.linear() = wRc;
    T.translation() = eye;
    cam.extrinsics = isoToPose(T.inverse());
  }
  c.train = synthDataset(c.truth, home, o, train_samples, rng);
  c.test = synthHeldOut(c.truth, home, o, 100, rng);
  return c;
}

struct ExactCase {
  const char* robot;  // "parallel-wrist": parallelWristCase
  bool marker_cube;
  int cameras;
  std::uint64_t seed;
};

// ctest lists a case by what it is, not by its bytes
void PrintTo(const ExactCase& e, std::ostream* os) {
  *os << e.robot << (e.marker_cube ? " cube " : " cloud ") << e.cameras << " cam seed " << e.seed;
}

class NoiseFree : public ::testing::TestWithParam<ExactCase> {};

// Noise-free data of any serial arm is learned exactly (1e-3 px), on its training and on new
// samples, with no detection set aside and no lens.
TEST_P(NoiseFree, IsLearnedExactly) {
  const ExactCase& e = GetParam();
  SynthOptions o;
  o.robot = e.robot;
  o.marker_cube = e.marker_cube;
  o.cameras = e.cameras;
  o.noise_px = 0;
  o.drop_rate = 0;
  o.seed = e.seed;
  const Case c = std::string(e.robot) == "parallel-wrist" ? parallelWristCase(o, 50) : makeCase(o, 50);
  LearnSummary s;
  const Model m = learn(c.train, quiet(), &s);
  EXPECT_LE(s.train_mean_px, 1e-3) << e.robot << " seed " << e.seed;
  EXPECT_LE(evaluate(m, c.test).overall.mean, 1e-3) << e.robot << " seed " << e.seed;
  EXPECT_EQ(s.rejected, 0u);
  // pinhole data: no lens is fitted to the rounding error of an exact fit
  for (const Camera& cam : m.cameras) EXPECT_FALSE(cam.distorted()) << e.robot << " seed " << e.seed;
}

INSTANTIATE_TEST_SUITE_P(Issue7, NoiseFree,
                         ::testing::Values(ExactCase{"ur5", true, 2, 1}, ExactCase{"ur5", false, 2, 2},
                                           ExactCase{"ur5", false, 1, 3}, ExactCase{"xarm6", true, 2, 1},
                                           ExactCase{"baxter", false, 2, 4}, ExactCase{"random7", false, 2, 5},
                                           ExactCase{"parallel-wrist", false, 2, 6},
                                           ExactCase{"parallel-wrist", false, 1, 7}));

// UR-like arms (three parallel axes) reach the floor from 50 samples at every noise level, in
// every seed: the ratio of learned to true test error over seeds x noise levels.
TEST(Learn, UrArmsReachTheFloorInEverySeed) {
  double worst = 0;
  std::string where;
  for (double noise : {0.1, 0.3, 1.0})
    for (std::uint64_t seed : {101, 102, 103}) {
      SynthOptions o;
      o.robot = "ur5";
      o.noise_px = noise;
      o.seed = seed;
      const Case c = makeCase(o, 50);
      const double r = ratioToFloor(learn(c.train, quiet()), c);
      if (r > worst) {
        worst = r;
        where = "noise " + std::to_string(noise) + " seed " + std::to_string(seed);
      }
    }
  EXPECT_LE(worst, 1.10) << where;
}

// A single tag (its 4 corners, one plane) on a UR5, in the samples that see it (as dvs collect
// keeps them).
SynthOptions singleTag(int cameras, std::uint64_t seed) {
  SynthOptions o;
  o.robot = "ur5";
  o.cameras = cameras;
  o.features = 4;
  o.planar = true;
  o.seen_only = true;
  o.seed = seed;
  return o;
}

// The marker cube (three tags, 12 corners) seen by two cameras.
SynthOptions markerCube(const char* robot, double noise_px, std::uint64_t seed) {
  SynthOptions o;
  o.robot = robot;
  o.marker_cube = true;
  o.features = 12;
  o.cameras = 2;
  o.noise_px = noise_px;
  o.seed = seed;
  return o;
}

// A single-tag case of `samples` (100 held out): the UR5 of its datasheet, or with `deviated`
// the true arm of scenarios/robots/ur5.yaml (the datasheet plus each link's deviation).
Case singleTagCase(int cameras, std::uint64_t seed, int samples, bool deviated) {
  const SynthOptions o = singleTag(cameras, seed);
  std::mt19937_64 rng(o.seed);
  Case c;
  c.truth = synthModel(o, rng);
  if (deviated)
    c.truth.dh = loadRobot(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/robots/ur5.yaml").dhTrue();
  const Eigen::VectorXd home = synthHome(c.truth, o);
  c.train = synthDataset(c.truth, home, o, samples, rng);
  c.test = synthDataset(c.truth, home, o, 100, rng);
  return c;
}

// One camera: each view's pose has two solutions, and the kinematics choose them jointly.
// 100 samples: the worst of three seeds within 1.10x the floor (over 16 seeds the learner was
// 1.01-1.05x).
TEST(Learn, SingleTagOneCameraReachesTheFloor) {
  double worst = 0;
  std::uint64_t where = 0;
  for (std::uint64_t seed : {4, 5, 8}) {
    const Case c = makeCase(singleTag(1, seed), 100);
    LearnSummary sum;
    const double r = ratioToFloor(learn(c.train, quiet(), &sum), c);
    EXPECT_TRUE(sum.distorted_cameras.empty()) << "seed " << seed << ": a lens fitted to pinhole data";
    if (r > worst) worst = r, where = seed;
  }
  EXPECT_LE(worst, 1.10) << "seed " << where;
}

// The planar start reads the tag's plane from a reference view, and a view with little
// perspective reads it poorly. Taken from the first view that sees the tag, seeds 8, 12 and 13
// of 16 (one camera, 50 samples, the UR5 of its datasheet) needed a second, fourth and third start, and
// seed 12's success flipped with a one-ulp change of the search's angles. From the best of
// three reference views, every seed is learned from its first start, within 1.10x the floor.
TEST(Learn, SingleTagIsLearnedFromTheFirstStart) {
  for (std::uint64_t seed : {8, 12, 13}) {
    const Case c = singleTagCase(1, seed, 50, false);
    LearnSummary sum;
    const double r = ratioToFloor(learn(c.train, quiet(), &sum), c);
    EXPECT_EQ(sum.starts_tried, 1) << "seed " << seed;
    EXPECT_LE(r, 1.10) << "seed " << seed;
  }
}

// One tag, one camera, 1 px noise: robot, seed; 50 samples.
Case noisySingleTagCase(const char* robot, std::uint64_t seed) {
  SynthOptions o = singleTag(1, seed);
  o.robot = robot;
  o.noise_px = 1.0;
  return makeCase(o, 50);
}

// A fit can end with its camera upside down (both focal lengths negative) when its start did:
// one tag, one camera, 1 px noise, UR5 seed 2, whose first start fails and whose second start's
// focal search gave -175 px; its stage C explained the data to the noise with that camera, and
// the learner refused it as invalid. Turned upright (the same pixels), it is learned to 1.03x.
// Seed 7's fits end in the mirror image of the world (fx < 0 < fy), and both of its starts were
// refused so; reflected (the same pixels), it is learned to 1.06x.
TEST(Learn, AFitThatEndsUpsideDownOrMirroredIsMadeValid) {
  for (const std::uint64_t seed : {2, 7}) {
    const Case c = noisySingleTagCase("ur5", seed);
    LearnSummary sum;
    Model m;
    ASSERT_NO_THROW(m = learn(c.train, quiet(), &sum)) << "seed " << seed;
    EXPECT_NO_THROW(m.validate()) << "seed " << seed;
    EXPECT_LE(ratioToFloor(m, c), 1.10) << "seed " << seed;
  }
}

// When every start fails, the first camera's starts are tried again with stage B weighing each
// view's target errors as its pixels tell them (sideways by f / Z, in depth by f rho / Z^2).
// One tag, one camera, 1 px noise: each view's depth from 4 corners is noisy, and stage B
// unweighted fitted the kinematics to those depths as if known; stage C then started some 40 px
// off and its focal length ran away (UR5 seed 6: to 24 and 71 image widths; xArm 6 seed 3: a
// training error 3.3x the noise level). Both were refused; they are learned to 1.035x and
// 1.042x from the third start, the first weighted one.
TEST(Learn, AStageBWeighedByThePixelsLearnsNoisyViewsOfOneTag) {
  for (const auto& [robot, seed] : {std::pair{"ur5", 6}, std::pair{"xarm6", 3}}) {
    const Case c = noisySingleTagCase(robot, seed);
    LearnSummary sum;
    Model m;
    ASSERT_NO_THROW(m = learn(c.train, quiet(), &sum)) << robot << " seed " << seed;
    EXPECT_EQ(sum.starts_tried, 3) << robot << " seed " << seed << ": this case's path (the two unweighted starts fail)";
    EXPECT_LE(ratioToFloor(m, c), 1.10) << robot << " seed " << seed;
  }
}

// A lens can lead a fit out of a poor pinhole minimum (here the first start's stage C stalls at
// 11 px^2/obs, and four lens coefficients take its misfit away): the pinhole fit is then run
// again from there, and as it leaves no lens pattern the lens is dropped. Before that rule this
// pinhole camera was written with k2 = -6.7.
TEST(Learn, ALensThatOnlyLeavesAPoorMinimumIsDropped) {
  const Case c = makeCase(singleTag(1, 8), 50);
  LearnSummary sum;
  const Model m = learn(c.train, quiet(), &sum);
  EXPECT_TRUE(sum.distorted_cameras.empty());
  EXPECT_FALSE(m.cameras[0].distorted());
  // 50 samples of 4 corners (about 45 parameters on 400 pixel coordinates): 1.15x at most
  EXPECT_LE(ratioToFloor(m, c), 1.15);
}

// Two cameras, one tag, 50 samples. Two rules are needed, and these seeds fail without either:
// - stage A can stall, and then reads the noise level too high: every start is judged against
//   the lowest noise level any start's stage A reached (before that rule seed 1 was written
//   6.7x the floor, exit 0, its training error 1.7 px under the level its own stage A read);
// - a start from one camera's views places the other camera from that start, and a poor start
//   misplaces it: when every such start fails, each camera's data alone learn a model, which
//   starts the full fit (before that, both seeds were refused).
// 50 samples of 4 corners: 1.15x the floor at most.
TEST(Learn, SingleTagTwoCamerasReachTheFloor) {
  for (std::uint64_t seed : {1, 7}) {
    const Case c = makeCase(singleTag(2, seed), 50);
    EXPECT_LE(ratioToFloor(learn(c.train, quiet()), c), 1.15) << "seed " << seed;
  }
}

// One tag seen by two cameras on a UR5, at `noise_px`: 50 samples (100 held out), and what the
// learner makes of them, with the seed of its own random choices the dataset's (as dvs sweep).
struct OneTagLearned {
  Case c;
  LearnSummary sum;
  Model m;
};
OneTagLearned learnOneTag(std::uint64_t seed, double noise_px) {
  SynthOptions o = singleTag(2, seed);
  o.noise_px = noise_px;
  OneTagLearned r;
  r.c = makeCase(o, 50);
  LearnOptions lo = quiet();
  lo.seed = seed;
  r.m = learn(r.c.train, lo, &r.sum);
  return r;
}

// One tag at 1 px noise, two cameras, UR5 seed 6: the factorisation took the noisy corners for
// a 3D structure (a mean affine residual of 1750 px), every start from it took a 110-150 px or a
// negative focal length for a 640 px image, and learning was refused after 6 starts. When every
// start fails, each camera's other candidates with a real lens's focal length are tried, and a
// single tag's planar starts (here inside the start from one camera's data alone): 1.037x the
// floor, forecast 1.032x. Over the 72 one-tag two-camera datasets (UR5, xArm 6, Baxter; 0.1,
// 0.3 and 1 px; seeds 1-8) nothing else changed: every one that learned before learns the same.
TEST(Learn, OneTagThatLooks3DAtOnePixelIsLearnedFromItsPlanarStart) {
  const OneTagLearned r = learnOneTag(6, 1.0);
  EXPECT_LE(ratioToFloor(r.m, r.c), 1.10);
  EXPECT_GT(r.sum.noise_px, 0.8);
  EXPECT_LT(r.sum.noise_px, 1.2);
  for (const Camera& k : r.m.cameras) {
    EXPECT_GT(k.fx, 0.3 * k.width) << k.name;
    EXPECT_LT(k.fx, 10.0 * k.width) << k.name;
  }
}

// The same tag and cameras as `dvs synth --planar --features 4 --cameras 2 --seen-only --seed 1`
// writes them (pixels to 10 digits). The second start's lens fit ended at 10x the cost of the
// pinhole fit made from it, and, as that pinhole fit still left a lens pattern, the lens model
// was kept: a lens on both pinhole cameras and 2.3x the floor. A pinhole fit better than its
// lens fit now sends the lens fit back to start from it, and the lens is judged again.
TEST(Learn, ALensFitPoorerThanItsPinholeRefitStartsAgainFromIt) {
  const Case c = makeCase(singleTag(2, 1), 50);
  const Dataset written = test::asWritten(c.train, "lens_rescue");
  LearnSummary sum;
  const double r = ratioToFloor(learn(written, quiet(), &sum), c);
  EXPECT_LE(r, 1.10);
  EXPECT_TRUE(sum.distorted_cameras.empty()) << sum.distorted_cameras.size() << " camera(s) with a lens";
}

// Data no kinematic chain explains (a third of the samples carry another configuration's
// joints): stage A still fits the pixels, so the learner knows the fit is poor, tries its other
// starts and refuses, saying why, instead of writing a poor model.
TEST(Learn, RefusesAModelFarAboveTheNoiseLevel) {
  SynthOptions o;
  o.seed = 71;
  o.noise_px = 0.3;
  Case c = makeCase(o, 50);
  for (std::size_t k = 0; k < c.train.samples.size(); k += 3)
    std::swap(c.train.samples[k].q, c.train.samples[(k + 7) % c.train.samples.size()].q);
  try {
    learn(c.train, quiet());
    FAIL() << "learned a model from joints that do not match their images";
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    EXPECT_TRUE(w.find("noise level") != std::string::npos || w.find("set aside") != std::string::npos ||
                w.find("only to") != std::string::npos)
        << w;
    EXPECT_NE(w.find("start"), std::string::npos) << w;
  }
}

// One tag's views have 4 detections, too few for stage A's free pose to tell a false one from a
// clean one. UR5, one tag, one camera, 1 px, seed 14 (dvs sweep seeds 9-16; no false
// detections): the first start ended its stage C at 27 px^2 per observation, set 11 corners
// aside at 20 px (20 times the noise) and passed at 1.079x the floor, the fit from the true
// model being 1.062x. A start that sets many such detections aside is now in doubt, the other
// starts are tried, and the planar one, which sets none aside, is kept.
TEST(Learn, OneTagWhoseFirstStartSetsCleanCornersAsideTriesTheOthers) {
  SynthOptions o = singleTag(1, 14);
  o.noise_px = 1.0;
  const Case c = makeCase(o, 50);
  const Dataset written = test::asWritten(c.train, "untold_rejected");  // as dvs sweep reads it
  LearnOptions lo = quiet();
  lo.seed = 14;
  LearnSummary sum;
  const Model m = learn(written, lo, &sum);
  EXPECT_EQ(sum.rejected, 0u);
  EXPECT_GT(sum.starts_tried, 1);
  // within 0.01 of the fit from the true model (a ratio's spread over seeds is 0.02-0.03)
  EXPECT_NEAR(ratioToFloor(m, c), ratioToFloor(learnFrom(c.truth, written, lo), c), 0.01);
}

// One tag with 1% false corners (UR5, one camera, 0.3 px, seeds 1 and 8, as dvs sweep with
// world.outliers 0.01 makes them): each false corner comes alone in its view, and the first start
// sets them aside (with at most the 3 clean ones the doubt allows: seed 1 sets 3 aside) and is
// kept. While the doubt counted lone corners too, these put 16 and 20 starts to work for as good
// a model (the 72 datasets of one camera took 2.7x the time, for the same mean ratio).
TEST(Learn, OneTagsFalseCornersAloneInTheirViewsLeaveTheFirstStartInNoDoubt) {
  for (const std::uint64_t seed : {1, 8}) {
    SCOPED_TRACE(seed);
    SynthOptions o = singleTag(1, seed);
    o.outlier_rate = 0.01;
    const Case c = makeCase(o, 50);
    const Dataset written = test::asWritten(c.train, "lone_false_corners");
    const std::size_t wrong = test::wrongDetections(c.truth, written);
    ASSERT_GE(wrong, 2u);  // 8-68 px off on each axis, against 0.3 px of noise
    LearnOptions lo = quiet();
    lo.seed = seed;
    LearnSummary sum;
    const Model m = learn(written, lo, &sum);
    EXPECT_EQ(sum.starts_tried, 1);
    EXPECT_GE(sum.rejected, wrong);
    EXPECT_LE(sum.rejected, wrong + 3);
    EXPECT_LE(ratioToFloor(m, c), 1.10);
  }
}

// One tag whose views hardly tell the focal length (UR5, two cameras, 1 px, seed 10: camera 1
// sees the tag in 45 samples, camera 0 in 6). Every start whose focal length the pixels move
// ended with a focal length of 220-4200 px for a 954 px lens, or a negative one, and the learner
// refused; from the true model (learnFrom) the sweep's fit is 1.08x the floor. The starts that
// hold the focal length through stage A learn it (1.065x).
TEST(Learn, OneTagThatDoesNotTellTheFocalLengthIsLearnedWithTheFocalLengthHeld) {
  const OneTagLearned r = learnOneTag(10, 1.0);
  EXPECT_LE(ratioToFloor(r.m, r.c), 1.10);
}

// The marker cube on a Baxter, 0.3 px, seed 22 (dvs sweep, seeds 17-24): camera 1's focal length
// went negative after every start, and the learner refused; from the true model the fit is
// 1.035x the floor. The starts that hold the focal length through stage A learn it (1.034x).
TEST(Learn, ACubeWhoseStartsLoseTheFocalLengthIsLearnedWithTheFocalLengthHeld) {
  const Case c = makeCase(markerCube("baxter", 0.3, 22), 50);
  // as dvs sweep learns it: the samples as a file holds them, the learner's random choices
  // seeded by the dataset's seed (the samples in full precision, or seed 1, learn it anyway)
  LearnOptions lo = quiet();
  lo.seed = 22;
  EXPECT_LE(ratioToFloor(learn(test::asWritten(c.train, "cube_held_focal"), lo), c), 1.10);
}

// The noise level stage A reads from one tag seen by two cameras, over 8 seeds (not chosen):
// a view of 4 corners leaves its pose 2 of 8 coordinates, and about 200 residual degrees of
// freedom in all read the level to sd 1/sqrt(2 x 200) = 5%. Each within 3 sd, their mean within
// 3 sd of a mean of 8 (read 0.93-1.05x, 0.98 on average). The median error radius read these
// 0.82-1.05x, 0.93x on average.
TEST(Learn, ReadsTheNoiseLevelOfOneTagWithoutBias) {
  double sum_ratio = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const double ratio = learnOneTag(seed, 0.3).sum.noise_px / 0.3;
    EXPECT_NEAR(ratio, 1.0, 3 * 0.05) << "seed " << seed;
    sum_ratio += ratio;
  }
  EXPECT_NEAR(sum_ratio / 8, 1.0, 3 * 0.05 / std::sqrt(8.0));
}

// The noise level the learner reads from its stage A is the detections' noise, even where the
// first stage A ends in a poorer minimum. These datasets (marker cubes of 50 samples) read it
// 1.3-1.9x too high from the first stage A alone, which judged the full fit against a lenient
// level. Over the 54 marker-cube datasets of three arms x three noise levels x six seeds, a
// stage A at its minimum reads 0.90-1.03x (the median of some 600 error radii is known to about
// 3%; the correction for stage A's parameters is first order): 0.8-1.2x is far outside both.
TEST(Learn, ReadsTheNoiseLevelEvenWhenTheFirstStageAIsStuck) {
  struct Stuck {
    const char* robot;
    double noise;
    std::uint64_t seed;
  };
  for (const Stuck& s : {Stuck{"xarm6", 0.1, 6}, Stuck{"baxter", 0.3, 1}, Stuck{"ur5", 0.3, 3}}) {
    SynthOptions o;
    o.robot = s.robot;
    o.marker_cube = true;
    o.noise_px = s.noise;
    o.seed = s.seed;
    const Case c = makeCase(o, 50);
    LearnSummary sum;
    const double r = ratioToFloor(learn(c.train, quiet(), &sum), c);
    const std::string where = std::string(s.robot) + " " + std::to_string(s.noise) + " px seed " + std::to_string(s.seed);
    EXPECT_GT(sum.noise_px / s.noise, 0.8) << where;
    EXPECT_LT(sum.noise_px / s.noise, 1.2) << where;
    EXPECT_LE(r, 1.10) << where;
  }
}

// A poor model is refused or warned about, never written silently, even where the first stage
// A is stuck: a single tag on an xArm 6, one camera, 1 px, seen in 31 of 50 samples, as
// `dvs synth --robot xarm6 --planar --features 4 --cameras 1 --noise 1 --seed 4` writes it
// (pixels to 10 digits). Judged against the noise level of its first stage A alone (1.8x the
// detections'), a model 3.9x the floor on new samples passed, forecast at 1.12x, with no warning.
TEST(Learn, AStuckStageADoesNotLetAPoorModelPass) {
  SynthOptions o;
  o.robot = "xarm6";
  o.cameras = 1;
  o.features = 4;
  o.planar = true;
  o.noise_px = 1.0;
  o.seed = 4;
  const Case c = makeCase(o, 50);
  const Dataset written = test::asWritten(c.train, "stuck_a");
  LearnSummary sum;
  Model m;
  try {
    m = learn(written, quiet(), &sum);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("noise level"), std::string::npos) << e.what();
    return;
  }
  const double r = ratioToFloor(m, c);
  EXPECT_TRUE(r <= 1.2 || !sum.warnings.empty()) << "a model " << r << "x the floor, forecast " << sum.expected_ratio
                                                 << "x, written without a warning";
}

// A start that passes the judge but sets aside detections that stage A explains, and fits the
// rest worse than the noise level, is in doubt: the other starts are tried too, and the best
// kept. One tag, two cameras, UR5, 1 px, seed 15, in full precision (dvs sweep of seeds 9-16):
// its second start set 7 clean detections aside with a training error 1.25x the floor's, and that
// model passed, 1.33x the floor on new samples, forecast at 1.06x. Trying the others learns it to
// 1.03x; no other of the 576 datasets of seeds 1-16 (scenarios/learner.yaml) changed.
TEST(Learn, AFitThatSetsCleanDetectionsAsideTriesTheOtherStarts) {
  SynthOptions o = singleTag(2, 15);
  o.noise_px = 1.0;
  const Case c = makeCase(o, 50);
  LearnSummary sum;
  const double r = ratioToFloor(learn(c.train, quiet(), &sum), c);
  EXPECT_LE(r, 1.10) << "forecast " << sum.expected_ratio << ", " << sum.rejected << " set aside";
  EXPECT_EQ(sum.rejected, 0u);
}

// A fit whose camera is not a camera (pixels far from square, the principal point outside the
// image) is a failed start. One tag, two cameras, xArm 6, 1 px, seed 9, as `dvs synth --robot
// xarm6 --planar --features 4 --seen-only --cameras 2 --noise 1 --seed 9` writes it: its first
// start's stage A stuck at twice the noise, the fit passed with fy / fx = 0.21 and a principal
// point 384 px above a 480 px image, the camera prior's final fit bent it to 5.1 px, and the
// model was written 4.8x the floor, forecast 1.04x, with no word. Its other starts learn it.
TEST(Learn, AFitWhoseCameraIsNotACameraIsAFailedStart) {
  SynthOptions o = singleTag(2, 9);
  o.robot = "xarm6";
  o.noise_px = 1.0;
  const Case c = makeCase(o, 50);
  const Dataset written = test::asWritten(c.train, "not_a_camera");
  const Model m = learn(written, quiet());
  EXPECT_LE(ratioToFloor(m, c), 1.10);
  for (const Camera& k : m.cameras) {
    EXPECT_NEAR(k.fy / k.fx, 1.0, 0.05) << k.name;
    EXPECT_TRUE(insideImage(k, k.cx, k.cy)) << k.name;
  }
}

// A start whose camera loses the perspective of its views (the focal length runs off to tens of
// image widths: nearly parallel rays, which a single tag's views allow) is a failed start. One
// tag, two cameras, an xArm 6, seen in 45-49 of 50 samples: such starts read the noise 7-27x
// too high in stage A and passed, and the models written were 14x and 40x the floor, forecast
// at 1.04x. Every start from the views of a camera does so here; the start from one camera's
// model alone does not.
TEST(Learn, AStartThatLostThePerspectiveIsAFailedStart) {
  for (double noise : {0.1, 0.3}) {
    SynthOptions o;
    o.robot = "xarm6";
    o.features = 4;
    o.planar = true;
    o.noise_px = noise;
    o.seed = 6;
    const Case c = makeCase(o, 50);
    LearnSummary sum;
    const Model m = learn(c.train, quiet(), &sum);
    EXPECT_LE(ratioToFloor(m, c), 1.10) << noise << " px";
    EXPECT_GT(sum.noise_px / noise, 0.8) << noise << " px";
    EXPECT_LT(sum.noise_px / noise, 1.2) << noise << " px";
    for (const Camera& k : m.cameras) EXPECT_LT(k.fx, 5.0 * k.width) << noise << " px";
  }
}

// The model is written as drawn to the design (the arm's axes, how cameras are made), so it is
// judged as drawn; when the draw makes the fit fail, the data contradict the design and their
// own fit is kept, with a warning. A camera whose principal point is 20% of the width off the
// centre (a sensor read through a window), learned with a principal-point tolerance of 0.01% of
// the width: the drawn fit put it at the centre, 0.6 px of training error for 0.38 px of noise,
// and was written at 1.99x and 2.07x the floor with no word.
TEST(Learn, AFitTheDesignBendsFromTheDataIsNotWritten) {
  for (std::uint64_t seed : {1, 2}) {
    const SynthOptions o = markerCube("ur5", 0.3, seed);
    std::mt19937_64 rng(o.seed);
    Case c;
    c.truth = synthModel(o, rng);
    c.truth.cameras[0].cx += 0.2 * c.truth.cameras[0].width;
    const Eigen::VectorXd home = synthHome(c.truth, o);
    c.train = synthDataset(c.truth, home, o, 50, rng);
    c.test = synthDataset(c.truth, home, o, 100, rng);
    LearnOptions lo = quiet();
    lo.camera_principal_tolerance = 1e-4;
    LearnSummary sum;
    const Model m = learn(c.train, lo, &sum);
    EXPECT_LE(ratioToFloor(m, c), 1.10) << "seed " << seed;
    EXPECT_TRUE(std::any_of(sum.warnings.begin(), sum.warnings.end(),
                            [](const std::string& w) { return w.find("the data's own fit is kept") != std::string::npos; }))
        << "seed " << seed;
  }
}

// How far apart the pixels of `a` and `b` are (px, per detection) over 100 new joint
// configurations of o's world (c's home), every feature `a` predicts in view detected exactly.
std::vector<double> pixelsApart(const Model& a, const Model& b, const Case& c, const SynthOptions& o) {
  SynthOptions exact = o;
  exact.noise_px = 0;
  exact.drop_rate = 0;
  exact.outlier_rate = 0;
  std::mt19937_64 rng(5);
  const Dataset predicted = synthDataset(a, synthHome(c.truth, o), exact, 100, rng);
  return observationErrors(b, predicted);
}

// learnFrom(): a learned model is where the fit from it stays (its pixels move by a
// thousandth of the noise), the fit from the true model reaches the floor as learn() does, and
// a start of another shape is refused by what differs.
TEST(Learn, TheFitFromAGivenModel) {
  const SynthOptions o = markerCube("ur5", 0.3, 4);
  const Case c = makeCase(o, 50);
  const Model m = learn(c.train, quiet());
  LearnSummary sum;
  const Model again = learnFrom(m, c.train, quiet(), &sum);
  EXPECT_EQ(sum.starts_tried, 1);
  const std::vector<double> moved = pixelsApart(m, again, c, o);
  ASSERT_FALSE(moved.empty());
  EXPECT_LT(*std::max_element(moved.begin(), moved.end()), 1e-3 * o.noise_px);
  const double learned = ratioToFloor(m, c);
  const double from_truth = ratioToFloor(learnFrom(c.truth, c.train, quiet()), c);
  EXPECT_LE(from_truth, 1.10);
  EXPECT_NEAR(from_truth, learned, 0.01);  // the same optimum: a ratio's spread over seeds is 0.02-0.03
  Model fewer = c.truth;
  fewer.cameras.pop_back();
  try {
    learnFrom(fewer, c.train, quiet());
    ADD_FAILURE() << "a start with one camera less was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("1 camera(s) and 12 features; the dataset 6, 2 and 12"), std::string::npos)
        << e.what();
  }
}

// The same model in other units: every length times s (the base's and the cameras'
// translations, the DH table's d and a, the features). It predicts the same pixels.
Model inUnits(Model m, double s) {
  m.base.head<3>() *= s;
  m.dh.col(1) *= s;
  m.dh.col(2) *= s;
  m.features *= s;
  for (Camera& k : m.cameras) k.extrinsics.head<3>() *= s;
  return m;
}

// The fit from a given model does not depend on the model's units. The scale gauge held the
// features' mean squared radius by its difference from the start's, so a start in metres (a
// tag 8 cm wide) had its scale almost free. The draw to the design then shrank the model 8
// times, which shrinks the distances between axes that its priors hold in the start's units:
// Baxter, one tag, one camera, 0.3 px, seed 18 (dvs sweep, seeds 17-24) was 1.155x from the
// true model in metres and 1.174x from the same model with features of unit RMS radius, whose
// draw keeps every prior; learn() 1.174x. Now both are 1.174x, and the two fits predict the
// same pixels to a thousandth of the noise.
TEST(Learn, TheFitFromAGivenModelDoesNotDependOnItsUnits) {
  SynthOptions o = singleTag(1, 18);
  o.robot = "baxter";
  const Case c = makeCase(o, 50);
  const Model metres = learnFrom(c.truth, c.train, quiet());
  const Model unit = learnFrom(inUnits(c.truth, 1 / std::sqrt(detail::featureMs(c.truth.features))), c.train, quiet());
  const std::vector<double> moved = pixelsApart(metres, unit, c, o);
  ASSERT_FALSE(moved.empty());
  double mean = 0;
  for (double e : moved) mean += e / moved.size();
  EXPECT_LT(mean, 1e-3 * o.noise_px) << "ratio to the floor " << ratioToFloor(metres, c) << " in metres, "
                                     << ratioToFloor(unit, c) << " in units of the features' radius";
}

TEST(Learn, AblationsRunAndTheFullMethodIsAtLeastAsGood) {
  SynthOptions o;
  o.seed = 31;
  const Case c = makeCase(o, 50);
  LearnOptions lo = quiet();
  const double full = ratioToFloor(learn(c.train, lo), c);
  lo.method = LearnMethod::NoFull;
  LearnSummary nofull_sum;
  const double nofull = ratioToFloor(learn(c.train, lo, &nofull_sum), c);
  EXPECT_TRUE(std::isnan(nofull_sum.expected_ratio)) << "a forecast of a fit that is not stage C's";
  lo.method = LearnMethod::OnlyFull;
  const double onlyfull = ratioToFloor(learn(c.train, lo), c);
  EXPECT_LE(full, 1.10);
  // without stage C the kinematics are fitted to noisy poses: clearly worse than the floor
  EXPECT_GT(nofull, full);
  EXPECT_TRUE(std::isfinite(onlyfull));
}

// The forecast of the held-out error (LearnSummary::expected_ratio) is the error the learned
// models make on new samples. 16 seeds of an xArm 6 from 30 samples (2 cameras, 12 features,
// 0.3 px): each seed's measured ratio spreads by about 0.017 about its forecast (the draw of
// the training noise), so the mean difference is known to 3 standard errors, about 0.013 (it
// is 0.003: forecast 1.052, measured 1.055; 1.054 and 1.057 before the axes were drawn to the
// design). A forecast on N unscaled dropped real directions
// of the fit, and read 0.019 low here (1.038).
// Forecast against measurement over `seeds` xArm 6 cases (make(o) for o.seed = first + k): the
// mean and standard error of measured - forecast, and the means of both.
struct ForecastCheck {
  double mean = 0, se = 0, forecast = 0, measured = 0;
};
ForecastCheck forecastAgainstMeasured(int seeds, std::uint64_t first, const std::function<Case(SynthOptions)>& make) {
  ForecastCheck out;
  std::vector<double> diff;
  for (int k = 0; k < seeds; ++k) {
    SynthOptions o;
    o.robot = "xarm6";
    o.seed = first + k;
    const Case c = make(o);
    LearnSummary sum;
    const double r = ratioToFloor(learn(c.train, quiet(), &sum), c);
    EXPECT_TRUE(std::isfinite(sum.expected_ratio)) << "seed " << o.seed;
    EXPECT_EQ(sum.unpredictable, 0u) << "seed " << o.seed;
    diff.push_back(r - sum.expected_ratio);
    out.forecast += sum.expected_ratio / seeds;
    out.measured += r / seeds;
  }
  std::tie(out.mean, out.se) = meanAndStandardError(diff);
  return out;
}

TEST(Learn, ForecastsTheErrorOnNewSamples) {
  const ForecastCheck f = forecastAgainstMeasured(16, 300, [](const SynthOptions& o) { return makeCase(o, 30); });
  EXPECT_LT(f.se, 0.006) << "the seeds disagree too much for the test to tell anything";
  EXPECT_LE(std::abs(f.mean), 3 * f.se) << "forecast " << f.forecast << ", measured " << f.measured;
  EXPECT_GT(f.forecast, 1.02);  // the case is one where the data limit the model
}

// Views of an arm held still: `views` clean samples, each as `frames` frames with their own
// noise (o.noise_px), and 100 held-out samples with that noise.
Case heldStillCase(SynthOptions o, int views, int frames) {
  std::mt19937_64 rng(o.seed);
  Case c;
  c.truth = synthModel(o, rng);
  const Eigen::VectorXd home = synthHome(c.truth, o);
  SynthOptions clean = o;
  clean.noise_px = 0;
  const Dataset still = synthDataset(c.truth, home, clean, views, rng);
  c.test = synthHeldOut(c.truth, home, o, 100, rng);
  c.train = still;
  c.train.samples.clear();
  std::normal_distribution<double> noise(0, o.noise_px);
  for (const Sample& s : still.samples)
    for (int f = 0; f < frames; ++f) {
      Sample frame = s;
      for (Observation& ob : frame.obs) {
        ob.u += noise(rng);
        ob.v += noise(rng);
      }
      c.train.samples.push_back(frame);
    }
  return c;
}

// 50 frames of an arm held still at 2 configurations determine no model: learn refuses, and
// says so. Before 2026-12-25 it learned one 1e9x the floor on new samples and forecast 1.016x.
TEST(Learn, AnArmHeldStillIsRefused) {
  SynthOptions o;
  const Case c = heldStillCase(o, 2, 25);
  try {
    learn(c.train, quiet());
    FAIL() << "learned from 2 configurations";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("too few distinct arm configurations"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("hold 2 "), std::string::npos) << e.what();
  }
}

// The forecast counts views, not frames: 12 configurations of an xArm 6, each seen in 4 frames
// (a robot that stops at each waypoint), determine the model as 12 samples with a quarter of
// the noise's variance would, and the forecast must say so. Leaving one frame out at a time, its
// three twins predicted it: the forecast was that of 48 random samples, 1.024x over these seeds
// where 1.052x was measured (3.9 standard errors off); by views, 1.068x (2026-12-25). Asserted
// as ForecastsTheErrorOnNewSamples is.
TEST(Learn, TheForecastCountsTheViewsNotTheFrames) {
  const ForecastCheck f = forecastAgainstMeasured(12, 340, [](const SynthOptions& o) { return heldStillCase(o, 12, 4); });
  EXPECT_LT(f.se, 0.01) << "the seeds disagree too much for the test to tell anything";
  EXPECT_LE(std::abs(f.mean), 3 * f.se) << "forecast " << f.forecast << ", measured " << f.measured;
  EXPECT_GT(f.measured, 1.04);  // the case is one where the data limit the model
}

// The arm's design (LearnOptions::axis_tolerance_rad): a UR5's consecutive axes are parallel
// (2-3-4) or perpendicular and meeting (the others), and one tag seen by one camera determines
// their tilts poorly. Drawn toward that design within 0.2 degrees, the models of 16 seeds (50
// samples) predict new samples better than with every axis the data's alone: paired, the
// ratio to the floor falls by 0.011, 5 standard errors (1.062 -> 1.051; the worst seed 1.110 ->
// 1.091). A real arm is off its design by its manufacturing tolerance: with the robot file's
// deviations (0.1-0.2 degrees, 1-3 mm) as the true arm, the fall is 0.009, 3.3 standard errors.
// Each is asserted to 2 standard errors.
TEST(Learn, AxesDrawnToTheArmsDesignPredictNewSamplesBetter) {
  for (const bool deviated : {false, true}) {
    std::vector<double> diff;
    double with = 0, without = 0;
    for (std::uint64_t seed = 1; seed <= 16; ++seed) {
      const Case c = singleTagCase(1, seed, 50, deviated);
      LearnSummary sum;
      const double r = ratioToFloor(learn(c.train, quiet(), &sum), c);
      if (!deviated) {
        EXPECT_EQ(sum.axes.size(), 5u) << "seed " << seed;
      }
      LearnOptions free = quiet();
      free.axis_tolerance_rad = 0;
      LearnSummary fs;
      const double r0 = ratioToFloor(learn(c.train, free, &fs), c);
      EXPECT_TRUE(fs.axes.empty());
      diff.push_back(r - r0);
      with += r / 16;
      without += r0 / 16;
    }
    const auto [mean, se] = meanAndStandardError(diff);
    EXPECT_LT(mean, -2 * se) << (deviated ? "deviated" : "datasheet") << " arm: with the design " << with
                             << ", without " << without;
  }
}

// Cameras are made with square pixels, a centred principal point and next to no tangential
// distortion, and the final fit draws them there (LearnOptions::camera_aspect_tolerance and the
// two after it). The data of one tag at 1 px barely tell a principal point from the camera's
// turn, and that direction's noise costs on new samples.
// - UR5, one tag, one camera, 1 px, seeds 1-8, paired with and without the prior (in memory,
//   2026-12-19): -0.0029, 4.2 standard errors;
// - Baxter, one tag, two cameras, 1 px, seed 5: camera 0's principal point 770 px off its true
//   place, traded for its turn and a lens, 1.28x the floor; drawn to the design, 1.10x.
TEST(Learn, CamerasDrawnToHowCamerasAreMadePredictNewSamplesBetter) {
  LearnOptions free = quiet();
  free.camera_aspect_tolerance = free.camera_principal_tolerance = free.lens_tangential_tolerance = 0;
  std::vector<double> diff;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const Case c = noisySingleTagCase("ur5", seed);
    diff.push_back(ratioToFloor(learn(c.train, quiet()), c) - ratioToFloor(learn(c.train, free), c));
  }
  const auto [mean, se] = meanAndStandardError(diff);
  EXPECT_LT(mean, -2 * se) << "paired, 8 seeds";
  SynthOptions o = singleTag(2, 5);
  o.robot = "baxter";
  o.noise_px = 1.0;
  const Case c = makeCase(o, 50);
  // 1.12: the forecast of such a model (1.07-1.13) and a seed's spread about it (0.025 for one
  // tag and two cameras at 1 px, over 23 seeds of the three arms)
  EXPECT_LE(ratioToFloor(learn(c.train, quiet()), c), 1.12);
}

// Never a silent poor camera. One tag, two cameras, the deviated UR5, seed 10: camera 0 sees the
// tag in 5 of the 50 samples, and the overall mean hides it. Judged by that mean alone, the
// model was written 4.4x the floor on new samples (camera 0 at 6.2 px), exit 0, with no word
// about camera 0's data. Now:
// - a start whose fit explains one camera's training detections far worse than the noise level
//   fails, as one that explains all of them so (dvs learn on this dataset written to a file,
//   its pixels rounded to 1e-7 px: every start from camera 1's views fails so, and the start
//   from camera 1's model alone gives 1.3x);
// - the learner forecasts each camera's error on new samples apart, and warns about a camera
//   forecast above 1.25x the floor, saying how many samples saw the marker and how many would
//   do (here the fit passes with 4 of camera 0's 20 detections set aside: 2.7x).
// The datasheet arm of the same seed (camera 0 sees the tag in 6 samples) is 1.10x overall and
// its camera 0 1.30x on new samples: forecast 1.35x, it is warned about too (the camera's
// leave-one-out mean, 1.46, was under the 1.5x that warned before).
TEST(Learn, APoorlyDeterminedCameraIsNeverSilent) {
  for (const bool deviated : {true, false}) {
    const Case c = singleTagCase(2, 10, 50, deviated);
    LearnSummary sum;
    const Model m = learn(c.train, quiet(), &sum);
    const std::string seen = deviated ? "in 5 of 50 samples" : "in 6 of 50 samples";
    const bool warned = std::any_of(sum.warnings.begin(), sum.warnings.end(), [&](const std::string& w) {
      return w.find("determine camera cam0 poorly") != std::string::npos && w.find(seen) != std::string::npos &&
             w.find("samples in which it detects the marker would give 1.05x") != std::string::npos;
    });
    const Evaluation learned = evaluate(m, c.test), truth = evaluate(c.truth, c.test);
    const double r0 = learned.per_camera[0].mean / truth.per_camera[0].mean;
    EXPECT_TRUE(r0 < 1.25 || warned) << (deviated ? "deviated" : "datasheet") << " arm: camera cam0 " << r0
                                     << "x the floor on new samples, and no warning about it";
    EXPECT_TRUE(warned) << (deviated ? "deviated" : "datasheet");  // this seed's path: the forecast sees the camera
  }
}

// Each camera's forecast (LearnSummary::camera_expected_ratio) is the error its detections of
// new samples have. One tag, two cameras, seeds 1-16, 50 samples: each camera's measured ratio
// on 100 new samples, less its forecast, averages -0.003 over the 32 pairs (standard error
// 0.009), and is asserted within 3 standard errors of 0. The forecasts spread about the
// measured ratios by less than the overall forecast does (mean squared difference 0.0027
// against 0.0048): camera 0 sees the tag in few samples in some seeds (seed 10: 6 samples,
// forecast 1.35x, measured 1.30x, the overall forecast 1.10x). Its leave-one-out mean, the
// camera's figure before (a mean over 5 of its samples, not 6), read 1.46 there.
TEST(Learn, ForecastsEachCamerasErrorOnNewSamples) {
  std::vector<double> diff;
  double own = 0, overall = 0;  // squared differences of the measured ratios from each forecast
  for (std::uint64_t seed = 1; seed <= 16; ++seed) {
    const Case c = singleTagCase(2, seed, 50, false);
    LearnSummary sum;
    const Model m = learn(c.train, quiet(), &sum);
    ASSERT_EQ(sum.camera_expected_ratio.size(), 2u) << "seed " << seed;
    const Evaluation learned = evaluate(m, c.test), truth = evaluate(c.truth, c.test);
    for (int cam = 0; cam < 2; ++cam) {
      const double r = learned.per_camera[cam].mean / truth.per_camera[cam].mean;
      const double f = sum.camera_expected_ratio[cam];
      ASSERT_TRUE(std::isfinite(f)) << "seed " << seed << ", camera " << cam;
      diff.push_back(r - f);
      own += (r - f) * (r - f);
      overall += (r - sum.expected_ratio) * (r - sum.expected_ratio);
    }
  }
  const auto [mean, se] = meanAndStandardError(diff);
  EXPECT_LT(se, 0.02) << "the seeds disagree too much for the test to tell anything";
  EXPECT_LE(std::abs(mean), 3 * se);
  EXPECT_LT(own, overall) << "each camera's own forecast tells its error no better than the overall one";
}

// The per-camera forecast does not cry wolf: a UR5 with a marker cube (50 samples) and with 12
// features from 20 samples, seeds 1-4, two cameras that see the marker in most samples: nothing
// is warned about a camera.
TEST(Learn, WellSeenCamerasAreNotWarnedAbout) {
  for (const int samples : {50, 20})
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      SynthOptions o;
      o.robot = "ur5";
      o.marker_cube = samples == 50;
      o.seed = seed;
      LearnSummary sum;
      learn(makeCase(o, samples).train, quiet(), &sum);
      for (const std::string& w : sum.warnings)
        EXPECT_EQ(w.find("determine camera"), std::string::npos) << samples << " samples, seed " << seed << ": " << w;
    }
}

// The samples that forecast 1.05x: from 15 samples (forecast 1.14x) the learner says how many
// would give 1.05x (29; 1.16x and 31 before the axes were drawn to the design), and models learned from that many samples of other seeds are forecast
// at 1.05x (a forecast spreads by about 0.004 over seeds: 3 of those) and measured there (4
// seeds: their mean to 3 standard errors, plus 0.005 for the forecast's own bias, which the
// test above bounds).
TEST(Learn, SaysHowManySamplesWouldReachTheFloor) {
  SynthOptions o;
  o.robot = "xarm6";
  o.seed = 5;
  LearnSummary few;
  learn(makeCase(o, 15).train, quiet(), &few);
  EXPECT_GT(few.expected_ratio, 1.08);
  ASSERT_GT(few.samples_for_105, 15);
  ASSERT_LT(few.samples_for_105, 100);
  std::vector<double> measured;
  for (std::uint64_t seed : {5, 6, 7, 8}) {
    o.seed = seed;
    const Case c = makeCase(o, few.samples_for_105);
    LearnSummary sum;
    measured.push_back(ratioToFloor(learn(c.train, quiet(), &sum), c));
    EXPECT_NEAR(sum.expected_ratio, 1.05, 0.012) << "seed " << seed << " from " << few.samples_for_105 << " samples";
  }
  const auto [mean, se] = meanAndStandardError(measured);
  EXPECT_NEAR(mean, 1.05, 3 * se + 0.005) << few.samples_for_105 << " samples";
}

// Samples that see nothing inform nothing, but they are samples of the same kind: 10 empty
// samples added to 15 leave the forecast as it was, and the samples it asks for grow by 25/15.
TEST(Learn, SamplesThatSeeNothingCountInTheSamplesAskedFor) {
  SynthOptions o;
  o.robot = "xarm6";
  o.seed = 5;
  const Dataset d = makeCase(o, 15).train;
  Dataset with_empty = d;
  for (int k = 0; k < 10; ++k) {
    Sample s;
    s.q = d.samples[k].q;
    with_empty.samples.push_back(s);
  }
  LearnSummary a, b;
  learn(d, quiet(), &a);
  learn(with_empty, quiet(), &b);
  EXPECT_NEAR(b.expected_ratio, a.expected_ratio, 1e-6);
  EXPECT_NEAR(b.samples_for_105, a.samples_for_105 * 25.0 / 15.0, 2.0);
}

// A model the data determine poorly is written with a warning that says so and how many
// samples would do: 12 samples of an xArm 6 are forecast 1.15-1.25x the floor over seeds 5-8
// (measured 1.13-1.27x; seed 5: 1.25 and 1.15; 1.21-1.33x and 1.14-1.40x before the axes were
// drawn to the arm's design), 30 samples 1.05x (no warning).
TEST(Learn, WarnsWhenTheDataDetermineTheModelPoorly) {
  SynthOptions o;
  o.robot = "xarm6";
  o.seed = 5;
  auto warned = [](const LearnSummary& s) {
    return std::any_of(s.warnings.begin(), s.warnings.end(),
                       [](const std::string& w) { return w.find("determine the model poorly") != std::string::npos; });
  };
  const Case few = makeCase(o, 12);
  LearnSummary a;
  const double r = ratioToFloor(learn(few.train, quiet(), &a), few);
  EXPECT_GT(a.expected_ratio, 1.2);
  EXPECT_GT(r, 1.1) << "the case is not one the data limit";
  EXPECT_TRUE(warned(a));
  LearnSummary b;
  learn(makeCase(o, 30).train, quiet(), &b);
  EXPECT_LT(b.expected_ratio, 1.1);
  EXPECT_FALSE(warned(b));
}

// Lenses (issue 11): a barrel lens of a few pixels at the image edges, 100 samples of a UR5 with
// a marker cube. Auto mode sees the pattern in the pinhole residuals and fits every camera's
// distortion, to within 1.1x the floor; the pinhole model (Off) stays well above it; and on
// pinhole data Auto leaves the cameras pinhole.
TEST(Learn, LensDistortionIsSeenAndFitted) {
  for (std::uint64_t seed : {2, 3, 4}) {
    SynthOptions o;
    o.robot = "ur5";
    o.marker_cube = true;
    o.seed = seed;
    o.distortion = Eigen::Vector4d(-0.25, 0.07, 0.001, -0.0008);
    const Case c = makeCase(o, 100);
    LearnSummary s;
    const Model m = learn(c.train, quiet(), &s);
    EXPECT_EQ(s.distorted_cameras.size(), 2u) << "seed " << seed;
    EXPECT_LE(ratioToFloor(m, c), 1.10) << "seed " << seed;
    LearnOptions off = quiet();
    off.lens = LearnOptions::Lens::Off;
    const Model pinhole = learn(c.train, off);
    EXPECT_FALSE(pinhole.cameras[0].distorted());
    EXPECT_GT(ratioToFloor(pinhole, c), 1.2) << "seed " << seed << ": the lens should show without distortion";
    o.distortion.setZero();
    const Case plain = makeCase(o, 100);
    LearnSummary sp;
    const Model mp = learn(plain.train, quiet(), &sp);
    EXPECT_TRUE(sp.distorted_cameras.empty()) << "seed " << seed << ": a lens found in pinhole data";
  }
}

// When every start from the views fails, each camera's data alone learn a model that starts the
// full fit. A lens that camera's fit alone took was carried into that start and held there,
// unfreed: xArm 6, marker cube, 1 px, seed 6, whose camera 1 alone took k1 0.69 and a
// tangential distortion of 0.06-0.08 (traded for a principal point 70 px off its true place).
// The pinhole camera was written with that lens, 1.15x the floor (camera 1 at 1.21x), and no
// warning. The start now leaves the lens to the full fit's own test: pinhole, 1.07x (1.06x with
// the cameras drawn to how cameras are made).
TEST(Learn, ALensOfOneCamerasDataAloneIsLeftToTheFullFit) {
  SynthOptions o;
  o.robot = "xarm6";
  o.marker_cube = true;
  o.noise_px = 1.0;
  o.seed = 6;
  const Case c = makeCase(o, 50);
  LearnSummary s;
  const Model m = learn(c.train, quiet(), &s);
  EXPECT_TRUE(s.distorted_cameras.empty()) << s.distorted_cameras.size() << " camera(s) with a lens";
  // 50 samples, 2 cameras, 12 corners: the forecast is 1.07x
  EXPECT_LE(ratioToFloor(m, c), 1.10);
}

// A start may fail to place a camera by resection (its guess then starts the fit), and that was
// a warning in the summary even when the fit placed the camera well: one tag, two cameras,
// xArm 6, 0.3 px, seed 7 was learned to 1.05x with "camera cam0 could not be placed from its
// detections". It is a line of the start now; a fit that leaves a camera poor is judged so.
TEST(Learn, ACameraTheStartCouldNotPlaceIsNoWarningAboutAGoodModel) {
  SynthOptions o = singleTag(2, 7);
  o.robot = "xarm6";
  const Case c = makeCase(o, 50);
  LearnSummary s;
  std::vector<std::string> lines;
  LearnOptions lo = quiet();
  lo.progress = [&](const LearnProgress& p) {
    if (!p.message.empty()) lines.push_back(p.message);
  };
  const Model m = learn(c.train, lo, &s);
  EXPECT_TRUE(std::any_of(lines.begin(), lines.end(),
                          [](const std::string& l) { return l.find("could not be placed") != std::string::npos; }))
      << "this case's path: a start that could not place a camera";
  EXPECT_TRUE(s.warnings.empty()) << s.warnings.front();
  EXPECT_LE(ratioToFloor(m, c), 1.10);
}

TEST(Learn, SameSeedSameModel) {
  SynthOptions o;
  o.seed = 41;
  const Case c = makeCase(o, 30);
  const Model a = learn(c.train, quiet()), b = learn(c.train, quiet());
  EXPECT_EQ(a.toParams(), b.toParams());
}

TEST(Learn, TooFewSamplesSaysHowManyAreNeeded) {
  SynthOptions o;
  o.seed = 42;
  const Case c = makeCase(o, 6);
  try {
    learn(c.train, quiet());
    FAIL() << "learned from 6 samples";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at least " + std::to_string(minimumSamples(c.train))), std::string::npos)
        << e.what();
  }
}

TEST(Learn, EmptySamplesAndUnseenFeatureAreSurvivedAndReported) {
  SynthOptions o;
  o.seed = 43;
  o.empty_rate = 0.2;
  Case c = makeCase(o, 50);
  // feature 3 seen only once
  bool kept = false;
  for (Sample& s : c.train.samples) {
    std::vector<Observation> obs;
    for (const Observation& ob : s.obs)
      if (ob.feature != 3 || !kept) {
        obs.push_back(ob);
        kept = kept || ob.feature == 3;
      }
    s.obs = obs;
  }
  LearnSummary s;
  const Model m = learn(c.train, quiet(), &s);
  bool warned = false;
  for (const auto& w : s.warnings) warned = warned || w.find("feature 3") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_EQ(s.unplaced_features, std::vector<int>{3});  // marked, so eval and servoing leave it out
  // the other features are still predicted near the floor
  Dataset t = c.test;
  for (Sample& smp : t.samples) {
    std::vector<Observation> obs;
    for (const Observation& ob : smp.obs)
      if (ob.feature != 3) obs.push_back(ob);
    smp.obs = obs;
  }
  EXPECT_LE(evaluate(m, t).overall.mean / evaluate(c.truth, t).overall.mean, 1.15);
}

// A tag corner seen once has no position of its own, but its three tag-mates fix it (a marker
// cube: three square tags). The learner places it by its square and does not mark it unplaced;
// its predictions are about as good as its mates'. Without the squares it stays unplaced.
TEST(Learn, ACornerSeenOnceIsPlacedByItsSquare) {
  SynthOptions o;
  o.marker_cube = true;
  o.seed = 44;
  Case c = makeCase(o, 50);
  ASSERT_EQ(c.train.squares.size(), 3u);
  // the corner most often seen keeps only its first detection
  std::vector<int> seen(c.train.features, 0);
  for (const Sample& smp : c.train.samples)
    for (const Observation& ob : smp.obs) ++seen[ob.feature];
  const int hidden = static_cast<int>(std::max_element(seen.begin(), seen.end()) - seen.begin());
  bool kept = false;
  for (Sample& smp : c.train.samples)
    smp.obs.erase(std::remove_if(smp.obs.begin(), smp.obs.end(),
                                 [&](const Observation& ob) {
                                   if (ob.feature != hidden) return false;
                                   const bool drop = kept;
                                   kept = true;
                                   return drop;
                                 }),
                  smp.obs.end());
  LearnSummary s;
  const Model m = learn(c.train, quiet(), &s);
  EXPECT_TRUE(s.unplaced_features.empty()) << s.unplaced_features.size() << " unplaced, first " << s.unplaced_features[0];
  bool told = false;
  for (const std::string& w : s.warnings) told = told || w.find("placed by its tag's other three corners") != std::string::npos;
  EXPECT_TRUE(told);
  const Evaluation ev = evaluate(m, c.test), floor = evaluate(c.truth, c.test);
  ASSERT_GT(ev.per_feature[hidden].count, 20u);
  double mates = 0;
  for (int j : c.train.squares[hidden / 4])
    if (j != hidden) mates = std::max(mates, ev.per_feature[j].mean / floor.per_feature[j].mean);
  // the parallelogram of three corners each r x the floor, errors independent: sqrt(1 + 3 (r^2 - 1));
  // measured 1.06 with mates up to 1.10 (bound 1.28)
  const double bound = std::sqrt(1 + 3 * (mates * mates - 1));
  EXPECT_LE(ev.per_feature[hidden].mean / floor.per_feature[hidden].mean, std::max(1.2, bound))
      << "mates up to " << mates;
  // without the squares nothing places it
  Dataset loose = c.train;
  loose.squares.clear();
  LearnSummary s2;
  learn(loose, quiet(), &s2);
  EXPECT_EQ(s2.unplaced_features, std::vector<int>{hidden});
}

TEST(Learn, InvalidOptionsAreRefused) {
  LearnOptions o = quiet();
  o.huber_px = 0;
  EXPECT_NE(o.validate(), "");
  for (double v : {-0.01, std::nan("")}) {
    LearnOptions c = quiet();
    c.camera_principal_tolerance = v;
    EXPECT_NE(c.validate(), "") << v;
  }
  LearnMethod m = LearnMethod::Dvs;
  EXPECT_FALSE(parseLearnMethod("magic", &m));
  EXPECT_TRUE(parseLearnMethod("onlyfull", &m));
  EXPECT_EQ(m, LearnMethod::OnlyFull);
  Dataset d;
  EXPECT_THROW(learn(d, o), std::invalid_argument);
}

// A dataset built in memory whose squares name features it does not have (a scenario's squares
// of another marker did) is refused by name, as readDataset refuses such a file, instead of
// failing inside the fit.
TEST(Learn, SquaresOutsideTheFeaturesAreRefused) {
  SynthOptions so;
  std::mt19937_64 rng(5);
  const Model truth = synthModel(so, rng);
  Dataset d = synthDataset(truth, synthHome(truth, so), so, 20, rng);
  d.squares = tagCornerSquares(d.features + 4);
  for (auto run : {std::function<void()>([&] { (void)learn(d, quiet()); }), std::function<void()>([&] {
         RefitModules which;
         which.structure = true;
         (void)refit(truth, d, which, quiet());
       })}) {
    try {
      run();
      ADD_FAILURE() << "squares beyond the features were accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("dataset's squares[" + std::to_string(d.features / 4) + "]"), std::string::npos)
          << e.what();
    }
  }
}

// The change detector stays quiet on the world it learned, names the bumped camera within the
// first frames after the bump, and its suggestion re-learned from those frames brings the
// error back to the noise floor.
TEST(ChangeDetection, BumpIsSeenOnTheFirstFramesAndRepaired) {
  SynthOptions o;
  o.seed = 61;
  const Case c = makeCase(o, 50);
  LearnSummary s;
  const Model learned = learn(c.train, quiet(), &s);
  ChangeDetectorOptions co;
  co.noise_px = evaluate(learned, c.test).overall.mean;
  ChangeDetector det(learned, co);
  for (const Sample& smp : c.test.samples) EXPECT_FALSE(det.add(smp.q, smp.obs)) << det.describe();
  Model bumped = c.truth;
  Iso3 bump = Iso3::Identity();
  bump.linear() = rotationFromVector(Vec3(1.5 * M_PI / 180, 0, 0));
  bump.translation() = Vec3(0, 0.01, 0.01);
  bumped.cameras[0].extrinsics = isoToPose(bump * poseToIso(bumped.cameras[0].extrinsics));
  std::mt19937_64 rng(62);
  const Dataset after = synthDataset(bumped, synthHome(bumped, o), o, 40, rng);
  int first = -1;
  Dataset frames = after;
  frames.samples.clear();
  for (std::size_t k = 0; k < after.samples.size() && first < 0; ++k) {
    frames.samples.push_back(after.samples[k]);
    if (det.add(after.samples[k].q, after.samples[k].obs)) first = static_cast<int>(k);
  }
  ASSERT_GE(first, 0) << "the bump was not seen";
  EXPECT_LE(first, co.window);  // a median of `window` frames turns after (window + 1) / 2
  const RefitModules r = det.suggestion();
  ASSERT_EQ(r.cameras, std::vector<int>{0}) << det.describe();
  // re-learn from the frames seen so far plus a few more (the paper's 2-10 samples)
  for (std::size_t k = frames.samples.size(); k < 6; ++k) frames.samples.push_back(after.samples[k]);
  const Model fixed = refit(learned, frames, r, quiet());
  Dataset test = after;
  test.samples.erase(test.samples.begin(), test.samples.begin() + 6);
  EXPECT_LE(evaluate(fixed, test).overall.mean / evaluate(bumped, test).overall.mean, 1.15);
}

}  // namespace
}  // namespace dvs
