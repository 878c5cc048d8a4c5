// Initialisation of the learner from nothing but joints and pixels (internal to learn.cpp;
// exposed for tests). This is the one interface; each algorithm has its own source,
// named in the "----" line above its declarations.
//
// 1. factorizeCamera: the rigid feature set moving in front of one fixed camera is a
//    structure-from-motion problem. Under weak perspective (the marker is small next to its
//    distance) the image of feature j in sample k is  s_k [r1_k; r2_k] F_j + b_k;  affine
//    factorisation with missing data (a complete block, then resection / intersection, then
//    alternation) and the metric upgrade give the structure F, rotations R_k and scales s_k,
//    up to the global Necker reflection: both branches are returned.
//    For features in one plane, planarStart takes its place.
// 2. fitPoe: the rotations R_k(q_k) are a product of exponentials of the joint axes; a linear
//    fit of log(R_k R_r^T) against q_k - q_r then a Gauss-Newton refinement gives the axes.
//    Given the axes, the object's positions t_k = [(b_k - c)/s_k, f/s_k] are linear in the
//    points on the axes AND in the unknown focal length f: one linear solve gives both.
// 3. dhFromPoe: the joint axes as lines become a standard DH table (common normals).
// 4. resectCamera: a further camera from 3D points predicted by a model (DLT, RQ).
#pragma once

#include <string>
#include <vector>

#include "dvs/formats.hpp"

namespace dvs::init {

struct Factorization {
  std::vector<int> samples;     ///< dataset sample indices that were solved
  std::vector<Mat3> R;          ///< object-to-camera rotation per solved sample
  std::vector<double> s;        ///< weak-perspective scale per solved sample (px per unit)
  std::vector<Vec2> b;          ///< image of the object origin per solved sample
  Eigen::Matrix3Xd F;           ///< structure, unit RMS radius, centroid at origin
  std::vector<char> known;      ///< per feature: F column is valid
  double residual_px = 0;       ///< mean affine reprojection error
};

// ---- 1. affine factorisation: init_factorize.cpp

/// Both reflection branches, with the views of camera `cam` (the structure is found from the
/// views of every camera); false (with *why) when the data cannot be factorised (too few
/// samples/features, planar or degenerate structure).
bool factorizeCamera(const Dataset& d, int cam, Factorization out[2], std::string* why);

// ---- the planar start: init_planar.cpp

/// Start for features that lie in one plane (a single tag), where affine factorisation cannot
/// recover the structure: with focal length `f` (principal point at the image centre), the
/// plane's normal in a reference view of camera `cam` (one that sees most features: the first,
/// and the two whose features spread widest, the best start kept) is searched on a grid; the
/// right normal makes every other view's homography a rigid pose. Returns the views of
/// camera `cam` as a Factorization (rotations, and s = f/Z, b = the image of the object
/// origin, so that fitPoe applies) and *cost, the mean reprojection error of the poses (px).
bool planarStart(const Dataset& d, int cam, double f, Factorization& out, double* cost, std::string* why);

/// Homography H with uv ~ H [x y 1]^T from plane points P (x, y) and their pixels, by
/// normalised DLT (Hartley); H is defined up to scale. false with fewer than 4 points or a
/// non-finite result. planarStart's pose of each view comes from it.
bool homographyDlt(const std::vector<Vec2>& P, const std::vector<Vec2>& uv, Mat3& H);

// ---- 2. product of exponentials: init_poe.cpp

struct PoeFit {
  Eigen::VectorXd q_ref;        ///< reference joints
  Eigen::Matrix3Xd omega;       ///< unit joint axes at q_ref, camera frame
  Eigen::Matrix3Xd point;       ///< a point on each axis, camera frame
  Mat3 R_ref;                   ///< object rotation at q_ref
  Vec3 t_ref;                   ///< object origin at q_ref
  double focal = 0;             ///< focal length from the linear solve (px)
  double residual = 0;          ///< RMS translation misfit relative to the motion's spread
  std::vector<char> moving;     ///< per joint: the joint moved enough to be identified
};

/// Fits the product-of-exponentials kinematics to a factorisation; false if it fails.
/// fixed_focal > 0 imposes the focal length instead of solving for it.
/// fitPoeRotations then fitPoeTranslations.
bool fitPoe(const Dataset& d, const Factorization& f, double cx, double cy, PoeFit& out, std::string* why,
            double fixed_focal = 0);

/// The axes from the rotations alone: q_ref, omega, R_ref and moving. They do not depend on
/// the focal length, so one fit serves every focal length tried on the same factorisation.
bool fitPoeRotations(const Dataset& d, const Factorization& f, PoeFit& out, std::string* why);

/// Given out's axes (fitPoeRotations on the same factorisation): the points on the axes,
/// t_ref, the focal length (or fixed_focal > 0) and the residual.
bool fitPoeTranslations(const Dataset& d, const Factorization& f, double cx, double cy, PoeFit& out,
                        std::string* why, double fixed_focal = 0);

// ---- 3. DH extraction: init_dh.cpp

/// Standard DH model (dh, base, features in the flange frame) equivalent to a PoE fit, in the
/// camera's frame; theta_offset and d of the first joint and the whole last link are zero
/// (they are absorbed by the base and the structure). Consecutive axes whose directions differ
/// by less than parallel_tol (radians) are taken as parallel.
Model dhFromPoe(const PoeFit& p, const Eigen::Matrix3Xd& F_object, double parallel_tol = 1e-6);

// ---- 4. camera resection: init_resect.cpp

/// Camera (intrinsics and cTw) from world points and their pixels, by normalised DLT and RQ
/// decomposition; false when degenerate (fewer than 6 points or rank deficient).
bool resectCamera(const std::vector<Vec3>& X, const std::vector<Vec2>& uv, Camera& cam);

}  // namespace dvs::init
