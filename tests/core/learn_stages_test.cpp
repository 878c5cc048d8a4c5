// The learner's stages as least-squares problems (src/dvs/learn_stages.hpp): the gradient each
// one accumulates is the derivative of its cost (central differences, jacobian_checker.hpp),
// the chain parametrisation gives back the model it started from, and a stage run from a
// perturbed start on noise-free data ends at zero cost.
#include <gtest/gtest.h>

#include <random>

#include "dvs/learn_stages.hpp"
#include "dvs/synth.hpp"
#include "gradient_check.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

using detail::ChainProblem;
using detail::PoseProblem;
using detail::StageA;

Dataset noiseFree(int samples, Model& truth, double noise_px = 0.0) {
  SynthOptions o;
  o.seed = 5;
  o.noise_px = noise_px;
  o.drop_rate = 0.0;
  return test::synthTraining(o, samples, truth);
}

// Every camera intrinsic, extrinsic and feature moved a little: residuals of a few pixels.
Model perturbed(const Model& m, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Model p = m;
  for (std::size_t c = 0; c < p.cameras.size(); ++c) {
    Camera& k = p.cameras[c];
    k.fx += 5 * n(rng);
    k.fy += 5 * n(rng);
    k.cx += 3 * n(rng);
    k.cy += 3 * n(rng);
    if (c > 0)
      for (int i = 0; i < 6; ++i) k.extrinsics[i] += 2e-3 * n(rng);
  }
  for (int j = 0; j < p.numFeatures(); ++j)
    for (int i = 0; i < 3; ++i) p.features(i, j) += 2e-3 * n(rng);
  for (int i = 0; i < p.dh.rows(); ++i)
    for (int k = 0; k < 4; ++k) p.dh(i, k) += 1e-3 * n(rng);
  return p;
}

std::vector<Vec6> posesOf(const Model& m, const Dataset& d, const std::vector<int>& samples) {
  Workspace ws(m);
  std::vector<Vec6> poses;
  for (int k : samples) {
    forward(m, d.samples[k].q, ws);
    poses.push_back(isoToPose(endEffector(ws)));
  }
  return poses;
}

TEST(LearnStages, StageAGradientIsTheDerivativeOfItsCost) {
  Model truth;
  const Dataset d = noiseFree(8, truth);
  detail::Observations ob(d);
  std::vector<int> samples(d.samples.size());
  for (std::size_t k = 0; k < samples.size(); ++k) samples[k] = static_cast<int>(k);
  const Model start = perturbed(truth, 11);
  const detail::Gauge g = detail::startGauge(start, 0, ob.numActive());
  StageA A(d, ob.active, ob.off, samples, g, start);
  std::vector<Vec6> poses = posesOf(start, d, samples);
  for (Vec6& p : poses) p.tail<3>() += Vec3(1e-3, -2e-3, 1e-3);
  const Eigen::VectorXd x = A.pack(start, poses);
  ASSERT_GT(evaluateCost(A, x, 1e9), 1.0);  // the start is off: the check sees real residuals
  EXPECT_TRUE(test::costGradientMatches("stage A", A, x));
}

TEST(LearnStages, PoseProblemGradientIsTheDerivativeOfItsCost) {
  Model truth;
  const Dataset d = noiseFree(3, truth);
  detail::Observations ob(d);
  std::vector<Iso3> cTw;
  for (const Camera& c : truth.cameras) cTw.push_back(poseToIso(c.extrinsics));
  PoseProblem P(d.samples[1].obs, ob.active, ob.off[1], truth, cTw);
  Eigen::VectorXd x = posesOf(truth, d, {1})[0];
  EXPECT_LT(evaluateCost(P, x, 1e9), 1e-16);  // noise-free: the true pose explains the pixels
  x += (Eigen::VectorXd(6) << 2e-3, -1e-3, 3e-3, 1e-2, -2e-2, 1e-2).finished();
  EXPECT_TRUE(test::costGradientMatches("pose", P, x));
}

TEST(LearnStages, ChainProblemGradientsWithAndWithoutALens) {
  Model truth;
  const Dataset d = noiseFree(10, truth);
  detail::Observations ob(d);
  const Model start = perturbed(truth, 12);
  const detail::Gauge g = detail::startGauge(start, 0, ob.numActive());
  ChainProblem::Free free;
  ChainProblem C(d, ob.active, ob.off, start, free, g, true);
  EXPECT_TRUE(test::costGradientMatches("stage C", C, C.start()));
  free.distortion = {0, 1};  // camera 1's lens free, at zero distortion
  ChainProblem L(d, ob.active, ob.off, start, free, g, true);
  EXPECT_EQ(L.numParams(), C.numParams() + 4);
  EXPECT_TRUE(test::costGradientMatches("stage C with a lens", L, L.start()));
}

TEST(LearnStages, ChainParametrisationGivesBackItsModel) {
  Model truth;
  const Dataset d = noiseFree(10, truth);
  detail::Observations ob(d);
  const detail::Gauge g = detail::startGauge(truth, 0, ob.numActive());
  ChainProblem C(d, ob.active, ob.off, truth, ChainProblem::Free{}, g, true);
  const Model back = C.modelAt(C.start());
  Workspace wa(truth), wb(back);
  for (const Sample& s : d.samples) {
    forward(truth, s.q, wa);
    forward(back, s.q, wb);
    for (const Observation& o : s.obs) {
      Vec2 a, b;
      ASSERT_TRUE(project(truth, wa, o.camera, o.feature, a));
      ASSERT_TRUE(project(back, wb, o.camera, o.feature, b));
      EXPECT_LT((a - b).norm(), 1e-6);  // the format's round-trip bound
    }
  }
}

TEST(LearnStages, StageCFromAPerturbedStartReachesZeroOnExactData) {
  Model truth;
  const Dataset d = noiseFree(30, truth);
  detail::Observations ob(d);
  const Model start = perturbed(truth, 13);
  const detail::Gauge g = detail::startGauge(start, 0, ob.numActive());
  ChainProblem C(d, ob.active, ob.off, start, ChainProblem::Free{}, g, true);
  Eigen::VectorXd x = C.start();
  LearnOptions lo;
  const detail::Reporter rep(lo);
  detail::StagePlan plan;
  plan.lm_iterations = 200;
  const StageSummary s = detail::runStage("C", C, x, lo, 2.0, ob.numActive(), rep, plan);
  EXPECT_GT(s.cost_before, 1.0);    // a few pixels off per observation
  EXPECT_LT(s.cost_after, 1e-12);   // squared pixels per observation: exact data, exact answer
  EXPECT_GT(s.iterations, 1);
}

}  // namespace
}  // namespace dvs
