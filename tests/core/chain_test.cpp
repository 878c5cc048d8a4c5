// The learner's chain parametrisation of the kinematics: exact from DH, analytic Jacobians
// against finite differences, and back to DH predicting the same pixels, for parallel, nearly
// parallel and generic axes.
#include <gtest/gtest.h>

#include <random>

#include "dvs/chain.hpp"
#include "jacobian_checker.hpp"
#include "test_models.hpp"

namespace dvs {
namespace {

// UR5's table with axes 2 and 3 tilted by `tilt` radians (0: the true, exactly parallel arm).
Model tiltedUr5(double tilt, std::uint64_t seed) {
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh = test::ur5Dh();
  dh(1, 3) += tilt;
  return test::makeModel(dh, 2, 6, seed);
}

// Largest pixel distance between two models' predictions over random joints.
double maxPixelGap(const Model& a, const Model& b, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Workspace wa(a), wb(b);
  double worst = 0;
  for (int t = 0; t < 20; ++t) {
    const Eigen::VectorXd q = test::randomJoints(a.dof(), 1.5, rng);
    forward(a, q, wa);
    forward(b, q, wb);
    for (int c = 0; c < a.numCameras(); ++c)
      for (int j = 0; j < a.numFeatures(); ++j) {
        Vec2 ua, ub;
        if (project(a, wa, c, j, ua) && project(b, wb, c, j, ub)) worst = std::max(worst, (ua - ub).norm());
      }
  }
  return worst;
}

// End-effector pose of the chain at x against DH at the same joints.
Iso3 chainPose(const chain::Chain& c, const Eigen::VectorXd& x, const Eigen::VectorXd& q) {
  chain::Frames f;
  chain::forward(c, x.data(), q, f);
  return f.W.back();
}

TEST(Chain, FromDhIsExact) {
  std::mt19937_64 rng(1);
  for (const Model& m : {tiltedUr5(0, 2), test::makeModel(test::baxterDh(), 1, 4, 3),
                         test::makeModel(test::randomDh(6, rng), 1, 4, 4)}) {
    const chain::Chain c = chain::fromDh(m);
    Workspace ws(m);
    for (int t = 0; t < 5; ++t) {
      const Eigen::VectorXd q = test::randomJoints(m.dof(), 2.0, rng);
      forward(m, q, ws);
      const Iso3 T = chainPose(c, Eigen::VectorXd::Zero(c.numParams()), q);
      EXPECT_LT((T.matrix() - endEffector(ws).matrix()).norm(), 1e-12);
    }
  }
}

TEST(Chain, PointJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> N(0, 0.2);
  const Model m = tiltedUr5(0, 6);
  const chain::Chain c = chain::fromDh(m);
  const Vec3 F(0.03, -0.02, 0.08);
  for (int t = 0; t < 3; ++t) {
    const Eigen::VectorXd q = test::randomJoints(m.dof(), 2.0, rng);
    Eigen::VectorXd x(c.numParams());
    for (int i = 0; i < x.size(); ++i) x[i] = t == 0 ? 0.0 : N(rng);  // at zero and away from it
    chain::Frames f;
    chain::forward(c, x.data(), q, f);
    const Vec3 p = f.W.back() * F;
    Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, c.numParams());
    chain::pointJacobian(f, p, J);
    auto fn = [&](const Eigen::VectorXd& y, Eigen::VectorXd& out) {
      out = chainPose(c, y, q) * F;
      return true;
    };
    EXPECT_TRUE(test::jacobianMatches("d p_w / d x (chain)", fn, x, Eigen::MatrixXd(J)));
  }
}

// The 4n free entries are locally complete: the Jacobian of every feature over many joint
// configurations has full column rank (a missing or redundant direction would show).
TEST(Chain, FreeEntriesAreIndependent) {
  std::mt19937_64 rng(7);
  const Model m = tiltedUr5(0, 8);
  const chain::Chain c = chain::fromDh(m);
  const int P = c.numParams();
  Eigen::MatrixXd A(0, P);
  for (int t = 0; t < 30; ++t) {
    const Eigen::VectorXd q = test::randomJoints(m.dof(), 2.0, rng);
    chain::Frames f;
    const Eigen::VectorXd x = Eigen::VectorXd::Zero(P);
    chain::forward(c, x.data(), q, f);
    // the structure absorbs a change of the end-effector frame: compare feature pairs
    for (int j = 1; j < m.numFeatures(); ++j) {
      Eigen::Matrix<double, 3, Eigen::Dynamic> J0(3, P), Jj(3, P);
      chain::pointJacobian(f, f.W.back() * m.features.col(0), J0);
      chain::pointJacobian(f, f.W.back() * m.features.col(j), Jj);
      A.conservativeResize(A.rows() + 6, P);
      A.bottomRows(6) << J0, Jj;
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
  const Eigen::VectorXd s = svd.singularValues();
  EXPECT_GT(s[P - 1] / s[0], 1e-4) << "smallest / largest singular value " << s[P - 1] / s[0];
}

// Chain -> DH predicts the same pixels (1e-6 px) for exactly parallel, nearly parallel and
// generic axes, after a perturbation of every free entry.
TEST(Chain, BackToDhPredictsTheSamePixels) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> N(0, 1);
  struct Sub {
    Model m;
    double scale;  // of the perturbation
  };
  std::vector<Sub> cases = {{tiltedUr5(0, 10), 0}, {tiltedUr5(1e-7, 11), 0}, {tiltedUr5(0, 12), 1e-6},
                            {tiltedUr5(0, 13), 1e-3}, {tiltedUr5(0, 14), 0.1},
                            {test::makeModel(test::baxterDh(), 2, 6, 15), 0.05},
                            {test::makeModel(test::randomDh(7, rng), 2, 6, 16), 0.05}};
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const Model& m = cases[k].m;
    const chain::Chain c = chain::fromDh(m);
    Eigen::VectorXd x(c.numParams());
    for (int i = 0; i < x.size(); ++i) x[i] = cases[k].scale * N(rng);
    const chain::Chain moved = chain::fold(c, x.data());
    // the reference: the chain itself with m's features (in its end-effector frame) and cameras
    const Model dh = chain::toDh(moved, m.features, m.cameras);
    ASSERT_EQ(dh.dof(), m.dof());
    std::mt19937_64 qr(17 + k);
    double worst = 0;
    for (int t = 0; t < 20; ++t) {
      const Eigen::VectorXd q = test::randomJoints(m.dof(), 1.5, qr);
      const Iso3 wTe = chainPose(moved, Eigen::VectorXd::Zero(x.size()), q);
      Workspace ws(dh);
      forward(dh, q, ws);
      for (int cam = 0; cam < m.numCameras(); ++cam) {
        const Iso3 cTw = poseToIso(m.cameras[cam].extrinsics);
        for (int j = 0; j < m.numFeatures(); ++j) {
          Vec2 a, b;
          if (projectPoint(m.cameras[cam], cTw, wTe * m.features.col(j), a) && project(dh, ws, cam, j, b))
            worst = std::max(worst, (a - b).norm());
        }
      }
    }
    EXPECT_LT(worst, 1e-6) << "case " << k;
    // DH -> chain -> DH is the identity on the pixels
    EXPECT_LT(maxPixelGap(dh, chain::toDh(chain::fromDh(dh), dh.features, dh.cameras), 18 + k), 1e-6) << "case " << k;
    // and the gauge of the learner: joint 1 theta/d and the last link zero
    EXPECT_EQ(dh.dh(0, 0), 0);
    EXPECT_EQ(dh.dh(0, 1), 0);
    EXPECT_EQ(dh.dh.row(dh.dof() - 1).norm(), 0);
  }
}

// The geometries of consecutive axes the learner draws a model toward (learn.cpp,
// drawAxesToDesign): a UR5's are its design exactly, with zero residual; tilting axis 3 by 0.3
// degrees leaves a residual of that angle, and a gate of 0.1 degree no longer counts the pair
// parallel; moving axis 5 off axis 4 by 2 mm leaves that distance. Axes 0.3 rad off every design
// (a random arm's) are none.
TEST(Chain, AxisGeometriesOfAUr5AreItsDesign) {
  const Model m = test::makeModel(test::ur5Dh(), 1, 4, 1);
  const chain::Chain c = chain::fromDh(m);
  const std::vector<chain::AxisGeometry> g = chain::nearCanonicalAxes(c, 1e-3, 1e-4);
  using K = chain::AxisGeometry;
  const std::vector<std::pair<K::Kind, int>> want = {
      {K::Intersecting, 1}, {K::Parallel, 2}, {K::Parallel, 3}, {K::Intersecting, 4}, {K::Intersecting, 5}};
  ASSERT_EQ(g.size(), want.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    EXPECT_EQ(g[i].kind, want[i].first) << chain::toString(g[i]);
    EXPECT_EQ(g[i].link, want[i].second) << chain::toString(g[i]);
    double r[2];
    const int k = chain::axisResiduals(g[i].kind, c.link[g[i].link - 1], r);
    for (int a = 0; a < k; ++a) EXPECT_NEAR(r[a], 0.0, 1e-12) << chain::toString(g[i]);
  }
  EXPECT_EQ(chain::toString(g[0]), "1-2 perpendicular, intersecting");
  EXPECT_EQ(chain::toString(g[1]), "2-3 parallel");

  const double tilt = 0.3 * M_PI / 180;
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh = test::ur5Dh();
  dh(2, 3) += tilt;   // axis 4 off parallel to axis 3
  dh(3, 2) += 0.002;  // axis 5 2 mm off axis 4
  const chain::Chain t = chain::fromDh(test::makeModel(dh, 1, 4, 1));
  double r[2];
  chain::axisResiduals(K::Parallel, t.link[2], r);
  EXPECT_NEAR(std::hypot(r[0], r[1]), std::sin(tilt), 1e-12);
  EXPECT_EQ(chain::axisResiduals(K::Intersecting, t.link[3], r), 2);
  EXPECT_NEAR(std::abs(r[1]), 0.002, 1e-12);
  bool parallel34 = false;
  for (const chain::AxisGeometry& a : chain::nearCanonicalAxes(t, 0.1 * M_PI / 180, 1e-3))
    parallel34 |= a.link == 3 && a.kind == K::Parallel;
  EXPECT_FALSE(parallel34);

  Eigen::Matrix<double, Eigen::Dynamic, 4> off = test::ur5Dh();
  for (int i = 0; i < 5; ++i) off(i, 3) += 0.3;
  EXPECT_TRUE(chain::nearCanonicalAxes(chain::fromDh(test::makeModel(off, 1, 4, 1)), 0.05, 1e-3).empty());
}

}  // namespace
}  // namespace dvs
