// The DurableVS generative model: joints -> pixels.
//
//   wTe(q) = wTb * A_1(q_1) * ... * A_n(q_n)         (DH kinematics with a learned base)
//   M_j    = wTe(q) * F_j                             (rigid features on the end effector)
//   [X Y Z]^T = ciTw * M_j,  u = fx X/Z + cx,  v = fy Y/Z + cy   (pinhole camera i)
//
// A camera may carry a Brown-Conrady lens distortion (OpenCV's k1, k2, p1, p2), applied to
// the normalized coordinates x = X/Z, y = Y/Z before the intrinsics:
//   r2 = x^2 + y^2,  s = 1 + k1 r2 + k2 r2^2,
//   x' = x s + 2 p1 x y + p2 (r2 + 2 x^2),  y' = y s + p1 (r2 + 2 y^2) + 2 p2 x y,
//   u = fx x' + cx,  v = fy y' + cy.
// Zero distortion is the pinhole camera exactly (files: durablevs-model/2 only when distorted).
//
// A_i(q) = Rz(q + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (standard DH). Pixels: u right,
// v down, origin at the centre of the top-left pixel. Frames: w world, b robot base, e end
// effector (flange), c camera (ViSP convention: x right, y down, z forward).
//
// The parameters are one value type (Model); per-call scratch lives in a Workspace that hot
// loops reuse, so that forward() and the Jacobians allocate nothing.
#pragma once

#include <string>
#include <vector>

#include "dvs/geometry.hpp"

namespace dvs {

/// A pinhole camera, with an optional lens distortion. extrinsics = ciTw as [t, r].
struct Camera {
  std::string name;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Vec6 extrinsics = Vec6::Zero();
  Eigen::Vector4d distortion = Eigen::Vector4d::Zero();  ///< [k1, k2, p1, p2]; zero: none
  bool distorted() const { return !(distortion.array() == 0).all(); }
};

/// The centre of an image of width x height pixels, pixel centres at integer coordinates:
/// where a camera's principal point usually is.
inline Vec2 imageCentre(int width, int height) { return Vec2(0.5 * width - 0.5, 0.5 * height - 0.5); }
/// A pixel within the camera's image: between the first and last pixel centres.
inline bool insideImage(const Camera& cam, double u, double v) {
  return u >= 0 && v >= 0 && u <= cam.width - 1 && v <= cam.height - 1;
}

/// The learned (or true) model. Parameter vector layout (see offset functions):
///   base(6) | dh(4n, row-major [theta_offset, d, a, alpha]) | features(3m) |
///   per camera: [fx, fy, cx, cy, tx, ty, tz, rx, ry, rz, k1, k2, p1, p2] (14c)
struct Model {
  Vec6 base = Vec6::Zero();                 ///< wTb as [t, r]
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh;  ///< one row per joint
  Eigen::Matrix3Xd features;                ///< F_j in the end-effector frame (columns)
  std::vector<Camera> cameras;

  int dof() const { return static_cast<int>(dh.rows()); }
  int numFeatures() const { return static_cast<int>(features.cols()); }
  int numCameras() const { return static_cast<int>(cameras.size()); }

  int numParams() const { return 6 + 4 * dof() + 3 * numFeatures() + kCameraParams * numCameras(); }
  static constexpr int kCameraParams = 14;  ///< intrinsics (4), extrinsics (6), distortion (4)
  static constexpr int offsetBase() { return 0; }
  int offsetDh(int joint) const { return 6 + 4 * joint; }
  int offsetFeature(int j) const { return 6 + 4 * dof() + 3 * j; }
  int offsetCamera(int c) const { return 6 + 4 * dof() + 3 * numFeatures() + kCameraParams * c; }

  Eigen::VectorXd toParams() const;
  /// Sets every parameter from x (size numParams()).
  void fromParams(const Eigen::VectorXd& x);

