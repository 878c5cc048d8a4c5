// Kinematics as a chain of general link frames: the learner's internal parametrisation
// (internal to learn.cpp; exposed for tests).
//
// Standard DH is ill-conditioned for consecutive (nearly) parallel axes (UR arms, joints 2-3-4):
// tilting axis i+1 about the y axis of frame i moves the common normal towards infinity, so an
// optimiser over [theta, d, a, alpha] stalls. Here every link keeps a fixed transform L_i and is
// perturbed at its distal frame by the four motions that move the next joint's axis as a line
// (Hayati's extra rotation about y among them), which are well defined whatever the geometry:
//
//   wTe(q) = B P(x_0) * prod_{i=1..n} Rz(q_i) L_i P(x_i),   x_n = 0 (absorbed by the structure),
//   P([tx, ty, rx, ry]) = poseToIso([tx, ty, 0, rx, ry, 0]).
//
// Rotation about and translation along the next joint's axis are left out: they commute with that
// joint and are absorbed downstream (the same gauge as DH's theta_1, d_1 and last link). The free
// vector x has 4 entries per block: the base (block 0) and links 1..n-1, 4n in all, as many as the
// DH table's free entries. A DH model converts exactly in (L_i = A_i(0), x = 0) and back
// (toDh: the joint axes at q = 0 as lines, their common normals), predicting the same pixels.
#pragma once

#include <string>
#include <vector>

#include "dvs/model.hpp"

namespace dvs::chain {

struct Chain {
  Iso3 base = Iso3::Identity();  ///< B (wTb before its perturbation)
  std::vector<Iso3> link;        ///< L_i, one per joint
  int dof() const { return static_cast<int>(link.size()); }
  int numParams() const { return 4 * dof(); }
};

/// Scratch of forward(); sized by the first call.
struct Frames {
  std::vector<Iso3> pre;    ///< per block b: the frame before P(x_b), world
  std::vector<Mat3> preJl;  ///< per block: pre[b].linear() * leftJacobianSO3([rx, ry, 0])
  std::vector<Iso3> W;      ///< W[0] = B P(x_0), W[i] = frame after link i (W[n] = wTe)
};

/// P(x) of one block: poseToIso([x0, x1, 0, x2, x3, 0]).
Iso3 perturbation(const double* x);

/// The chain of a DH model (exact): B = base, L_i = A_i(q_i = 0), x = 0.
Chain fromDh(const Model& m);

/// Frames at joints q with free vector x (size 4 dof).
void forward(const Chain& c, const double* x, const Eigen::Ref<const Eigen::VectorXd>& q, Frames& f);

/// d p_w / d x (3 x 4 dof) for a world point p_w rigidly attached to the end effector, after forward().
void pointJacobian(const Frames& f, const Vec3& p_w, Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> J);

/// The chain with x folded into its links (a new start at x = 0).
Chain fold(const Chain& c, const double* x);

/// A geometry of two consecutive joint axes, as arms are built: parallel, or perpendicular and
/// often meeting. `link` is the chain's block between them: axis `link` (1-based) and axis
/// `link + 1`.
struct AxisGeometry {
  enum Kind {
    Parallel,       ///< the same direction, or the opposite (DH alpha 0 or 180 degrees)
    Perpendicular,  ///< alpha +-90 degrees
    Intersecting,   ///< perpendicular, and the axes meet (DH a = 0 as well)
  } kind = Parallel;
  int link = 1;
};
/// "2-3 parallel", "1-2 perpendicular", "4-5 perpendicular, intersecting" (joints 1-based).
std::string toString(const AxisGeometry& g);

/// How far link T (a block's link with its perturbation) is from geometry `kind`: the next
/// axis' direction across the axis before (2 residuals, Parallel) or along it (1); for
/// Intersecting also the distance between the axes (2nd). Returns the count.
int axisResiduals(AxisGeometry::Kind kind, const Iso3& T, double r[2]);

/// The geometries of `c`'s consecutive axes at x = 0 within `angle_rad` of parallel or
/// perpendicular; perpendicular ones as Intersecting when the axes also pass within `dist` of
/// each other.
std::vector<AxisGeometry> nearCanonicalAxes(const Chain& c, double angle_rad, double dist);

/// A DH model with the same end-effector motion: base, dh and the features given in the
/// chain's end-effector frame re-expressed in the DH flange frame; cameras copied from `cams`.
/// DH's joint 1 theta/d and last link are zero. Consecutive axes closer to parallel than
/// 1e-9 rad are taken as parallel.
Model toDh(const Chain& c, const Eigen::Matrix3Xd& features_e, const std::vector<Camera>& cams);

}  // namespace dvs::chain
