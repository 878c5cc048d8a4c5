// Rigid-body helpers shared by the whole project.
//
// Notation: a transform is written aTb ("a from b"): p_a = aTb * p_b. A pose in a file is a
// 6-vector [tx, ty, tz, rx, ry, rz] (metres, rotation vector in radians) standing for
// T = [R(r) t; 0 0 0 1].
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dvs {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix3d;
using Mat23 = Eigen::Matrix<double, 2, 3>;
using Mat26 = Eigen::Matrix<double, 2, 6>;
using Iso3 = Eigen::Isometry3d;

/// Angles are radians inside; files, options and people say degrees.
constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerDeg = kPi / 180;
constexpr double degToRad(double deg) { return deg * kRadPerDeg; }
constexpr double radToDeg(double rad) { return rad / kRadPerDeg; }

/// Skew-symmetric matrix [w]x with [w]x v = w x v.
inline Mat3 skew(const Vec3& w) {
  Mat3 s;
  s << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return s;
}

/// Rotation matrix of a rotation vector (Rodrigues), exact at zero.
inline Mat3 rotationFromVector(const Vec3& r) {
  const double th = r.norm();
  if (th < 1e-12) return Mat3::Identity() + skew(r);
  return Eigen::AngleAxisd(th, r / th).toRotationMatrix();
}

/// Rotation vector of a rotation matrix, |r| in [0, pi].
inline Vec3 vectorFromRotation(const Mat3& R) {
  Eigen::AngleAxisd aa(R);
  Vec3 r = aa.axis() * aa.angle();
  return r.allFinite() ? r : Vec3::Zero();
}

/// Left Jacobian of SO(3): R(r + dr) ~= Exp(Jl(r) dr) R(r), so that
/// d(R(r) x)/dr = -[R(r) x]x Jl(r). Series expansion near zero.
inline Mat3 leftJacobianSO3(const Vec3& r) {
  const double th2 = r.squaredNorm();
  const Mat3 K = skew(r);
  double a, b;  // (1 - cos t)/t^2, (t - sin t)/t^3
  if (th2 < 1e-8) {
    a = 0.5 - th2 / 24.0;
    b = 1.0 / 6.0 - th2 / 120.0;
  } else {
    const double th = std::sqrt(th2);
    a = (1.0 - std::cos(th)) / th2;
    b = (th - std::sin(th)) / (th2 * th);
  }
  return Mat3::Identity() + a * K + b * K * K;
}

/// Jacobian of a pixel w.r.t. a pose [t, r] that moves a point x to y = R(r) x + t, from
/// Gy = d(pixel)/dy, Rx = R(r) x and Jl = leftJacobianSO3(r): [Gy, -Gy [Rx]x Jl].
inline Mat26 poseJacobian(const Mat23& Gy, const Vec3& Rx, const Mat3& Jl) {
  Mat26 J;
  J.leftCols<3>() = Gy;
  J.rightCols<3>() = -Gy * skew(Rx) * Jl;
  return J;
}

/// Jacobian of a pixel w.r.t. its camera's extrinsics cTw = [t, r] (Jl = leftJacobianSO3(r)),
/// from G = d(pixel)/d(p_w) and X = cTw p_w, as projectPoint gives them: the camera moves the
/// world point to X = R p_w + t, and d(pixel)/dX = G R^T.
inline Mat26 cameraPoseJacobian(const Mat23& G, const Eigen::Isometry3d& cTw, const Vec3& X, const Mat3& Jl) {
  return poseJacobian(G * cTw.linear().transpose(), X - cTw.translation(), Jl);
}

/// Transform of a file pose [t, r].
inline Iso3 poseToIso(const Vec6& p) {
  Iso3 T = Iso3::Identity();
  T.linear() = rotationFromVector(p.tail<3>());
  T.translation() = p.head<3>();
  return T;
}

/// File pose [t, r] of a transform.
inline Vec6 isoToPose(const Iso3& T) {
  Vec6 p;
  p.head<3>() = T.translation();
  p.tail<3>() = vectorFromRotation(T.rotation());
  return p;
}

/// Standard (distal) DH link transform
/// A(q) = Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha).
inline Iso3 dhTransform(double theta, double d, double a, double alpha) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  Iso3 A = Iso3::Identity();
  A.linear() << ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0, sa, ca;
  A.translation() << a * ct, a * st, d;
  return A;
}

/// Wraps an angle to (-pi, pi].
inline double wrapAngle(double a) {
  a = std::fmod(a + M_PI, 2.0 * M_PI);
  if (a <= 0) a += 2.0 * M_PI;
  return a - M_PI;
}

}  // namespace dvs
