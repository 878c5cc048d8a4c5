// Re-learning chosen modules of a learned model (dvs/refit.hpp): a bumped camera from a few
// new samples with everything else kept, and the data and choices it refuses.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "dvs/evaluate.hpp"
#include "dvs/learn.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"
#include "dvs/fit.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

using test::Case;
using test::makeCase;

// The true model of test::synthTraining for these options (its samples not needed).
Model trueModel(const SynthOptions& o) {
  Model truth;
  test::synthTraining(o, 0, truth);
  return truth;
}

// truth with its marker swapped for a random new one (randomChange), `present` its mask.
Model withMarkerSwapped(const Model& truth, const Eigen::VectorXd& home, std::mt19937_64& rng,
                        std::vector<char>& present) {
  return applyChange(truth, randomChange(ChangeKind::marker_swapped, truth, home, rng), present);
}

// A world of seed `seed` (default options) whose marker is swapped, drawn from rng(rng_seed):
// samples of it are synthDataset(changed, home, o, n, rng, present).
struct SwappedMarker {
  SynthOptions o;
  Model truth, changed;
  Eigen::VectorXd home;
  std::mt19937_64 rng;
  std::vector<char> present;
  int f0 = 0;  // the first new feature
  Dataset samples(int n) { return synthDataset(changed, home, o, n, rng, present); }
};
SwappedMarker swappedMarker(std::uint64_t seed, std::uint64_t rng_seed) {
  SwappedMarker w;
  w.o.seed = seed;
  w.truth = trueModel(w.o);
  w.rng.seed(rng_seed);
  w.home = synthHome(w.truth, w.o);
  w.changed = withMarkerSwapped(w.truth, w.home, w.rng, w.present);
  w.f0 = w.truth.numFeatures();
  return w;
}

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

// A false detection among the 2 frames a bumped camera is refitted from (20 px off; the noise
// is 0.3 px) is set aside, though its feature is seen only once or twice in them: the structure
// is held, so the detection cannot be explained by moving its feature. The refit is then the
// refit of the same frames without that detection. Over 8 seeds of the true model with camera 1
// bumped 1.5 cm and 1.5 degrees. Before 2026-12-24 a detection of a feature seen twice or less
// was never set aside: 2 of these 8 seeds kept it, 2.3 and 2.5x the floor against 1.3 without.
TEST(Refit, AFalseDetectionInTwoFramesIsSetAside) {
  int checked = 0;
  for (int seed = 61; seed < 69; ++seed) {
    SynthOptions o;
    o.seed = seed;
    const Model truth = trueModel(o);
    Model bumped = truth;
    Iso3 bump = Iso3::Identity();
    bump.linear() = rotationFromVector(Vec3(1.5 * M_PI / 180, 0, 0));
    bump.translation() = Vec3(0, 0.015, 0);
    bumped.cameras[1].extrinsics = isoToPose(bump * poseToIso(bumped.cameras[1].extrinsics));
    std::mt19937_64 rng(seed + 100);
    const Eigen::VectorXd home = synthHome(bumped, o);
    const Dataset two = synthDataset(bumped, home, o, 2, rng);
    const Dataset test = synthDataset(bumped, home, o, 100, rng);
    // the first detection of camera 1 made false, and the same frames without it
    Dataset bad = two, without = two;
    std::size_t at = 0;
    while (at < two.samples[0].obs.size() && two.samples[0].obs[at].camera != 1) ++at;
    if (at == two.samples[0].obs.size()) continue;
    bad.samples[0].obs[at].u += 20;
    without.samples[0].obs.erase(without.samples[0].obs.begin() + static_cast<std::ptrdiff_t>(at));
    ++checked;
    RefitModules which;
    which.cameras = {1};
    LearnSummary sum;
    const double floor = evaluate(bumped, test).overall.mean;
    const double r_bad = evaluate(refit(truth, bad, which, LearnOptions(), &sum), test).overall.mean / floor;
    const double r_without = evaluate(refit(truth, without, which, LearnOptions()), test).overall.mean / floor;
    EXPECT_EQ(sum.rejected, 1u) << "seed " << seed;
    EXPECT_NEAR(r_bad, r_without, 1e-3 * r_without) << "seed " << seed;
  }
  EXPECT_GE(checked, 6);
}