  /// Throws std::invalid_argument naming the first problem (non-finite number, bad camera).
  void validate() const;
};

/// A camera with both focal lengths negative is upside down: turned half a turn about its
/// optical axis (camera-frame X, Y -> -X, -Y), with both focal lengths and the lens's
/// tangential terms p1, p2 negated, it predicts every pixel as before, as a valid camera. Turns
/// c so and returns true; false (c unchanged) for any other camera (one negative focal length
/// is a mirror image, which no camera makes).
bool turnUpright(Camera& c);

/// A model whose every camera has exactly one negative focal length sees a mirror image of
/// its world: the model of that world's reflection (through the xy plane of every frame: DH
/// rows (theta, -d, a, -alpha), features and base reflected, each camera's image axis of the
/// negative focal length reflected with it) predicts every pixel as before, with positive
/// focal lengths. Reflects m so and returns true; false (m unchanged) when some camera is not
/// a mirror (then no reflection makes every camera valid).
bool reflectMirroredModel(Model& m);

/// Jacobians of one predicted pixel (u, v).
struct PixelJacobians {
  Eigen::Matrix<double, 2, Eigen::Dynamic> dq;   ///< w.r.t. the joints (2 x n)
  Eigen::Matrix<double, 2, 6> dbase;             ///< w.r.t. the base pose [t, r]
  Eigen::Matrix<double, 2, Eigen::Dynamic> ddh;  ///< w.r.t. the DH table (2 x 4n, row-major)
  Mat23 dfeature;                                ///< w.r.t. this feature F_j
  Eigen::Matrix<double, 2, 4> dintrinsics;       ///< w.r.t. [fx, fy, cx, cy]
  Eigen::Matrix<double, 2, 6> dextrinsics;       ///< w.r.t. this camera's [t, r]
  Eigen::Matrix<double, 2, 4> ddistortion;       ///< w.r.t. [k1, k2, p1, p2]
  void resize(int dof) {
    dq.resize(2, dof);
    ddh.resize(2, 4 * dof);
  }
};

/// Scratch of the forward model; sized for one model shape, reused across calls.
struct Workspace {
  Workspace() = default;
  explicit Workspace(const Model& m) { resize(m); }
  void resize(const Model& m);

  std::vector<Iso3> frames;  ///< frames[0] = wTb, frames[i] = wTb A_1..A_i (frames[n] = wTe)
  std::vector<Iso3> cTw;     ///< per camera, from the extrinsics
  std::vector<Mat3> baseJl;  ///< left Jacobian of the base rotation (one element)
  std::vector<Mat3> camJl;   ///< left Jacobian per camera rotation
  Eigen::Matrix3Xd p_w;      ///< features in the world
  PixelJacobians J;          ///< scratch for callers
};

/// Updates the camera transforms cached in ws (call after changing a model's cameras).
void updateCameras(const Model& m, Workspace& ws);

/// Kinematics and features in the world for joints q (size dof); also updates cameras.
void forward(const Model& m, const Eigen::Ref<const Eigen::VectorXd>& q, Workspace& ws);

/// End-effector pose wTe after forward().
inline const Iso3& endEffector(const Workspace& ws) { return ws.frames.back(); }

/// Projection of a world point by camera `c` with cached transform cTw. Returns false (and
/// leaves outputs untouched) when the point is not in front of the camera (Z <= 1e-9).
/// Optional outputs: d(uv)/d(p_w), d(uv)/d[fx fy cx cy]; X_c is the camera-frame point;
/// d(uv)/d[k1 k2 p1 p2].
bool projectPoint(const Camera& c, const Iso3& cTw, const Vec3& p_w, Vec2& uv, Mat23* duv_dpw = nullptr,
                  Eigen::Matrix<double, 2, 4>* duv_dintr = nullptr, Vec3* X_c = nullptr,
                  Eigen::Matrix<double, 2, 4>* duv_ddist = nullptr);

/// The normalized pinhole coordinates (x, y) = (X/Z, Y/Z) of the ray that camera c's lens
/// bends onto pixel (u, v): the inverse of the distortion, by fixed-point iteration (as
/// OpenCV's undistortPoints; exact to ~1e-12 for lenses that do not fold the image). Without
/// distortion, ((u - cx)/fx, (v - cy)/fy).
Vec2 normalizedFromPixel(const Camera& c, double u, double v);

/// Pixel of feature j in camera c after forward(); false when behind the camera.
bool project(const Model& m, const Workspace& ws, int c, int j, Vec2& uv);

/// Pixel and all of its analytic Jacobians after forward(); false when behind the camera.
bool projectWithJacobians(const Model& m, const Workspace& ws, int c, int j, Vec2& uv, PixelJacobians& J);

/// Pixel and its Jacobian w.r.t. the joints only (2 x n, the servo's feature Jacobian).
bool projectWithJointJacobian(const Model& m, const Workspace& ws, int c, int j, Vec2& uv,
                              Eigen::Ref<Eigen::Matrix<double, 2, Eigen::Dynamic>> dq);

/// Spatial velocity Jacobian of the end effector in the world frame (6 x n): rows 0-2 the
/// linear velocity of the end-effector body's point at the world origin, rows 3-5 the
/// angular velocity (ViSP's fJe with f = world). Requires forward().
void spatialJacobian(const Model& m, const Workspace& ws, Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> J);

/// Geometric Jacobian at the flange point (6 x n): linear velocity of the origin of e and
/// angular velocity, both in world coordinates. Requires forward().
void flangeJacobian(const Model& m, const Workspace& ws, Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> J);

/// Derivatives of a world point p_w = wTe(q) * F rigidly attached to the end effector, after
/// forward(): w.r.t. the base pose [t, r] (3 x 6) and the DH table (3 x 4n, row-major).
void endEffectorPointJacobians(const Model& m, const Workspace& ws, const Vec3& p_w,
                               Eigen::Ref<Eigen::Matrix<double, 3, 6>> dbase,
                               Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> ddh);

}  // namespace dvs
