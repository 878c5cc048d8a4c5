// Rigid-body helpers of src/dvs/geometry.hpp: Rodrigues round trips, the left Jacobian of
// SO(3) against numbers, and the DH transform against FORMATS.md's matrix.
#include <gtest/gtest.h>

#include <random>

#include "dvs/geometry.hpp"
#include "jacobian_checker.hpp"

namespace dvs::test {
namespace {

constexpr double kEps = 2.220446049250313e-16;

std::vector<Vec3> rotationVectors() {
  std::vector<Vec3> rs = {Vec3::Zero(),
                          Vec3(1e-13, 0, 0),
                          Vec3(1e-9, -2e-9, 5e-10),
                          Vec3(0.99e-4, 0, 0),  // just below the series threshold of leftJacobianSO3
                          Vec3(1.01e-4, 0, 0),  // just above
                          Vec3(0.3, -0.2, 0.1),
                          Vec3(0, 0, M_PI / 2),
                          Vec3(1, 2, 3).normalized() * (M_PI - 1e-6),
                          Vec3(-1, 0.5, 0.2).normalized() * (M_PI - 1e-3)};
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 50; ++i) {
    Vec3 a(u(rng), u(rng), u(rng));
    rs.push_back(a.normalized() * (M_PI * 0.999 * std::abs(u(rng))));
  }
  return rs;
}

TEST(Geometry, SkewIsCrossProduct) {
  const Vec3 w(0.3, -1.2, 2.0), v(-0.7, 0.1, 0.5);
  EXPECT_LE((skew(w) * v - w.cross(v)).norm(), 1e-15);
  EXPECT_LE((skew(w) + skew(w).transpose()).norm(), 0.0);
}

TEST(Geometry, RodriguesRoundTrip) {
  for (const Vec3& r : rotationVectors()) {
    const Mat3 R = rotationFromVector(r);
    // A proper rotation.
    EXPECT_LE((R * R.transpose() - Mat3::Identity()).norm(), 1e-14) << r.transpose();
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    // Rodrigues' closed form, independently.
    const double th = r.norm();
    if (th > 1e-6) {
      const Mat3 K = skew(r / th);
      const Mat3 Rr = Mat3::Identity() + std::sin(th) * K + (1 - std::cos(th)) * K * K;
      EXPECT_LE((R - Rr).norm(), 1e-14) << r.transpose();
    }
    // vector -> matrix -> vector for |r| < pi. Conditioning: near pi the axis is found from
    // R + R^T, whose error grows like eps / (pi - |r|).
    const Vec3 back = vectorFromRotation(R);
    const double tol = 1e-14 + 10 * kEps / std::max(1e-12, M_PI - th);
    EXPECT_LE((back - r).norm(), tol) << r.transpose() << " -> " << back.transpose();
    // matrix -> vector -> matrix always.
    EXPECT_LE((rotationFromVector(back) - R).norm(), 1e-9) << r.transpose();
    EXPECT_LE(back.norm(), M_PI + 1e-12);
  }
  // A rotation by exactly pi has two vectors; either must give the same matrix.
  const Mat3 Rpi = Eigen::AngleAxisd(M_PI, Vec3(0, 1, 1).normalized()).toRotationMatrix();
  const Vec3 rpi = vectorFromRotation(Rpi);
  EXPECT_NEAR(rpi.norm(), M_PI, 1e-9);
  EXPECT_LE((rotationFromVector(rpi) - Rpi).norm(), 1e-9);
  // The identity gives exactly zero.
  EXPECT_EQ(vectorFromRotation(Mat3::Identity()), Vec3::Zero());
}

TEST(Geometry, PoseRoundTrip) {
  Vec6 p;
  p << 0.1, -0.5, 2.0, 0.4, -1.1, 0.7;
  const Iso3 T = poseToIso(p);
  EXPECT_LE((isoToPose(T) - p).norm(), 1e-14);
  EXPECT_LE((T.translation() - p.head<3>()).norm(), 0.0);
  EXPECT_LE((T.linear() - rotationFromVector(p.tail<3>())).norm(), 0.0);
  const Vec3 x(0.3, 0.2, -0.1);
  EXPECT_LE((T * x - (rotationFromVector(p.tail<3>()) * x + p.head<3>())).norm(), 1e-15);
}

// Jl(r) is defined by R(r + dr) ~= Exp(Jl(r) dr) R(r): numerically, column k of Jl is the
// derivative of Log(R(r + h e_k) R(r)^T) at h = 0 (Log's derivative at the identity is I).
TEST(Geometry, LeftJacobianAgainstNumbers) {
  for (const Vec3& r : rotationVectors()) {
    const Mat3 R0 = rotationFromVector(r);
    auto f = [&](const Eigen::VectorXd& x, Eigen::VectorXd& y) {
      y = vectorFromRotation(rotationFromVector(x) * R0.transpose());
      return true;
    };
    const Eigen::VectorXd x = r;
    EXPECT_TRUE(jacobianMatches("Jl at " + std::to_string(r.norm()), f, x, leftJacobianSO3(r)));
    // And the form used by the model: d(R(r) p)/dr = -[R(r) p]x Jl(r).
    const Vec3 p(0.4, -0.3, 1.2);
    auto g = [&](const Eigen::VectorXd& xx, Eigen::VectorXd& y) {
      y = rotationFromVector(xx) * p;
      return true;
    };
    EXPECT_TRUE(jacobianMatches("d(Rp)/dr", g, x, -skew(R0 * p) * leftJacobianSO3(r)));
  }
}

TEST(Geometry, LeftJacobianSeriesIsContinuous) {
  // The series branch (|r| < 1e-4) and the closed form agree across the switch.
  const Vec3 a = Vec3(1, -2, 0.5).normalized();
  const Mat3 below = leftJacobianSO3(a * (1e-4 * (1 - 1e-9)));
  const Mat3 above = leftJacobianSO3(a * (1e-4 * (1 + 1e-9)));
  EXPECT_LE((below - above).norm(), 1e-11);
  EXPECT_EQ(leftJacobianSO3(Vec3::Zero()), Mat3::Identity());
}

TEST(Geometry, DhTransformIsFormatsMatrix) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int i = 0; i < 20; ++i) {
    const double t = u(rng), d = u(rng) / 3, a = u(rng) / 3, alpha = u(rng);
    const double ct = std::cos(t), st = std::sin(t), ca = std::cos(alpha), sa = std::sin(alpha);
    Eigen::Matrix4d expected;  // FORMATS.md, verbatim
    expected << ct, -st * ca, st * sa, a * ct,  //
        st, ct * ca, -ct * sa, a * st,          //
        0, sa, ca, d,                           //
        0, 0, 0, 1;
    const Iso3 A = dhTransform(t, d, a, alpha);
    EXPECT_LE((A.matrix() - expected).norm(), 1e-15);
    // And the product it stands for: Rz(t) Tz(d) Tx(a) Rx(alpha).
    const Iso3 P = Iso3(Eigen::AngleAxisd(t, Vec3::UnitZ())) * Eigen::Translation3d(0, 0, d) *
                   Eigen::Translation3d(a, 0, 0) * Eigen::AngleAxisd(alpha, Vec3::UnitX());
    EXPECT_LE((A.matrix() - P.matrix()).norm(), 1e-14);
  }
  // Identity at zero.
  EXPECT_LE((dhTransform(0, 0, 0, 0).matrix() - Eigen::Matrix4d::Identity()).norm(), 0.0);
}

TEST(Geometry, WrapAngle) {
  EXPECT_NEAR(wrapAngle(0.0), 0.0, 0);
  EXPECT_NEAR(wrapAngle(M_PI), M_PI, 1e-15);
  EXPECT_NEAR(wrapAngle(-M_PI), M_PI, 1e-15);  // (-pi, pi]
  EXPECT_NEAR(wrapAngle(3 * M_PI / 2), -M_PI / 2, 1e-15);
  EXPECT_NEAR(wrapAngle(-7.0), -7.0 + 2 * M_PI, 1e-15);
  EXPECT_NEAR(wrapAngle(100.0), std::remainder(100.0, 2 * M_PI), 1e-12);
  for (double a = -20; a < 20; a += 0.37) {
    const double w = wrapAngle(a);
    EXPECT_GT(w, -M_PI);
    EXPECT_LE(w, M_PI);
    EXPECT_NEAR(std::remainder(a - w, 2 * M_PI), 0.0, 1e-12);
  }
}

}  // namespace
}  // namespace dvs::test
