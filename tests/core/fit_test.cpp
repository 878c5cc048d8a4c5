// The pieces learn and refit share (src/dvs/fit.hpp): the gauge and the parameter map, stage
// C's gradient, outlier rejection, a camera placed by resection from the model, and the
// training summary.
#include <gtest/gtest.h>

#include <random>

#include "dvs/fit.hpp"
#include "dvs/synth.hpp"
#include "gradient_check.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

using namespace detail;

TEST(Fit, TheGaugeHoldsJointOnesOffsetsTheLastLinkAndTheReferenceCamera) {
  SynthOptions o;
  Model m;
  std::mt19937_64 rng(1);
  m = synthModel(o, rng);
  const int n = m.dof();
  int held = 0;
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 4; ++a) held += dhFixedByGauge(i, a, n);
  EXPECT_EQ(held, 2 + 4);  // theta_offset and d of joint 1, the whole last link
  const Gauge g = startGauge(m, 0, 400);
  const ParamMap pm = ParamMap::make(m, g, true, true, true);
  // free: base (6) + DH (4n - 6) + features (3M) + cameras (10 each, but the reference's pose)
  const int expect = 6 + (4 * n - held) + 3 * m.numFeatures() + 10 * m.numCameras() - 6;
  EXPECT_EQ(pm.free, expect);
  const Eigen::VectorXd full = m.toParams();
  Eigen::VectorXd back = Eigen::VectorXd::Zero(full.size());
  pm.scatter(pm.gather(full), back);
  for (int i = 0; i < full.size(); ++i) EXPECT_EQ(back[i], pm.index[i] >= 0 ? full[i] : 0.0) << i;
  EXPECT_DOUBLE_EQ(g.feature_ms, featureMs(m.features));
  EXPECT_DOUBLE_EQ(g.weight, 10.0 * std::sqrt(400.0));
}

TEST(Fit, StageCGradientIsTheDerivativeOfItsCost) {
  SynthOptions o;
  o.seed = 2;
  o.noise_px = 0.5;
  Model truth;
  const Dataset d = test::synthTraining(o, 10, truth);
  Observations ob(d);
  const Gauge g = startGauge(truth, 0, ob.numActive());
  const ParamMap pm = ParamMap::make(truth, g, true, true, true);
  const StageC C(d, ob.active, ob.off, truth, pm, g, true);
  const Eigen::VectorXd x = pm.gather(truth.toParams());
  EXPECT_TRUE(test::costGradientMatches("stage C (fit.hpp)", C, x));
  // modelAt(gather(model)) is the model
  EXPECT_EQ(C.modelAt(x).toParams(), truth.toParams());
}

// A square tag's shape residual is zero for a square of any size and pose, and not for a
// rectangle, a rhombus, a bent square or corners out of order; its terms' gradient is the
// derivative of their cost.
TEST(Fit, SquareShapeIsZeroExactlyForSquares) {
  const Mat3 R = rotationFromVector(Vec3(0.3, -1.1, 0.7));
  const Vec3 t(0.2, -0.1, 0.5);
  auto corners = [&](double sx, double sy, double bend, Vec3 p[4]) {
    const double u[4] = {-1, 1, 1, -1}, v[4] = {-1, -1, 1, 1};
    for (int c = 0; c < 4; ++c) p[c] = t + R * Vec3(sx * u[c], sy * v[c], c == 2 ? bend : 0.0);
  };
  Vec3 p[4];
  for (double size : {0.001, 0.025, 3.0}) {
    corners(size, size, 0, p);
    EXPECT_LT(squareShape(p).norm(), 1e-12) << "a square of half-side " << size;
  }
  corners(0.025, 0.026, 0, p);
  EXPECT_GT(squareShape(p).norm(), 0.02) << "a rectangle 4% longer than wide";
  corners(0.025, 0.025, 0.001, p);
  EXPECT_GT(squareShape(p).norm(), 0.01) << "one corner 1 mm out of the plane";
  const double a = 0.05;  // a rhombus: sides equal, diagonals not
  p[0] = Vec3(-a, 0, 0), p[1] = Vec3(0, -1.1 * a, 0), p[2] = Vec3(a, 0, 0), p[3] = Vec3(0, 1.1 * a, 0);
  EXPECT_GT(squareShape(p).norm(), 0.05) << "a rhombus";
  corners(0.025, 0.025, 0, p);
  std::swap(p[1], p[2]);
  EXPECT_GT(squareShape(p).norm(), 0.5) << "the corners not in order around the square";

  // the terms as a problem of 4 free corners (12 parameters), two squares sharing no corner
  struct Squares : LsqProblem {
    std::vector<Square> sq{{0, 1, 2, 3}, {4, 5, 6, 7}};
    int numParams() const override { return 24; }
    void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
      Eigen::Matrix3Xd F(3, 8);
      std::vector<int> first(8);
      for (int j = 0; j < 8; ++j) F.col(j) = x.segment<3>(3 * j), first[j] = 3 * j;
      F.col(5) = Vec3(0.01, 0.02, 0.03), first[5] = -1;  // one corner fixed
      addSquareTerms(sq, F, first, 300.0, acc);
    }
  } problem;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> N(0, 0.05);
  Eigen::VectorXd x(24);
  for (int i = 0; i < 24; ++i) x[i] = N(rng);
  EXPECT_TRUE(test::costGradientMatches("square terms", problem, x));
}

