// The reconstruction error (dvs/evaluate.hpp), FORMATS.md's metric: statistics of known
// distances, per camera and per feature, a changed world's new pairs left out, features judged
// apart, and the radial pattern a missing lens leaves while noise leaves none.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dvs/evaluate.hpp"
#include "dvs/synth.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

TEST(Evaluate, SummaryOfKnownDistances) {
  const ErrorStats s = summarize({3.0, 1.0, 4.0, 2.0});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.rms, std::sqrt(30.0 / 4));
  EXPECT_DOUBLE_EQ(s.max, 4.0);
  EXPECT_EQ(summarize({}).count, 0u);
}

TEST(Evaluate, MedianOfOddAndEvenCountsAndOfNothing) {
  EXPECT_DOUBLE_EQ(median({5.0, 1.0, 3.0}), 3.0);
  EXPECT_DOUBLE_EQ(median({4.0, 1.0, 3.0, 2.0}), 2.5);
  EXPECT_DOUBLE_EQ(median({7.0}), 7.0);
  EXPECT_TRUE(std::isnan(median({})));
}

TEST(Evaluate, NoiseFreeDataUnderItsTrueModelIsExactAndNoiseIsMeasured) {
  SynthOptions o;
  o.seed = 2;
  o.noise_px = 0;
  Model truth;
  const Dataset exact = test::synthTraining(o, 20, truth);
  const Evaluation e = evaluate(truth, exact);
  EXPECT_EQ(e.overall.count, exact.numObservations());
  EXPECT_LT(e.overall.max, 1e-9);
  ASSERT_EQ(e.per_camera.size(), 2u);
  ASSERT_EQ(e.per_feature.size(), 12u);
  std::size_t per_camera = 0;
  for (const ErrorStats& c : e.per_camera) per_camera += c.count;
  EXPECT_EQ(per_camera, e.overall.count);

  // a model whose camera 1 is 2 px off in cx: camera 0 stays exact, camera 1 is 2 px off
  Model shifted = truth;
  shifted.cameras[1].cx += 2.0;
  const Evaluation s = evaluate(shifted, exact);
  EXPECT_LT(s.per_camera[0].max, 1e-9);
  EXPECT_NEAR(s.per_camera[1].mean, 2.0, 1e-9);
  EXPECT_NEAR(s.per_camera[1].max, 2.0, 1e-9);
  // the same statistics from the per-observation errors
  const Evaluation again = evaluateErrors(observationErrors(shifted, exact), exact);
  EXPECT_EQ(again.overall.mean, s.overall.mean);
  EXPECT_THROW(evaluateErrors({1.0}, exact), std::invalid_argument);
  // an observation predicted behind its camera is counted apart, not as a distance
  std::vector<double> errs = observationErrors(truth, exact);
  errs[0] = HUGE_VAL;
  const Evaluation behind = evaluateErrors(errs, exact);
  EXPECT_EQ(behind.overall.behind, 1u);
  EXPECT_EQ(behind.overall.count, e.overall.count - 1);
  EXPECT_LT(behind.overall.max, 1e-9);
}

TEST(Evaluate, GaussianNoiseGivesTheRayleighMean) {
  SynthOptions o;
  o.seed = 3;
  o.noise_px = 0.5;
  o.drop_rate = 0;
  Model truth;
  const Dataset d = test::synthTraining(o, 200, truth);
  const ErrorStats s = evaluate(truth, d).overall;
  // |noise| of a 2D Gaussian of sigma per axis: mean sigma sqrt(pi/2), standard deviation
  // sigma sqrt(2 - pi/2); the mean of n of them within 4 standard errors
  const double mean = 0.5 * std::sqrt(M_PI / 2), sem = 0.5 * std::sqrt(2 - M_PI / 2) / std::sqrt(double(s.count));
  EXPECT_GT(s.count, 3000u);
  EXPECT_NEAR(s.mean, mean, 4 * sem);
  EXPECT_NEAR(s.rms, 0.5 * std::sqrt(2.0), 0.03);
}

TEST(Evaluate, NewCamerasAndFeaturesAreLeftOutAndFeaturesJudgedApart) {
  SynthOptions o;
  o.seed = 4;
  o.noise_px = 0;
  o.cameras = 3;
  Model truth;
  const Dataset d = test::synthTraining(o, 15, truth);
  Model old = truth;  // a model of the world before a camera and two features were added
  old.cameras.pop_back();
  old.features.conservativeResize(3, 10);
  const ErrorStats known = evaluateKnown(old, d);
  std::size_t expect = 0;
  for (const Sample& s : d.samples)
    for (const Observation& x : s.obs) expect += x.camera < 2 && x.feature < 10;
  EXPECT_EQ(known.count, expect);
  EXPECT_LT(known.max, 1e-9);
  // one camera's: its own observations of the features the model has
  Model off = old;
  off.cameras[1].cy -= 1.5;
  const ErrorStats one = evaluateKnown(off, d, {1});
  std::size_t of_one = 0;
  for (const Sample& s : d.samples)
    for (const Observation& x : s.obs) of_one += x.camera == 1 && x.feature < 10;
  EXPECT_EQ(one.count, of_one);
  EXPECT_NEAR(one.mean, 1.5, 1e-9);
  EXPECT_LT(evaluateKnown(off, d, {0}).max, 1e-9);

  Dataset apart;
  const Dataset kept = withoutFeatures(d, {3, 11}, &apart);
  EXPECT_EQ(kept.numObservations() + apart.numObservations(), d.numObservations());
  for (const Sample& s : kept.samples)
    for (const Observation& x : s.obs) EXPECT_TRUE(x.feature != 3 && x.feature != 11);
  for (const Sample& s : apart.samples)
    for (const Observation& x : s.obs) EXPECT_TRUE(x.feature == 3 || x.feature == 11);
  EXPECT_EQ(kept.samples.size(), d.samples.size());  // the joints of every sample stay
}

TEST(Evaluate, RadialProfileSeesAMissingLensAndNotNoise) {
  SynthOptions o;
  o.seed = 5;
  o.noise_px = 0.3;
  o.samples = 100;
  Model pinhole;
  const Dataset plain = test::synthTraining(o, 100, pinhole);
  for (const RadialProfile& p : radialProfiles(pinhole, plain)) {
    EXPECT_FALSE(p.lens_like);
    ASSERT_EQ(p.bins.size(), 4u);
    for (const RadialProfile::Bin& b : p.bins) EXPECT_LT(std::abs(b.radial_px), 4 * b.sem_px + 0.05);
  }
  o.distortion = Eigen::Vector4d(-0.25, 0.07, 0, 0);  // a barrel lens the model lacks
  Model lens;
  const Dataset bent = test::synthTraining(o, 100, lens);
  Model no_lens = lens;
  for (Camera& c : no_lens.cameras) c.distortion.setZero();
  for (const RadialProfile& p : radialProfiles(no_lens, bent)) {
    EXPECT_TRUE(p.lens_like);
    EXPECT_LT(p.bins.back().radial_px, -0.5);  // pulled inward the most at the edge
  }
  for (const RadialProfile& p : radialProfiles(lens, bent)) EXPECT_FALSE(p.lens_like);
}

}  // namespace
}  // namespace dvs