// A new marker of three square tags (a marker cube's faces), refitted from 5 samples in which
// one corner is never detected: its square places it (the other three fix the fourth), its
// predictions are as good as its tag-mates', and every tag stays square. Without the squares
// the same corner cannot be placed, and the refit says so.
TEST(Refit, ACornerNeverSeenIsPlacedByItsSquare) {
  SynthOptions o;
  o.marker_cube = true;
  o.seed = 61;
  const Case c = makeCase(o, 50);
  const Model learned = learn(c.train, LearnOptions());
  std::mt19937_64 rng(62);
  const Eigen::VectorXd home = synthHome(c.truth, o);
  const WorldChange change = randomChange(ChangeKind::marker_swapped, c.truth, home, rng);
  std::vector<char> present;
  const Model changed = applyChange(c.truth, change, present);
  Dataset fresh = synthDataset(changed, home, o, 5, rng, present);
  const Dataset test = synthDataset(changed, home, o, 100, rng, present);
  ASSERT_EQ(fresh.squares.size(), 6u) << "the old marker's 3 tags and the new one's";
  // the new corner most often seen, taken out of the new samples
  std::vector<int> seen(changed.numFeatures(), 0);
  for (const Sample& smp : fresh.samples)
    for (const Observation& ob : smp.obs) ++seen[ob.feature];
  const int hidden = static_cast<int>(std::max_element(seen.begin() + 12, seen.end()) - seen.begin());
  ASSERT_GT(seen[hidden], 3);
  for (Sample& smp : fresh.samples)
    smp.obs.erase(std::remove_if(smp.obs.begin(), smp.obs.end(), [&](const Observation& ob) { return ob.feature == hidden; }),
                  smp.obs.end());
  const Evaluation floor = evaluate(changed, test);
  LearnSummary sum;
  const Model m = refit(learned, fresh, RefitModules{}, LearnOptions(), &sum);
  EXPECT_TRUE(std::find(sum.unplaced_features.begin(), sum.unplaced_features.end(), hidden) ==
              sum.unplaced_features.end());
  const Evaluation ev = evaluate(m, test);
  ASSERT_GT(ev.per_feature[hidden].count, 20u);
  const Square& tag = fresh.squares[(hidden - 12) / 4 + 3];
  double mates = 0;
  for (int j : tag) mates = std::max(mates, j == hidden ? 0.0 : ev.per_feature[j].mean / floor.per_feature[j].mean);
  // the hidden corner is its three mates' parallelogram: its error is theirs, about
  const double hidden_ratio = ev.per_feature[hidden].mean / floor.per_feature[hidden].mean;
  EXPECT_LE(hidden_ratio, std::max(1.5, 1.5 * mates)) << "mates up to " << mates;
  for (int t = 3; t < 6; ++t) {
    Vec3 p[4];
    for (int k = 0; k < 4; ++k) p[k] = m.features.col(fresh.squares[t][k]);
    EXPECT_LT(detail::squareShape(p).norm(), 2e-3) << "new tag " << t - 3;  // measured 2e-4; loose 0.09-1.9
  }
  // the same samples without the squares: the hidden corner has no detection to place it
  Dataset loose = fresh;
  loose.squares.clear();
  LearnSummary sum2;
  const Model without = refit(learned, loose, RefitModules{}, LearnOptions(), &sum2);
  const Dataset others = withoutFeatures(test, {hidden});
  const double with_ratio = evaluate(m, others).overall.mean / evaluate(changed, others).overall.mean;
  const double without_ratio = evaluate(without, others).overall.mean / evaluate(changed, others).overall.mean;
  EXPECT_LE(with_ratio, 1.5);  // measured 1.25, and 2.5 without the squares
  EXPECT_LT(with_ratio, without_ratio);
  EXPECT_TRUE(std::find(sum2.unplaced_features.begin(), sum2.unplaced_features.end(), hidden) !=
              sum2.unplaced_features.end());
}

