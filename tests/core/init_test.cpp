// The learner's initialisation (src/dvs/init_*.cpp), one algorithm at a time.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "dvs/init.hpp"
#include "dvs/synth.hpp"

namespace dvs {
namespace {

// The synthesiser's training set for o (its first `samples` samples) and its true model.
Dataset synthTraining(const SynthOptions& o, int samples, Model& truth) {
  std::mt19937_64 rng(o.seed);
  truth = synthModel(o, rng);
  return synthDataset(truth, synthHome(truth, o), o, samples, rng);
}

// Similarity-invariant distance between two point sets (same columns): RMS after the best
// rotation, translation and scale, over the RMS radius of `a`.
double procrustes(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b) {
  const Eigen::Matrix3Xd A = a.colwise() - a.rowwise().mean();
  const Eigen::Matrix3Xd B = b.colwise() - b.rowwise().mean();
  const Eigen::Matrix3d M = A * B.transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() > 0 ? 1 : -1;
  const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();  // A ~ s R B
  const double s = (A.transpose() * R * B).trace() / B.squaredNorm();
  return std::sqrt((A - s * R * B).squaredNorm() / A.squaredNorm());
}

TEST(Init, FactorisationRecoversTheStructureUpToSimilarity) {
  SynthOptions o;
  o.noise_px = 0;
  o.drop_rate = 0.1;
  o.focal_scale = 3.0;  // weak perspective is nearly exact far away
  o.seed = 4;
  Model truth;
  const Dataset train = synthTraining(o, 40, truth);
  init::Factorization f[2];
  std::string why;
  ASSERT_TRUE(init::factorizeCamera(train, 0, f, &why)) << why;
  // one of the two reflection branches is the true structure (up to similarity), on the
  // features this camera saw
  std::vector<int> known;
  for (int j = 0; j < truth.numFeatures(); ++j)
    if (f[0].known[j]) known.push_back(j);
  ASSERT_GE(known.size(), 6u);
  Eigen::Matrix3Xd T(3, known.size()), F0(3, known.size()), F1(3, known.size());
  for (std::size_t i = 0; i < known.size(); ++i) {
    T.col(i) = truth.features.col(known[i]);
    F0.col(i) = f[0].F.col(known[i]);
    F1.col(i) = f[1].F.col(known[i]);
  }
  const double e = std::min(procrustes(T, F0), procrustes(T, F1));
  // perspective effects bound the affine model: object 8 cm across at ~2 m
  EXPECT_LT(e, 0.03);
  EXPECT_LT(f[0].residual_px, 1.0);
}

TEST(Init, KinematicsGiveTheFocalLength) {
  SynthOptions o;
  o.noise_px = 0.05;
  o.focal_scale = 1.5;
  o.seed = 5;
  Model truth;
  const Dataset train = synthTraining(o, 50, truth);
  init::Factorization f[2];
  ASSERT_TRUE(init::factorizeCamera(train, 1, f, nullptr));
  init::PoeFit p[2];
  const double cx = truth.cameras[1].cx, cy = truth.cameras[1].cy;
  ASSERT_TRUE(init::fitPoe(train, f[0], cx, cy, p[0], nullptr) || init::fitPoe(train, f[1], cx, cy, p[1], nullptr));
  // whichever branch is right gives f within 15% (weak perspective, linearised axes)
  const double ft = truth.cameras[1].fx;
  double best = HUGE_VAL;
  for (int b = 0; b < 2; ++b)
    if (init::fitPoe(train, f[b], cx, cy, p[b], nullptr)) best = std::min(best, std::abs(p[b].focal / ft - 1));
  EXPECT_LT(best, 0.15);
}

TEST(Init, DhFromPoeReproducesThePoeKinematics) {
  // a PoE with known axes -> DH -> the same end-effector motion (relative to q_ref)
  init::PoeFit p;
  const int n = 6;
  p.q_ref = Eigen::VectorXd::LinSpaced(n, -0.5, 0.7);
  p.omega.resize(3, n);
  p.point.resize(3, n);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0, 1);
  for (int i = 0; i < n; ++i) {
    p.omega.col(i) = Vec3(N(rng), N(rng), N(rng)).normalized();
    p.point.col(i) = 0.3 * Vec3(N(rng), N(rng), N(rng));
  }
  p.omega.col(2) = p.omega.col(1);  // parallel axes, as on a UR5
  p.R_ref = rotationFromVector(Vec3(0.3, -0.2, 0.5));
  p.t_ref = Vec3(0.1, 0.2, 0.3);
  Eigen::Matrix3Xd F = Eigen::Matrix3Xd::Random(3, 5) * 0.05;
  const Model m = init::dhFromPoe(p, F);
  Model mm = m;
  Camera cam;
  cam.width = cam.height = 100;
  cam.fx = cam.fy = 100;
  mm.cameras.push_back(cam);
  Workspace ws(mm);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd q = p.q_ref + 0.4 * Eigen::VectorXd::Random(n);
    Mat3 P = Mat3::Identity();
    Vec3 tau = Vec3::Zero();
    for (int i = 0; i < n; ++i) {
      const Mat3 R = rotationFromVector(p.omega.col(i) * (q[i] - p.q_ref[i]));
      tau += P * (Mat3::Identity() - R) * p.point.col(i);
      P = P * R;
    }
    forward(mm, q, ws);
    for (int j = 0; j < F.cols(); ++j) {
      const Vec3 expect = P * (p.R_ref * F.col(j) + p.t_ref) + tau;
      EXPECT_LT((ws.p_w.col(j) - expect).norm(), 1e-9) << "trial " << trial << " feature " << j;
    }
  }
}

TEST(Init, ResectionRecoversACameraFromExactPoints) {
  Camera truth;
  truth.width = 640;
  truth.height = 480;
  truth.fx = 900;
  truth.fy = 905;
  truth.cx = 322;
  truth.cy = 241;
  truth.extrinsics << 0.1, -0.2, 1.5, 0.2, -0.4, 0.1;
  const Iso3 cTw = poseToIso(truth.extrinsics);
  std::vector<Vec3> X;
  std::vector<Vec2> uv;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> U(-0.3, 0.3);
  for (int i = 0; i < 40; ++i) {
    X.emplace_back(U(rng), U(rng), U(rng));
    Vec2 p;
    ASSERT_TRUE(projectPoint(truth, cTw, X.back(), p));
    uv.push_back(p);
  }
  Camera c;
  ASSERT_TRUE(init::resectCamera(X, uv, c));
  EXPECT_NEAR(c.fx, truth.fx, 1e-6 * truth.fx);
  EXPECT_NEAR(c.fy, truth.fy, 1e-6 * truth.fy);
  EXPECT_NEAR(c.cx, truth.cx, 1e-6 * truth.fx);
  EXPECT_NEAR(c.cy, truth.cy, 1e-6 * truth.fx);
  EXPECT_LT((c.extrinsics - truth.extrinsics).norm(), 1e-8);
}

}  // namespace
}  // namespace dvs
