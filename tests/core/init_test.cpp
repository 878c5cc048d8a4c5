// The learner's initialisation (src/dvs/init_*.cpp), one algorithm at a time: each on exact
// synthetic data, where only rounding separates its answer from the truth, and on the
// synthesiser's perspective data, where weak perspective bounds it.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "dvs/init.hpp"
#include "dvs/synth.hpp"
#include "test_models.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

// The synthesiser's training set for o (its first `samples` samples) and its true model.
using test::synthTraining;

// A dataset shell: one camera of 640 x 480 and `dof` joints.
Dataset oneCameraDataset(int dof, int features) {
  Dataset d;
  d.dof = dof;
  d.features = features;
  d.cameras.push_back(CameraInfo{"cam0", 640, 480});
  return d;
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

// Angle (rad) of the rotation between two rotation matrices.
double angleBetween(const Mat3& A, const Mat3& B) { return vectorFromRotation(A * B.transpose()).norm(); }

// ---- 1. affine factorisation (init_factorize.cpp)

// Views that are exactly affine (scaled orthographic): uv_kj = s_k [R_k F_j]_xy + b_k.
struct AffineViews {
  Dataset d;
  Eigen::Matrix3Xd F;
  std::vector<Mat3> R;
  std::vector<double> s;
  std::vector<Vec2> b;
};

// `samples` views of `features` points spread through a 10 cm box (or, when `planar`, a 10 cm
// square), each detection dropped with probability `drop`.
AffineViews affineViews(int samples, int features, double drop, std::uint64_t seed, bool planar = false) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), keep(0.0, 1.0);
  AffineViews a;
  a.d = oneCameraDataset(1, features);
  a.F.resize(3, features);
  for (int j = 0; j < features; ++j) {
    a.F.col(j) = Vec3(0.05 * u(rng), 0.05 * u(rng), 0.3 + 0.05 * u(rng));
    if (planar) a.F(2, j) = 0.3;
  }
  for (int k = 0; k < samples; ++k) {
    a.R.push_back(rotationFromVector(Vec3(0.8 * u(rng), 0.8 * u(rng), 3.0 * u(rng))));
    a.s.push_back(3000 + 1000 * u(rng));
    a.b.push_back(Vec2(320 + 100 * u(rng), 240 + 80 * u(rng)));
    Sample smp;
    smp.q = Eigen::VectorXd::Zero(1);
    for (int j = 0; j < features; ++j) {
      if (keep(rng) < drop) continue;
      const Vec2 uv = a.s[k] * (a.R[k] * a.F.col(j)).head<2>() + a.b[k];
      smp.obs.push_back(Observation{0, j, uv.x(), uv.y()});
    }
    a.d.samples.push_back(smp);
  }
  return a;
}

// On exact affine views with missing detections, the factorisation is exact: both branches
// reproduce every pixel, and one of them is the true structure up to a similarity with the
// true relative rotations, scale ratios and images of the structure's centroid.
TEST(Init, FactorisationIsExactOnAffineViews) {
  const AffineViews a = affineViews(30, 10, 0.15, 11);
  init::Factorization f[2];
  std::string why;
  ASSERT_TRUE(init::factorizeCamera(a.d, 0, f, &why)) << why;
  // every view keeps about 8 of the 10 features, enough to place it
  EXPECT_EQ(f[0].samples.size(), 30u);
  for (int j = 0; j < 10; ++j) EXPECT_TRUE(f[0].known[j]) << "feature " << j;
  // exact data: only rounding (about 1e-13 px on pixels of a few hundred) is left
  EXPECT_LT(f[0].residual_px, 1e-9);
  EXPECT_LT(f[1].residual_px, 1e-9);
  const double e0 = procrustes(a.F, f[0].F), e1 = procrustes(a.F, f[1].F);
  const init::Factorization& g = e0 < e1 ? f[0] : f[1];
  EXPECT_LT(std::min(e0, e1), 1e-9);
  // the other branch is the mirror image, not a similarity of the truth
  EXPECT_GT(std::max(e0, e1), 1e-2);
  // the gauge: F = G^T (F_true - c) / rho, hence R_k = R_true_k G, s_k = rho s_true_k and
  // b_k = the image of c
  const Vec3 c = a.F.rowwise().mean();
  const double rho = std::sqrt((a.F.colwise() - c).squaredNorm() / a.F.cols());
  const int k0 = g.samples[0];
  double worst_rot = 0, worst_scale = 0, worst_b = 0;
  for (std::size_t i = 0; i < g.samples.size(); ++i) {
    const int k = g.samples[i];
    worst_rot = std::max(worst_rot, angleBetween(g.R[i] * g.R[0].transpose(), a.R[k] * a.R[k0].transpose()));
    worst_scale = std::max(worst_scale, std::abs(g.s[i] / (rho * a.s[k]) - 1));
    worst_b = std::max(worst_b, (g.b[i] - (a.s[k] * (a.R[k] * c).head<2>() + a.b[k])).norm());
  }
  EXPECT_LT(worst_rot, 1e-9);
  EXPECT_LT(worst_scale, 1e-9);
  EXPECT_LT(worst_b, 1e-9);  // px
}

