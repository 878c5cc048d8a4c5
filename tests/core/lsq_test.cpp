// The robust least squares shared by learning and inference (src/dvs/lsq.hpp): the Huber
// cost and its gradient and Gauss-Newton matrix, and both minimisers on a problem whose answer
// is known: a circle fitted to noisy points, some of them wrong.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dvs/lsq.hpp"

namespace dvs {
namespace {

TEST(Accumulator, HuberCostGradientAndNormalMatrix) {
  Accumulator acc(3, /*delta=*/2.0, true);
  const double r_in[2] = {1.0, 1.0};  // |r|^2 = 2 <= delta^2: quadratic
  const double J[4] = {1, 0, 0, 2};   // column-major 2 x 2 (params 0 and 2)
  const int idx[2] = {0, 2};
  acc.add(r_in, 2, J, idx, 2);
  EXPECT_DOUBLE_EQ(acc.cost, 2.0);
  EXPECT_DOUBLE_EQ(acc.gradient[0], 2.0 * 1.0);  // 2 J^T r
  EXPECT_DOUBLE_EQ(acc.gradient[2], 2.0 * 2.0);
  EXPECT_DOUBLE_EQ(acc.normal(2, 2), 4.0);
  acc.reset();
  const double r_out[2] = {3.0, 4.0};  // |r| = 5 > delta: 2 delta |r| - delta^2, weight delta/|r|
  acc.add(r_out, 2, J, idx, 2);
  EXPECT_DOUBLE_EQ(acc.cost, 2 * 2.0 * 5.0 - 4.0);
  EXPECT_DOUBLE_EQ(acc.gradient[0], 2.0 * (2.0 / 5.0) * 3.0);
  EXPECT_DOUBLE_EQ(acc.gradient[1], 0.0);  // not in the block
  const int fixed[2] = {-1, 2};             // a fixed parameter is skipped
  acc.reset();
  acc.add(r_in, 2, J, fixed, 2);
  EXPECT_DOUBLE_EQ(acc.gradient[0], 0.0);
}

/// Points near a circle (centre x[0..1], radius x[2]); residual = distance to the circle.
class CircleFit : public LsqProblem {
 public:
  std::vector<Eigen::Vector2d> pts;
  int numParams() const override { return 3; }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    const int idx[3] = {0, 1, 2};
    for (const Eigen::Vector2d& p : pts) {
      const Eigen::Vector2d d = p - x.head<2>();
      const double n = d.norm(), r = n - x[2];
      const double J[3] = {-d.x() / n, -d.y() / n, -1.0};
      acc.add(&r, 1, J, idx, 3);
    }
  }
};

CircleFit noisyCircle(double noise, double outlier_rate, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> N(0.0, noise);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  CircleFit f;
  for (int k = 0; k < 200; ++k) {
    const double a = 2 * M_PI * U(rng);
    double rad = 3.0 + N(rng);
    if (U(rng) < outlier_rate) rad += 2.0 + 3.0 * U(rng);  // a wrong point, far outside
    f.pts.emplace_back(1.0 + rad * std::cos(a), -2.0 + rad * std::sin(a));
  }
  return f;
}

TEST(Minimize, LmAndLbfgsFindTheCircleThroughOutliers) {
  const CircleFit f = noisyCircle(0.01, 0.1, 5);
  for (int method = 0; method < 2; ++method) {
    Eigen::VectorXd x(3);
    x << 0.5, -1.5, 2.0;
    MinimizeOptions o;
    o.huber_delta = 0.03;  // three noise sigmas
    o.max_iterations = 300;
    const MinimizeResult r = method == 0 ? minimizeLm(f, x, o) : minimizeLbfgs(f, x, o);
    EXPECT_LT(r.cost_after, r.cost_before);
    // 180 good points of 1 cm noise: the centre and radius to a few mm despite 10% wrong points
    EXPECT_NEAR(x[0], 1.0, 0.005) << method;
    EXPECT_NEAR(x[1], -2.0, 0.005) << method;
    EXPECT_NEAR(x[2], 3.0, 0.005) << method;
  }
}

TEST(Minimize, LmOnExactDataConvergesToTheAnswer) {
  const CircleFit f = noisyCircle(0.0, 0.0, 6);
  Eigen::VectorXd x(3);
  x << 0.0, 0.0, 1.0;
  MinimizeOptions o;
  o.max_iterations = 200;
  minimizeLm(f, x, o);
  EXPECT_NEAR(x[0], 1.0, 1e-9);
  EXPECT_NEAR(x[1], -2.0, 1e-9);
  EXPECT_NEAR(x[2], 3.0, 1e-9);
  EXPECT_LT(evaluateCost(f, x, o.huber_delta), 1e-18);
}

}  // namespace
}  // namespace dvs
