// Servo controllers that run ViSP's vpServo (3.5) in eye-to-hand mode, EYETOHAND_L_cVf_fJe:
//
//   qdot = lambda * pinv(L cVf fJe) * (s - s*),   and the features move as  sdot = -L cVf fJe qdot
//
// with L the k x 6 interaction matrix w.r.t. the camera velocity, cVf the twist transform from
// the world frame f to the camera, fJe the spatial Jacobian of the end effector in f (linear
// rows: velocity of the body point at the origin of f). Several cameras are stacked as one
// vpGenericFeature per camera whose interaction matrix is L_i * c_iVf, with cVf = identity and
// fJe shared. A feature missing in the current or target detections gets zero rows and zero
// error (pinv([A; 0]) = [pinv(A) 0], so this equals dropping it). No ViSP type appears here.
//
// Pixel interaction matrix of a point with camera coordinates (X, Y, Z), x = X/Z, y = Y/Z:
//   L_u = fx [-1/Z, 0, x/Z, x y, -(1 + x^2),  y]
//   L_v = fy [0, -1/Z, y/Z, 1 + y^2, -x y,   -x]
#pragma once

#include <memory>

#include "dvs/controllers.hpp"
#include "dvs/model.hpp"
#include "dvs/servo.hpp"

namespace dvs::visp {

/// `learned-jacobian`: L_i (pixels, from the learned intrinsics and the depth of the learned
/// feature in camera i), c_iVf from the learned extrinsics, fJe = dvs::spatialJacobian() of the
/// learned kinematics; s = detected pixels, s* = target pixels. Works for any dof (6, 7).
std::unique_ptr<Controller> makeLearnedJacobianController(const Model& learned, double gain);

/// `calibrated-visp`: classical IBVS with vpFeaturePoint (normalised coordinates from the
/// calibrated intrinsics, depth Z from the calibrated model at the measured joints), c_iVf from
/// the calibrated extrinsics (hand-eye), fJe from the calibrated model's kinematics (meant to be
/// the datasheet DH) and its features (the datasheet marker geometry).
std::unique_ptr<Controller> makeCalibratedVispController(const Model& calibrated, double gain);

/// Adds learned-jacobian and calibrated-visp to a controller registry.
void addVispControllers(ControllerRegistry& r);

/// The stacked task Jacobian -L cVf fJe (rows 2 (c M + j) + {0, 1} for camera c, feature j;
/// 2 C M x n) that the learned-jacobian controller hands to vpServo at joints q, as read back
/// from vpServo::getTaskJacobian() after one computeControlLaw() with every feature visible.
/// It should equal the model's own pixel Jacobian d(u, v)/dq (dvs::projectWithJointJacobian).
Eigen::MatrixXd learnedTaskJacobianFromVisp(const Model& learned, const Eigen::VectorXd& q);

/// Mean wall time (seconds) of one learned-jacobian control step (model Jacobians + vpServo
/// computeControlLaw) on `m` over `iterations` steps at configurations near q0 (whose
/// features should be in front of the cameras).
double benchControlStepSeconds(const Model& m, const Eigen::VectorXd& q0, int iterations = 2000);

/// The same on a built-in UR5-like model with 2 cameras and 12 features (for `dvs bench`).
double benchControlStepSeconds(int iterations = 2000);

}  // namespace dvs::visp
