// Planning new samples (plan.hpp): the order is a permutation, deterministic, refuses what it
// cannot plan for; candidates where the module is out of every image come last; and the planned
// pair determines a moved camera better than the babbled pairs do on average (the outcome
// adaptation_test checks over seeds).
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "dvs/evaluate.hpp"
#include "dvs/plan.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"

namespace dvs {
namespace {

struct PlanCase {
  SynthOptions so;
  Model truth;
  Eigen::VectorXd home;
  std::vector<Eigen::VectorXd> candidates;
  explicit PlanCase(std::uint64_t seed, int n = 30) {
    so.seed = seed;
    std::mt19937_64 rng(seed);
    truth = synthModel(so, rng);
    home = synthHome(truth, so);
    for (const Sample& s : synthDataset(truth, home, so, n, rng).samples) candidates.push_back(s.q);
  }
};

TEST(Plan, OrderIsADeterministicPermutation) {
  const PlanCase w(3);
  PlanTarget t;
  t.modules.cameras = {1};
  const std::vector<int> a = planSamples(w.truth, w.candidates, t);
  ASSERT_EQ(a.size(), w.candidates.size());
  std::vector<int> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  std::vector<int> all(w.candidates.size());
  std::iota(all.begin(), all.end(), 0);
  EXPECT_EQ(sorted, all);
  EXPECT_EQ(planSamples(w.truth, w.candidates, t), a);
  const std::vector<int> first = planSamples(w.truth, w.candidates, t, 5);
  EXPECT_EQ(first, std::vector<int>(a.begin(), a.begin() + 5)) << "the order is not nested";
  for (bool structure : {false, true}) {
    PlanTarget k;
    k.modules.kinematics = true;
    k.modules.structure = structure;
    EXPECT_EQ(planSamples(w.truth, w.candidates, k, 4).size(), 4u);
  }
}

TEST(Plan, RefusesWhatItCannotPlanFor) {
  const PlanCase w(4, 5);
  PlanTarget none;
  EXPECT_THROW(planSamples(w.truth, w.candidates, none), std::invalid_argument);
  PlanTarget bad_camera;
  bad_camera.modules.cameras = {w.truth.numCameras()};
  EXPECT_THROW(planSamples(w.truth, w.candidates, bad_camera), std::invalid_argument);
  PlanTarget bad_feature;
  bad_feature.modules.structure = true;
  bad_feature.features = {w.truth.numFeatures()};
  EXPECT_THROW(planSamples(w.truth, w.candidates, bad_feature), std::invalid_argument);
  PlanTarget ok;
  ok.modules.cameras = {0};
  std::vector<Eigen::VectorXd> short_q = w.candidates;
  short_q[2] = Eigen::VectorXd::Zero(w.truth.dof() - 1);
  try {
    planSamples(w.truth, short_q, ok);
    FAIL() << "a candidate with too few joints was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("candidate 2"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(planSamples(w.truth, {}, ok).empty());
}

// Candidates where the module is in no image carry no information and keep their given order
// after the others: here camera 0's principal point is moved so far that nothing is in its image.
TEST(Plan, CandidatesThatSeeNothingComeLastInTheirOrder) {
  const PlanCase w(5, 12);
  Model blind = w.truth;
  blind.cameras[0].cx += 1e5;
  PlanTarget t;
  t.modules.cameras = {0};
  std::vector<int> given(w.candidates.size());
  std::iota(given.begin(), given.end(), 0);
  EXPECT_EQ(planSamples(blind, w.candidates, t), given);
  t.modules.cameras = {0, 1};  // camera 1 still sees: its candidates are planned
  EXPECT_NE(planSamples(blind, w.candidates, t), given);
}

// On the true model with noisy pixels, a moved camera refitted from the planned pair is closer
// to the truth on held-out samples than from a babbled pair (every pair of the first 8
// candidates, on average), summed over seeds.
TEST(Plan, PlannedPairDeterminesAMovedCameraBetterThanBabbledPairs) {
  double planned = 0, babbled = 0;
  for (std::uint64_t seed = 21; seed < 29; ++seed) {
    const PlanCase w(seed, 1);
    std::mt19937_64 rng(seed + 100);
    const WorldChange ch = randomChange(ChangeKind::camera_moved, w.truth, w.home, rng);
    std::vector<char> present;
    const Model changed = applyChange(w.truth, ch, present);
    const Dataset cand = synthDataset(changed, w.home, w.so, 30, rng);
    const Dataset test = synthDataset(changed, w.home, w.so, 60, rng);
    std::vector<Eigen::VectorXd> qs;
    for (const Sample& s : cand.samples) qs.push_back(s.q);
    PlanTarget t;
    t.modules.cameras = {ch.camera};
    const std::vector<int> order = planSamples(w.truth, qs, t, 2);
    RefitModules which;
    which.cameras = {ch.camera};
    auto fitted = [&](int a, int b) {
      Dataset d = cand;
      d.samples = {cand.samples[a], cand.samples[b]};
      return evaluate(refit(w.truth, d, which, LearnOptions()), test).overall.mean /
             evaluate(changed, test).overall.mean;
    };
    planned += fitted(order[0], order[1]);
    double sum = 0;
    int pairs = 0;
    for (int a = 0; a < 8; ++a)
      for (int b = a + 1; b < 8; ++b, ++pairs) sum += fitted(a, b);
    babbled += sum / pairs;
  }
  EXPECT_LT(planned, babbled) << "sums of the ratios over 8 seeds";
}

}  // namespace
}  // namespace dvs