TEST(Fit, OutliersAreSetAsideAndAFeatureMostlyWrongStaysIn) {
  SynthOptions o;
  o.seed = 3;
  o.noise_px = 0.3;
  o.drop_rate = 0;
  Model truth;
  Dataset d = test::synthTraining(o, 40, truth);
  // ten detections of scattered features 25 px off, and every detection of feature 5 3 px off
  std::vector<std::size_t> wrong;
  Observations ob0(d);
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      Observation& x = d.samples[k].obs[a];
      if (x.feature == 5) x.u += 3.0;
      else if (k % 4 == 0 && a == 0) {
        x.u += 25.0;
        wrong.push_back(ob0.off[k] + a);
      }
    }
  ASSERT_EQ(wrong.size(), 10u);
  Observations ob(d);
  LearnOptions lo;
  double thr = 0, sigma = 0;
  const std::size_t changed = rejectOutliers(ob, truth, lo, &thr, &sigma);
  EXPECT_EQ(changed, wrong.size());
  for (std::size_t i : wrong) EXPECT_FALSE(ob.active[i]) << i;
  EXPECT_EQ(ob.numActive(), d.numObservations() - wrong.size());  // feature 5's are all still in
  EXPECT_NEAR(sigma, 0.3, 0.05);                                   // the median radius of the noise
  EXPECT_NEAR(thr, std::max(lo.outlier_px, 4.5 * 1.1774 * sigma), 1e-12);

  LearnSummary sum;
  summarizeTraining(ob, truth, sum);
  EXPECT_EQ(sum.observations, d.numObservations());
  EXPECT_EQ(sum.rejected, wrong.size());
  EXPECT_EQ(sum.rejected_samples.size(), wrong.size());  // one per sample
  EXPECT_GT(sum.train_mean_px, 0.3);  // the noise (0.38 px mean) and feature 5's 3 px
  EXPECT_LT(sum.train_mean_px, 1.0);
}

TEST(Fit, ACameraIsPlacedByResectionFromTheModel) {
  SynthOptions o;
  o.seed = 4;
  o.noise_px = 0;
  Model truth;
  const Dataset d = test::synthTraining(o, 20, truth);
  Observations ob(d);
  Model m = truth;
  m.cameras[1] = guessCamera(CameraInfo{truth.cameras[1].name, truth.cameras[1].width, truth.cameras[1].height}, 300);
  EXPECT_DOUBLE_EQ(m.cameras[1].cx, 0.5 * truth.cameras[1].width - 0.5);
  EXPECT_EQ(m.cameras[1].extrinsics, Vec6::Zero());
  ASSERT_TRUE(resectFromModel(ob, 1, m));
  // exact data: the camera comes back, its focal lengths made one (their mean)
  const double f = 0.5 * (truth.cameras[1].fx + truth.cameras[1].fy);
  ASSERT_NE(truth.cameras[1].fx, truth.cameras[1].fy);
  EXPECT_NEAR(m.cameras[1].fx, f, 1e-6 * f);
  EXPECT_EQ(m.cameras[1].fy, m.cameras[1].fx);
  EXPECT_NEAR(m.cameras[1].cx, truth.cameras[1].cx, 1e-4);
  EXPECT_LT((m.cameras[1].extrinsics - truth.cameras[1].extrinsics).norm(), 1e-7);
  // too few points (one feature in one sample): the model is left as it was
  Dataset few = d;
  few.samples.resize(1);
  const Observations obf(few);
  std::vector<char> one(d.features, 0);
  one[0] = 1;
  m.cameras[1].fx = 123;
  EXPECT_FALSE(resectFromModel(obf, 1, m, one));
  EXPECT_EQ(m.cameras[1].fx, 123);
}

}  // namespace
}  // namespace dvs