// Points in one plane leave the affine measurements of rank 2: no block can be factorised.
TEST(Init, FactorisationRefusesPlanarFeatures) {
  const AffineViews a = affineViews(20, 8, 0.0, 12, true);
  init::Factorization f[2];
  std::string why;
  EXPECT_FALSE(init::factorizeCamera(a.d, 0, f, &why));
  EXPECT_NE(why.find("planar"), std::string::npos) << why;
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

// ---- the planar start (init_planar.cpp)

TEST(Init, HomographyDltRecoversAKnownHomography) {
  Mat3 H;
  H << 410, -35, 300, 22, 390, 250, 0.12, -0.08, 1;  // with perspective terms
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n : {4, 12}) {  // the minimal set and an overdetermined one
    std::vector<Vec2> P, uv;
    for (int i = 0; i < n; ++i) {
      P.emplace_back(u(rng), u(rng));
      const Vec3 h = H * Vec3(P.back().x(), P.back().y(), 1);
      uv.push_back(h.head<2>() / h.z());
    }
    Mat3 G;
    ASSERT_TRUE(init::homographyDlt(P, uv, G)) << n << " points";
    G /= G(2, 2);  // H is defined up to scale; H(2, 2) = 1
    // well-spread points, normalised: rounding only
    EXPECT_LT((G - H).norm() / H.norm(), 1e-9) << n << " points";
  }
  std::vector<Vec2> three{{0, 0}, {1, 0}, {0, 1}};
  Mat3 G;
  EXPECT_FALSE(init::homographyDlt(three, three, G));
}

// One tag (4 corners, 10 cm) seen exactly by a pinhole camera of known focal length and centred
// principal point, in 20 poses: the planar start finds every pose.
TEST(Init, PlanarStartRecoversTheTagPoses) {
  const double f = 800, cx = 319.5, cy = 239.5;
  Eigen::Matrix3Xd corners(3, 4);
  corners << -0.05, 0.05, 0.05, -0.05,  //
      -0.05, -0.05, 0.05, 0.05,         //
      0, 0, 0, 0;
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Dataset d = oneCameraDataset(1, 4);
  std::vector<Mat3> R;
  std::vector<Vec3> t;
  for (int k = 0; k < 20; ++k) {
    // tilted by up to about 45 degrees, 0.6-1 m away, within the image
    R.push_back(rotationFromVector(Vec3(0.6 * u(rng), 0.6 * u(rng), 3.0 * u(rng))));
    t.push_back(Vec3(0.1 * u(rng), 0.08 * u(rng), 0.8 + 0.2 * u(rng)));
    Sample smp;
    smp.q = Eigen::VectorXd::Zero(1);
    for (int j = 0; j < 4; ++j) {
      const Vec3 X = R[k] * corners.col(j) + t[k];
      smp.obs.push_back(Observation{0, j, f * X.x() / X.z() + cx, f * X.y() / X.z() + cy});
    }
    d.samples.push_back(smp);
  }
  init::Factorization out;
  double cost = HUGE_VAL;
  std::string why;
  ASSERT_TRUE(init::planarStart(d, 0, f, out, &cost, &why)) << why;
  ASSERT_EQ(out.samples.size(), 20u);
  // The data are exact, but the plane's normal is searched: its refinement halves a 2 degree
  // step down to 2/128 degree, and stops within about one step of the true normal. The poses
  // (angles, relative depths, the shape) follow the normal's error at about its size, and the
  // pixels at f times it times the tag's extent over its distance (0.07 m / 0.8 m < 0.1).
  const double step = 2.0 / 128 * M_PI / 180, step_px = f * step * 0.1;
  // the structure is the tag up to similarity, in the plane z = 0 of its frame
  EXPECT_LT(procrustes(corners, out.F), step);
  EXPECT_LT(out.F.row(2).norm(), 1e-12);
  // relative rotations, depth ratios and images of the tag's centre (the plane frame's
  // origin is the centroid of the corners)
  double worst_rot = 0, worst_depth = 0, worst_b = 0;
  for (std::size_t i = 0; i < out.samples.size(); ++i) {
    const int k = out.samples[i], k0 = out.samples[0];
    worst_rot = std::max(worst_rot, angleBetween(out.R[i] * out.R[0].transpose(), R[k] * R[k0].transpose()));
    worst_depth = std::max(worst_depth, std::abs(out.s[i] / out.s[0] / (t[k0].z() / t[k].z()) - 1));
    worst_b = std::max(worst_b, (out.b[i] - Vec2(f * t[k].x() / t[k].z() + cx, f * t[k].y() / t[k].z() + cy)).norm());
  }
  EXPECT_LT(cost, step_px);
  EXPECT_LT(worst_rot, step);
  EXPECT_LT(worst_depth, step);
  EXPECT_LT(worst_b, step_px);
}