// A new marker refitted from 2 samples in which half of its features are never detected (on the
// far side, say): those are marked unplaced and judged apart, and the others are placed as well
// as 2 samples allow (the target for a new marker from 2 samples: 1.5x the floor). The
// features that cannot be placed do not count against the data: before 2026-12-25 their unknowns
// did, and every one of these refits was refused ("24 useful detections for 36 unknowns").
TEST(Refit, NewFeaturesNeverSeenDoNotCountAgainstTheOthers) {
  int checked = 0;
  double total = 0;
  for (int seed = 71; seed < 77; ++seed) {
    SwappedMarker w = swappedMarker(seed, seed + 100);
    const Model& truth = w.truth;
    const Model& changed = w.changed;
    Dataset two = w.samples(2);
    const Dataset test = w.samples(100);
    const int f0 = w.f0;
    std::vector<int> hidden;
    for (int j = f0; j < changed.numFeatures(); j += 2) hidden.push_back(j);
    for (Sample& smp : two.samples)
      smp.obs.erase(std::remove_if(smp.obs.begin(), smp.obs.end(),
                                   [&](const Observation& ob) { return ob.feature >= f0 && (ob.feature - f0) % 2 == 0; }),
                    smp.obs.end());
    std::vector<int> views(changed.numFeatures(), 0);
    for (const Sample& smp : two.samples)
      for (const Observation& ob : smp.obs) ++views[ob.feature];
    LearnSummary sum;
    const Model m = refit(truth, two, RefitModules{}, LearnOptions(), &sum);
    std::vector<int> expected = hidden;  // and any other new feature seen only once
    for (int j = f0 + 1; j < changed.numFeatures(); j += 2)
      if (views[j] <= 1) expected.push_back(j);
    std::sort(expected.begin(), expected.end());
    std::vector<int> unplaced = sum.unplaced_features;
    std::sort(unplaced.begin(), unplaced.end());
    EXPECT_EQ(unplaced, expected) << "seed " << seed;
    const Dataset placed = withoutFeatures(test, unplaced);
    const double ratio = evaluate(m, placed).overall.mean / evaluate(changed, placed).overall.mean;
    EXPECT_LE(ratio, 2.0) << "seed " << seed;  // one seed's 2 samples: the mean is the target
    total += ratio;
    ++checked;
  }
  ASSERT_EQ(checked, 6);
  EXPECT_LE(total / checked, 1.5);
  // every new feature detected once at most: nothing can be placed, and the refit says so
  SwappedMarker w = swappedMarker(71, 171);
  Dataset once = w.samples(2);
  std::vector<char> had(w.changed.numFeatures(), 0);
  for (Sample& smp : once.samples)
    smp.obs.erase(std::remove_if(smp.obs.begin(), smp.obs.end(), [&](const Observation& ob) { return had[ob.feature]++ > 0; }),
                  smp.obs.end());
  try {
    refit(w.truth, once, RefitModules{}, LearnOptions());
    FAIL() << "a new marker refitted from one detection of each feature";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("none of the 12 new features is detected twice"), std::string::npos) << e.what();
  }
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
  // a forecast asked at configurations of another arm
  RefitModules cam;
  cam.cameras = {0};
  RefitForecast at;
  at.at = {Eigen::VectorXd::Zero(learned.dof() + 1)};
  try {
    refit(learned, c.test, cam, LearnOptions(), nullptr, at);
    FAIL() << "a forecast at configurations of the wrong size";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("forecast configuration has 7 joints"), std::string::npos) << e.what();
  }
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

