// The robust least squares shared by learning and inference (src/dvs/lsq.hpp): the Huber
// cost and its gradient and Gauss-Newton matrix, and both minimisers on a problem whose answer
// is known: a circle fitted to noisy points, some of them wrong; Levenberg-Marquardt with the
// Schur complement over independent parameter blocks takes the same steps as the dense solve.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "dvs/lsq.hpp"

namespace dvs {
namespace {

TEST(Accumulator, HuberCostGradientAndNormalMatrix) {
  Accumulator acc(3, /*delta=*/2.0, true);
  const double r_in[2] = {1.0, 1.0};  // |r|^2 = 2 <= delta^2: quadratic
  const double J[4] = {1, 0, 0, 2};   // column-major 2 x 2 (params 0 and 2)
  const int idx[2] = {0, 2};
  acc.add(r_in, 2, J, idx, 2);
  acc.finish();
  EXPECT_DOUBLE_EQ(acc.cost, 2.0);
  EXPECT_EQ(acc.normal, acc.normal.transpose()) << "finish() leaves a symmetric matrix";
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

// Blocks of 1-3 residuals on random columns, in any order, some fixed: the accumulated
// Gauss-Newton matrix and gradient are those of the stacked Jacobian, in the dense layout and
// in the blocked one; the cost alone (evaluateCost's mode) reads no Jacobian.
TEST(Accumulator, AnyColumnOrderGivesTheStackedNormalMatrix) {
  const int n = 14, s0 = 5, bs = 3;  // parameters s0.. are in blocks of 3 (the blocked layout)
  std::mt19937_64 rng(7);
  std::normal_distribution<double> N(0, 1);
  Accumulator dense(n, 10.0, true), blocked(n, 10.0, true, s0, bs), cost_only(n, 10.0, false);
  cost_only.want_gradient = false;
  ASSERT_TRUE(blocked.blocked());
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  double cost = 0;
  for (int t = 0; t < 40; ++t) {
    const int d = 1 + t % 3;
    // columns: a few of the first s0 parameters and at most one block, shuffled, one fixed
    std::vector<int> idx;
    for (int a = 0; a < s0; ++a)
      if (N(rng) > 0) idx.push_back(a);
    const int b = s0 + bs * static_cast<int>((t * 7) % ((n - s0) / bs));
    for (int a = 0; a < bs; ++a)
      if (a != t % bs) idx.push_back(b + a);
    idx.push_back(-1);
    std::shuffle(idx.begin(), idx.end(), rng);
    const int k = static_cast<int>(idx.size());
    Eigen::MatrixXd J(d, k);
    Eigen::VectorXd r(d);
    for (int i = 0; i < d; ++i) r[i] = N(rng);
    for (int a = 0; a < k; ++a)
      for (int i = 0; i < d; ++i) J(i, a) = N(rng);
    for (Accumulator* acc : {&dense, &blocked, &cost_only}) acc->add(r.data(), d, J.data(), idx.data(), k, 1.5, false);
    Eigen::MatrixXd Jfull = Eigen::MatrixXd::Zero(d, n);
    for (int a = 0; a < k; ++a)
      if (idx[a] >= 0) Jfull.col(idx[a]) = J.col(a);
    H += 1.5 * Jfull.transpose() * Jfull;
    g += 2 * 1.5 * Jfull.transpose() * r;
    cost += 1.5 * r.squaredNorm();
  }
  dense.finish();
  blocked.finish();
  const double tol = 1e-12 * (1 + H.norm());
  EXPECT_LT((dense.normal - H).norm(), tol);
  EXPECT_LT((dense.gradient - g).norm(), tol);
  EXPECT_LT((blocked.normal - H.leftCols(s0)).norm(), tol);
  for (int c = s0; c < n; c += bs)
    EXPECT_LT((blocked.blocks.middleCols(c - s0, bs) - H.block(c, c, bs, bs)).norm(), tol) << "block at " << c;
  EXPECT_NEAR(cost_only.cost, cost, 1e-12 * cost);
  EXPECT_NEAR(dense.cost, cost, 1e-12 * cost);
  EXPECT_EQ(cost_only.gradient.norm(), 0.0);
  const double r2[2] = {1, 2}, J2[6] = {1, 2, 3, 4, 5, 6};
  cost_only.add(r2, 2, nullptr, nullptr, 5, 1.0, false);  // reads neither J nor idx
  // one parameter named twice, or two blocks coupled, is a caller's bug
  const int twice[3] = {2, 0, 2}, coupled[3] = {0, s0, s0 + bs};
  EXPECT_THROW(dense.add(r2, 2, J2, twice, 3), std::logic_error);
  EXPECT_THROW(blocked.add(r2, 2, J2, coupled, 3), std::logic_error);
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

// Residuals couple two shared parameters with one block of three: r_ki = exp(a0 t_i) b_k0 +
// a1 sin(b_k1 t_i) + b_k2 - y_ki; no residual touches two blocks.
class Blocks : public LsqProblem {
 public:
  Blocks(int blocks, std::uint64_t seed) : K_(blocks) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> N(0, 1);
    y_.resize(K_ * 8);
    for (double& v : y_) v = N(rng);
  }
  int numParams() const override { return 2 + 3 * K_; }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    for (int k = 0; k < K_; ++k)
      for (int i = 0; i < 8; ++i) {
        const double t = 0.1 * i;
        const double* b = x.data() + 2 + 3 * k;
        const double e = std::exp(x[0] * t);
        const double r = e * b[0] + x[1] * std::sin(b[1] * t) + b[2] - y_[8 * k + i];
        const double J[5] = {t * e * b[0], std::sin(b[1] * t), e, x[1] * t * std::cos(b[1] * t), 1.0};
        const int idx[5] = {0, 1, 2 + 3 * k, 3 + 3 * k, 4 + 3 * k};
        acc.add(&r, 1, J, idx, 5, 1.0, false);
      }
  }

 private:
  int K_;
  std::vector<double> y_;
};

// Stored by blocks, the Gauss-Newton matrix holds the same entries as the dense one (the first
// columns and the diagonal blocks; the rest is zero by the layout), and a residual that couples
// two blocks is refused rather than dropped.
TEST(Accumulator, BlockedMatrixHoldsTheDenseEntries) {
  const Blocks p(4, 9);
  const Eigen::VectorXd x = Eigen::VectorXd::Constant(p.numParams(), 0.2);
  Accumulator dense(p.numParams(), 2.0, true), blocked(p.numParams(), 2.0, true, 2, 3);
  ASSERT_FALSE(dense.blocked());
  ASSERT_TRUE(blocked.blocked());
  EXPECT_EQ(blocked.normal.cols(), 2);  // memory: the first columns and the blocks only
  EXPECT_EQ(blocked.blocks.size(), 3 * 12);
  p.evaluate(x, dense);
  p.evaluate(x, blocked);
  dense.finish();
  blocked.finish();
  EXPECT_EQ(blocked.cost, dense.cost);
  EXPECT_EQ(blocked.gradient, dense.gradient);
  const int n = p.numParams();
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(blocked.diagonal(i), dense.normal(i, i)) << i;
    for (int j = 0; j < 2; ++j) EXPECT_EQ(blocked.normal(i, j), dense.normal(i, j)) << i << "," << j;
  }
  for (int k = 0; k < 4; ++k)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        EXPECT_EQ(blocked.blocks(a, 3 * k + b), dense.normal(2 + 3 * k + a, 2 + 3 * k + b)) << k;
  // everything the blocked layout leaves out is zero in the dense matrix
  for (int i = 2; i < n; ++i)
    for (int j = 2; j < n; ++j)
      if ((i - 2) / 3 != (j - 2) / 3) {
        EXPECT_EQ(dense.normal(i, j), 0.0);
      }
  const double r = 1.0, J[2] = {1.0, 1.0};
  const int across[2] = {2, 5};  // parameters of blocks 0 and 1
  EXPECT_THROW(blocked.add(&r, 1, J, across, 2), std::logic_error);
  // a layout that does not split into whole blocks (12 = 14 - 2 entries in blocks of 5) is dense
  EXPECT_FALSE(Accumulator(p.numParams(), 2.0, true, 2, 5).blocked());
}

TEST(Lsq, SchurComplementStepsAsTheDenseSolve) {
  const Blocks p(6, 3);
  Eigen::VectorXd x0 = Eigen::VectorXd::Constant(p.numParams(), 0.3);
  Eigen::VectorXd dense = x0, schur = x0;
  MinimizeOptions o;
  o.max_iterations = 30;
  const MinimizeResult rd = minimizeLm(p, dense, o);
  o.schur_start = 2;
  o.schur_block = 3;
  const MinimizeResult rs = minimizeLm(p, schur, o);
  EXPECT_LT(rd.cost_after, 0.5 * rd.cost_before);
  EXPECT_NEAR(rs.cost_after, rd.cost_after, 1e-9 * (1 + rd.cost_after));
  EXPECT_LT((schur - dense).norm(), 1e-6 * (1 + dense.norm()));
  // a layout that does not split into whole blocks falls back to the dense solve
  Eigen::VectorXd odd = x0;
  o.schur_block = 4;
  EXPECT_NEAR(minimizeLm(p, odd, o).cost_after, rd.cost_after, 1e-9 * (1 + rd.cost_after));
}

// The Rosenbrock valley, r = (10 (y - x^2), 1 - x), on the bare loop: its own normal
// equations, as the inference solvers do.
struct RosenbrockSteps {
  Eigen::Vector2d x{-1.2, 1.0}, trial, step;
  Eigen::Matrix2d N;
  Eigen::Vector2d g;
  bool refuse_all = false;
  static Eigen::Vector2d residual(const Eigen::Vector2d& v) { return {10 * (v.y() - v.x() * v.x()), 1 - v.x()}; }
  double linearize() {
    const Eigen::Vector2d r = residual(x);
    Eigen::Matrix2d J;
    J << -20 * x.x(), 10, -1, 0;
    N = J.transpose() * J;
    g = J.transpose() * r;
    return r.squaredNorm();
  }
  bool propose(double lambda) {
    Eigen::Matrix2d A = N;
    A.diagonal() += lambda * N.diagonal();
    step = -A.ldlt().solve(g);
    trial = x + step;
    return step.allFinite();
  }
  double trialCost() const { return refuse_all ? HUGE_VAL : residual(trial).squaredNorm(); }
  void accept() { x = trial; }
  double stepNorm() const { return step.norm(); }
  double xNorm() const { return x.norm(); }
};

TEST(LevenbergMarquardt, FindsTheMinimumAndSaysWhyItStopped) {
  RosenbrockSteps s;
  LmSettings o;
  o.max_iterations = 200;
  o.xtol_abs = 1e-12;
  int calls = 0;
  const LmOutcome out = levenbergMarquardt(s, o, [&](int, double) { ++calls; });
  EXPECT_EQ(out.stop, LmStop::Converged);
  EXPECT_NEAR(s.x.x(), 1.0, 1e-9);
  EXPECT_NEAR(s.x.y(), 1.0, 1e-9);
  EXPECT_LT(out.cost, 1e-20);
  EXPECT_EQ(calls, out.iterations);  // one report per iteration run, the last one included
  EXPECT_GT(out.iterations, 3);       // the valley is curved: no one-step answer from (-1.2, 1)

  RosenbrockSteps budget;
  o.max_iterations = 2;
  const LmOutcome b = levenbergMarquardt(budget, o, [](int, double) {});
  EXPECT_EQ(b.stop, LmStop::Budget);
  EXPECT_EQ(b.iterations, 2);
  EXPECT_LT(b.cost, 24.2);  // below the start, (-1.2, 1): 4.4^2 + 2.2^2 = 24.2

  RosenbrockSteps refused;
  refused.refuse_all = true;
  o.max_iterations = 50;
  const LmOutcome r = levenbergMarquardt(refused, o, [](int, double) {});
  EXPECT_EQ(r.stop, LmStop::NoDecrease);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(refused.x, Eigen::Vector2d(-1.2, 1.0));  // nothing accepted
  EXPECT_STREQ(toString(LmStop::NoDecrease), "lm: no decrease");
}

}  // namespace
}  // namespace dvs