// ---- 2. product of exponentials (init_poe.cpp), 3. DH extraction (init_dh.cpp)

// The exact factorisation of a UR5's flange seen by one camera (s = f/Z, b = the image of the
// flange origin), and the camera-frame kinematics it came from.
struct ExactChain {
  Model truth;
  Iso3 cTw;
  Dataset d;
  init::Factorization f;
};

ExactChain exactChain(int samples, std::uint64_t seed) {
  ExactChain c;
  c.truth = test::makeModel(test::ur5Dh(), 1, 5, seed);
  c.cTw = poseToIso(c.truth.cameras[0].extrinsics);
  const Camera& cam = c.truth.cameras[0];
  c.d = oneCameraDataset(6, 5);
  std::mt19937_64 rng(seed);
  Eigen::VectorXd home(6);
  home << 0.3, -1.2, 1.4, -0.9, -1.5, 0.2;
  Workspace ws(c.truth);
  for (int k = 0; k < samples; ++k) {
    Sample smp;
    smp.q = home + test::randomJoints(6, 0.3, rng);
    forward(c.truth, smp.q, ws);
    const Iso3 cTe = c.cTw * endEffector(ws);
    const Vec3 t = cTe.translation();
    c.f.samples.push_back(k);
    c.f.R.push_back(cTe.linear());
    c.f.s.push_back(cam.fx / t.z());
    c.f.b.push_back(Vec2(cam.fx * t.x() / t.z() + cam.cx, cam.fx * t.y() / t.z() + cam.cy));
    c.d.samples.push_back(smp);
  }
  c.f.F = c.truth.features;
  c.f.known.assign(5, 1);
  return c;
}

// On exact poses, the PoE fit finds the true axes (as lines, in the camera frame at q_ref),
// the flange pose at q_ref and the focal length; the DH model made from it moves the
// features as the truth does at joints it never saw.
TEST(Init, PoeFitAndDhAreExactOnAnExactChain) {
  const ExactChain c = exactChain(30, 41);
  const Camera& cam = c.truth.cameras[0];
  init::PoeFit p;
  std::string why;
  ASSERT_TRUE(init::fitPoe(c.d, c.f, cam.cx, cam.cy, p, &why)) << why;
  // exact poses: the Gauss-Newton refinement converges to rounding (about 1e-15)
  EXPECT_NEAR(p.focal, cam.fx, 1e-9 * cam.fx);
  EXPECT_LT(p.residual, 1e-9);
  for (int i = 0; i < 6; ++i) EXPECT_TRUE(p.moving[i]) << "joint " << i + 1;
  Workspace ws(c.truth);
  forward(c.truth, p.q_ref, ws);
  double worst_axis = 0, worst_point = 0;
  for (int i = 0; i < 6; ++i) {
    // joint i + 1 turns about the z axis of frame i
    const Iso3 cTi = c.cTw * ws.frames[i];
    const Vec3 z = cTi.linear().col(2), o = cTi.translation();
    const Vec3 w = p.point.col(i) - o;
    worst_axis = std::max(worst_axis, (p.omega.col(i) - z).norm());
    worst_point = std::max(worst_point, (w - w.dot(z) * z).norm());  // distance to the axis
  }
  const Iso3 cTe = c.cTw * endEffector(ws);
  EXPECT_LT(worst_axis, 1e-9);
  EXPECT_LT(worst_point, 1e-9);  // metres
  EXPECT_LT(angleBetween(p.R_ref, cTe.linear()), 1e-9);
  EXPECT_LT((p.t_ref - cTe.translation()).norm(), 1e-9);
  // the DH model lives in the camera frame
  Model m = init::dhFromPoe(p, c.f.F);
  m.cameras.push_back(cam);
  m.cameras[0].extrinsics.setZero();
  Workspace wm(m);
  std::mt19937_64 rng(42);
  double worst = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd q = p.q_ref + test::randomJoints(6, 1.0, rng);
    forward(c.truth, q, ws);
    forward(m, q, wm);
    for (int j = 0; j < 5; ++j) worst = std::max(worst, (wm.p_w.col(j) - c.cTw * ws.p_w.col(j)).norm());
  }
  EXPECT_LT(worst, 1e-9);  // metres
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

