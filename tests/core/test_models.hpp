// Small hand-made models for the core tests (independent of dvs::synth): published DH tables,
// cameras aimed at the workspace, features near the flange. Every random choice is seeded.
#pragma once

#include <cmath>
#include <random>
#include <string>

#include "dvs/model.hpp"

namespace dvs::test {

/// UR5 (ros-industrial ur_kin): d, a, alpha; theta offsets zero.
inline Eigen::Matrix<double, Eigen::Dynamic, 4> ur5Dh() {
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh(6, 4);
  dh << 0, 0.089159, 0, M_PI / 2,  //
      0, 0, -0.425, 0,             //
      0, 0, -0.39225, 0,           //
      0, 0.10915, 0, M_PI / 2,     //
      0, 0.09465, 0, -M_PI / 2,    //
      0, 0.0823, 0, 0;
  return dh;
}

/// A Baxter-like 7-DoF arm (alternating +-pi/2 twists, small offsets).
inline Eigen::Matrix<double, Eigen::Dynamic, 4> baxterDh() {
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh(7, 4);
  dh << 0, 0.27035, 0.069, -M_PI / 2,  //
      M_PI / 2, 0, 0, M_PI / 2,        //
      0, 0.36435, 0.069, -M_PI / 2,    //
      0, 0, 0, M_PI / 2,               //
      0, 0.37429, 0.010, -M_PI / 2,    //
      0, 0, 0, M_PI / 2,               //
      0, 0.229525, 0, 0;
  return dh;
}

/// A random arm of `dof` joints with non-zero theta offsets and generic twists.
inline Eigen::Matrix<double, Eigen::Dynamic, 4> randomDh(int dof, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh(dof, 4);
  for (int i = 0; i < dof; ++i) dh.row(i) << 0.5 * u(rng), 0.1 + 0.1 * u(rng), 0.15 * u(rng), 1.5 * u(rng);
  return dh;
}

/// Camera extrinsics cTw whose rotation vector is r_cw, placed `distance` metres from `target`
/// along its optical axis, so that `target` is on the axis in front of the camera.
inline Vec6 cameraAt(const Vec3& r_cw, const Vec3& target, double distance) {
  const Mat3 cRw = rotationFromVector(r_cw);
  const Vec3 z_w = cRw.transpose().col(2);  // optical axis in the world
  const Vec3 c_w = target - distance * z_w;
  Vec6 e;
  e.head<3>() = -cRw * c_w;
  e.tail<3>() = r_cw;
  return e;
}

/// Rotation vector of a camera at c_w looking at target (x right, y down, z forward; world z up).
inline Vec3 lookAtRotation(const Vec3& c_w, const Vec3& target) {
  const Vec3 z = (target - c_w).normalized();
  Vec3 x = z.cross(Vec3::UnitZ());
  if (x.norm() < 1e-6) x = Vec3::UnitX();
  x.normalize();
  const Vec3 y = z.cross(x);
  Mat3 wRc;
  wRc << x, y, z;
  return vectorFromRotation(wRc.transpose());
}

/// A model with the given DH table, `cameras` cameras 2.5 m from (0, 0, 0.3) on a ring (so
/// every reachable feature is in front of every camera), `features` features within 5 cm of
/// a point 8 cm in front of the flange (feature 0 exactly at the flange origin).
inline Model makeModel(const Eigen::Matrix<double, Eigen::Dynamic, 4>& dh, int cameras, int features,
                       std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Model m;
  m.dh = dh;
  m.base << 0.05 * u(rng), 0.05 * u(rng), 0.02 * u(rng), 0.1 * u(rng), 0.1 * u(rng), 0.3 * u(rng);
  m.features.resize(3, features);
  for (int j = 0; j < features; ++j)
    m.features.col(j) = j == 0 ? Vec3::Zero() : Vec3(0.05 * u(rng), 0.05 * u(rng), 0.08 + 0.05 * u(rng));
  const Vec3 target(0, 0, 0.3);
  for (int c = 0; c < cameras; ++c) {
    Camera k;
    k.name = "cam" + std::to_string(c);
    k.width = 640;
    k.height = 480;
    k.fx = 700 + 300 * c + 20 * u(rng);
    k.fy = k.fx * (1 + 0.01 * u(rng));
    k.cx = 320 + 10 * u(rng);
    k.cy = 240 + 10 * u(rng);
    const double az = 2 * M_PI * c / cameras + 0.3;
    const Vec3 c_w = target + Vec3(2.5 * std::cos(az), 2.5 * std::sin(az), 0.8 + 0.2 * c);
    k.extrinsics = cameraAt(lookAtRotation(c_w, target), target, (target - c_w).norm());
    m.cameras.push_back(k);
  }
  m.validate();
  return m;
}

/// Joints drawn uniformly in [-range, range].
inline Eigen::VectorXd randomJoints(int dof, double range, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-range, range);
  Eigen::VectorXd q(dof);
  for (int i = 0; i < dof; ++i) q[i] = u(rng);
  return q;
}

}  // namespace dvs::test
