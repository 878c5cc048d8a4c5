// Synthetic datasets (dvs/synth.hpp): seeded, with the noise, drops and outliers asked for,
// and named robots read from the shipped tables.
#include <gtest/gtest.h>

#include <cmath>

#include "dvs/evaluate.hpp"
#include "dvs/formats.hpp"
#include "dvs/synth.hpp"

namespace dvs {
namespace {

Dataset make(SynthOptions o, int samples, Model* truth = nullptr) {
  std::mt19937_64 rng(o.seed);
  const Model m = synthModel(o, rng);
  if (truth) *truth = m;
  return synthDataset(m, synthHome(m, o), o, samples, rng);
}

TEST(Synth, SameSeedSameDataOtherSeedOtherData) {
  SynthOptions o;
  o.seed = 3;
  const Dataset a = make(o, 20), b = make(o, 20);
  o.seed = 4;
  const Dataset c = make(o, 20);
  ASSERT_EQ(a.samples.size(), 20u);
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    EXPECT_EQ(a.samples[k].q, b.samples[k].q);
    ASSERT_EQ(a.samples[k].obs.size(), b.samples[k].obs.size());
    for (std::size_t i = 0; i < a.samples[k].obs.size(); ++i) EXPECT_EQ(a.samples[k].obs[i].u, b.samples[k].obs[i].u);
  }
  EXPECT_NE(a.samples[0].q, c.samples[0].q);
}

TEST(Synth, TheTrueModelsErrorIsTheNoiseAskedFor) {
  SynthOptions o;
  o.noise_px = 0.5;
  o.drop_rate = 0.0;
  Model truth;
  const Dataset d = make(o, 100, &truth);
  const Evaluation e = evaluate(truth, d);
  // Gaussian noise of std s per axis: the mean pixel distance is s sqrt(pi/2); over ~1800
  // observations (some features fall outside the images) its standard error is about 1.2% of that
  EXPECT_GT(e.overall.count, 1500u);
  EXPECT_NEAR(e.overall.mean, 0.5 * std::sqrt(M_PI / 2), 0.05 * 0.5 * std::sqrt(M_PI / 2));
}

TEST(Synth, DropsAndOutliersAtTheirRates) {
  SynthOptions o;
  o.noise_px = 0.2;
  o.drop_rate = 0.2;
  o.outlier_rate = 0.05;
  Model truth;
  const Dataset d = make(o, 200, &truth);
  SynthOptions clean = o;
  clean.drop_rate = 0;
  clean.outlier_rate = 0;
  const Dataset all = make(clean, 200);
  const double kept = static_cast<double>(d.numObservations()) / all.numObservations();
  EXPECT_NEAR(kept, 0.8, 0.03);
  int far = 0;
  for (double e : observationErrors(truth, d)) far += e > 5.0;
  EXPECT_NEAR(static_cast<double>(far) / d.numObservations(), 0.05, 0.015);
}

// A single tag faces one way: most babbled samples miss it. seen_only keeps the samples that
// dvs collect would keep (enoughDetections), and only those.
TEST(Synth, SeenOnlyKeepsTheSamplesCollectWouldKeep) {
  SynthOptions o;
  o.cameras = 1;
  o.features = 4;
  o.planar = true;
  o.seed = 3;
  const Dataset all = make(o, 60);
  std::size_t kept = 0;
  for (const Sample& s : all.samples) kept += enoughDetections(s, all.features);
  EXPECT_LT(kept, all.samples.size() / 2) << "this seed was chosen because the tag is mostly unseen";
  o.seen_only = true;
  const Dataset seen = make(o, 60);
  ASSERT_EQ(seen.samples.size(), 60u);
  for (const Sample& s : seen.samples) EXPECT_TRUE(enoughDetections(s, seen.features));
  // the rule: half the features or more, and min(4, features) detections
  Sample s;
  s.obs = {{0, 0, 1, 1}, {0, 1, 2, 2}, {0, 0, 3, 3}};
  EXPECT_FALSE(enoughDetections(s, 4));  // 3 detections
  s.obs.push_back({0, 1, 4, 4});
  EXPECT_TRUE(enoughDetections(s, 4));   // 2 of 4 features, 4 detections
  EXPECT_FALSE(enoughDetections(s, 5));  // 2 of 5 features
}

TEST(Synth, NamedRobotsComeFromTheShippedTables) {
  EXPECT_EQ(namedRobotDh("ur5").rows(), 6);
  EXPECT_EQ(namedRobotDh("baxter").rows(), 7);
  EXPECT_THROW(namedRobotDh("r2d2"), std::invalid_argument);
  EXPECT_THROW(namedRobotDh("../etc/passwd"), std::invalid_argument);
}

}  // namespace
}  // namespace dvs