TEST(Init, PoeFitRefusesTooFewSamples) {
  ExactChain c = exactChain(30, 43);
  c.f.samples.resize(7);  // 6 joints need 8 placed samples
  c.f.R.resize(7);
  c.f.s.resize(7);
  c.f.b.resize(7);
  init::PoeFit p;
  std::string why;
  EXPECT_FALSE(init::fitPoe(c.d, c.f, 320, 240, p, &why));
  EXPECT_NE(why.find("too few samples"), std::string::npos) << why;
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
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Eigen::Matrix3Xd F(3, 5);
  for (int j = 0; j < F.cols(); ++j) F.col(j) = 0.05 * Vec3(U(rng), U(rng), U(rng));
  const Model m = init::dhFromPoe(p, F);
  Model mm = m;
  Camera cam;
  cam.width = cam.height = 100;
  cam.fx = cam.fy = 100;
  mm.cameras.push_back(cam);
  Workspace ws(mm);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd q = p.q_ref;
    for (int i = 0; i < n; ++i) q[i] += 0.4 * U(rng);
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

// ---- 4. camera resection (init_resect.cpp)

// A camera and 40 world points in front of it, with their exact pixels.
struct ResectionCase {
  Camera truth;
  std::vector<Vec3> X;
  std::vector<Vec2> uv;
};

ResectionCase resectionCase() {
  ResectionCase c;
  c.truth.width = 640;
  c.truth.height = 480;
  c.truth.fx = 900;
  c.truth.fy = 905;
  c.truth.cx = 322;
  c.truth.cy = 241;
  c.truth.extrinsics << 0.1, -0.2, 1.5, 0.2, -0.4, 0.1;
  const Iso3 cTw = poseToIso(c.truth.extrinsics);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> U(-0.3, 0.3);
  for (int i = 0; i < 40; ++i) {
    c.X.emplace_back(U(rng), U(rng), U(rng));
    Vec2 p;
    if (!projectPoint(c.truth, cTw, c.X.back(), p)) throw std::logic_error("a point behind the camera");
    c.uv.push_back(p);
  }
  return c;
}

TEST(Init, ResectionRecoversACameraFromExactPoints) {
  const ResectionCase rc = resectionCase();
  const Camera& truth = rc.truth;
  Camera c;
  ASSERT_TRUE(init::resectCamera(rc.X, rc.uv, c));
  EXPECT_NEAR(c.fx, truth.fx, 1e-6 * truth.fx);
  EXPECT_NEAR(c.fy, truth.fy, 1e-6 * truth.fy);
  EXPECT_NEAR(c.cx, truth.cx, 1e-6 * truth.fx);
  EXPECT_NEAR(c.cy, truth.cy, 1e-6 * truth.fx);
  EXPECT_LT((c.extrinsics - truth.extrinsics).norm(), 1e-8);
}

TEST(Init, ResectionRefusesDegeneratePoints) {
  ResectionCase rc = resectionCase();
  Camera c;
  // fewer than 6 points
  EXPECT_FALSE(init::resectCamera({rc.X.begin(), rc.X.begin() + 5}, {rc.uv.begin(), rc.uv.begin() + 5}, c));
  // points in one plane leave the DLT's null space more than one-dimensional
  const Iso3 cTw = poseToIso(rc.truth.extrinsics);
  for (std::size_t i = 0; i < rc.X.size(); ++i) {
    rc.X[i].z() = 0.1;
    ASSERT_TRUE(projectPoint(rc.truth, cTw, rc.X[i], rc.uv[i]));
  }
  EXPECT_FALSE(init::resectCamera(rc.X, rc.uv, c));
}

// Pixels that only a camera looking the other way would see (every point behind it).
TEST(Init, ResectionRefusesPointsBehindTheCamera) {
  ResectionCase rc = resectionCase();
  const Iso3 cTw = poseToIso(rc.truth.extrinsics);
  for (std::size_t i = 0; i < rc.X.size(); ++i) {
    Vec3 Xc = cTw * rc.X[i];
    Xc.z() = -Xc.z();  // mirrored through the plane z = 0 of the camera frame
    rc.X[i] = cTw.inverse() * Xc;
    rc.uv[i] = Vec2(rc.truth.fx * Xc.x() / Xc.z() + rc.truth.cx, rc.truth.fy * Xc.y() / Xc.z() + rc.truth.cy);
  }
  Camera c;
  EXPECT_FALSE(init::resectCamera(rc.X, rc.uv, c));
}

}  // namespace
}  // namespace dvs