// The arm held still while a new marker is watched (4 frames of one pose, one camera): every
// new feature is seen 4 times, all along one ray, and its depth is noise. Before 2026-12-25 the
// linear triangulation placed each anywhere on its ray and the refit returned a model 3,700 to
// 35,000 times the floor on new poses without a word; now it refuses and says why.
TEST(Refit, ANewMarkerSeenFromOneViewpointIsRefused) {
  for (int seed = 71; seed < 75; ++seed) {
    SwappedMarker w = swappedMarker(seed, seed + 100);
    Dataset still = w.samples(1);
    still.samples[0].obs.erase(std::remove_if(still.samples[0].obs.begin(), still.samples[0].obs.end(),
                                              [](const Observation& ob) { return ob.camera != 0; }),
                               still.samples[0].obs.end());
    std::normal_distribution<double> noise(0, w.o.noise_px);
    for (int r = 1; r < 4; ++r) {
      still.samples.push_back(still.samples[0]);
      for (Observation& ob : still.samples.back().obs) {
        ob.u += noise(w.rng);
        ob.v += noise(w.rng);
      }
    }
    try {
      refit(w.truth, still, RefitModules{}, LearnOptions());
      ADD_FAILURE() << "seed " << seed << ": a new marker refitted from one viewpoint";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("seen from one viewpoint only"), std::string::npos) << e.what();
    }
  }
}

// Half of a new marker's features seen from two poses, the other half only in one camera of one
// pose and again in a frame of that pose: the second half is marked unplaced (judged apart, left
// out of servoing) and the first is placed as two samples allow.
TEST(Refit, NewFeaturesSeenFromOneViewpointAreMarkedUnplaced) {
  int checked = 0;
  double total = 0;
  for (int seed = 71; seed < 77; ++seed) {
    SwappedMarker w = swappedMarker(seed, seed + 100);
    const Model& truth = w.truth;
    const Model& changed = w.changed;
    Dataset two = w.samples(2);
    const Dataset test = w.samples(100);
    const int f0 = w.f0;
    auto odd = [&](int j) { return j >= f0 && (j - f0) % 2 == 1; };
    // the odd new features: only camera 0's detections in the first sample, and a second frame
    // of that pose with them alone
    Sample again = two.samples[0];
    again.obs.erase(std::remove_if(again.obs.begin(), again.obs.end(),
                                   [&](const Observation& ob) { return !odd(ob.feature) || ob.camera != 0; }),
                    again.obs.end());
    std::normal_distribution<double> noise(0, w.o.noise_px);
    for (Observation& ob : again.obs) {
      ob.u += noise(w.rng);
      ob.v += noise(w.rng);
    }
    for (std::size_t k = 0; k < two.samples.size(); ++k) {
      std::vector<Observation>& obs = two.samples[k].obs;
      obs.erase(std::remove_if(obs.begin(), obs.end(),
                               [&](const Observation& ob) { return odd(ob.feature) && (k > 0 || ob.camera != 0); }),
                obs.end());
    }
    std::vector<int> twice;  // the odd features seen in both frames of that pose
    for (const Observation& ob : again.obs) twice.push_back(ob.feature);
    if (twice.empty()) continue;
    const Dataset without = two;  // those seen once only
    two.samples.push_back(again);
    std::sort(twice.begin(), twice.end());
    LearnSummary sum;
    const Model m = refit(truth, two, RefitModules{}, LearnOptions(), &sum);
    std::vector<int> unplaced = sum.unplaced_features;
    std::sort(unplaced.begin(), unplaced.end());
    for (int j : twice)
      EXPECT_TRUE(std::binary_search(unplaced.begin(), unplaced.end(), j))
          << "seed " << seed << ": feature " << j << ", seen from one viewpoint, was placed";
    for (int j : unplaced) EXPECT_TRUE(odd(j)) << "seed " << seed << ": feature " << j << " left unplaced";
    // the frame from the same viewpoint neither helps nor harms the features placed
    const Model m1 = refit(truth, without, RefitModules{}, LearnOptions());
    const Dataset placed = withoutFeatures(test, unplaced);
    const double floor = evaluate(changed, placed).overall.mean;
    const double ratio = evaluate(m, placed).overall.mean / floor;
    EXPECT_NEAR(ratio, evaluate(m1, placed).overall.mean / floor, 0.01) << "seed " << seed;
    EXPECT_LE(ratio, 3.0) << "seed " << seed;  // one seed's 2 samples (measured 1.21-2.16): the mean is the target
    total += ratio;
    ++checked;
  }
  ASSERT_GE(checked, 4);
  EXPECT_LE(total / checked, 1.5);  // measured 1.41
}

}  // namespace
}  // namespace dvs
