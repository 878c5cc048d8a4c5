#include "dvs/model.hpp"

#include <cmath>
#include <stdexcept>

namespace dvs {

Eigen::VectorXd Model::toParams() const {
  Eigen::VectorXd x(numParams());
  x.segment<6>(0) = base;
  for (int i = 0; i < dof(); ++i) x.segment<4>(offsetDh(i)) = dh.row(i).transpose();
  for (int j = 0; j < numFeatures(); ++j) x.segment<3>(offsetFeature(j)) = features.col(j);
  for (int c = 0; c < numCameras(); ++c) {
    const Camera& cam = cameras[c];
    const int o = offsetCamera(c);
    x[o] = cam.fx;
    x[o + 1] = cam.fy;
    x[o + 2] = cam.cx;
    x[o + 3] = cam.cy;
    x.segment<6>(o + 4) = cam.extrinsics;
    x.segment<4>(o + 10) = cam.distortion;
  }
  return x;
}

void Model::fromParams(const Eigen::VectorXd& x) {
  if (x.size() != numParams()) throw std::invalid_argument("Model::fromParams: wrong parameter count");
  base = x.segment<6>(0);
  for (int i = 0; i < dof(); ++i) dh.row(i) = x.segment<4>(offsetDh(i)).transpose();
  for (int j = 0; j < numFeatures(); ++j) features.col(j) = x.segment<3>(offsetFeature(j));
  for (int c = 0; c < numCameras(); ++c) {
    Camera& cam = cameras[c];
    const int o = offsetCamera(c);
    cam.fx = x[o];
    cam.fy = x[o + 1];
    cam.cx = x[o + 2];
    cam.cy = x[o + 3];
    cam.extrinsics = x.segment<6>(o + 4);
    cam.distortion = x.segment<4>(o + 10);
  }
}

void Model::validate() const {
  if (dof() < 1) throw std::invalid_argument("model has no joints");
  if (numFeatures() < 1) throw std::invalid_argument("model has no features");
  if (numCameras() < 1) throw std::invalid_argument("model has no cameras");
  if (!base.allFinite()) throw std::invalid_argument("base pose is not finite");
  for (int i = 0; i < dof(); ++i)
    if (!dh.row(i).allFinite()) throw std::invalid_argument("dh row " + std::to_string(i) + " is not finite");
  for (int j = 0; j < numFeatures(); ++j)
    if (!features.col(j).allFinite())
      throw std::invalid_argument("feature " + std::to_string(j) + " is not finite");
  for (int c = 0; c < numCameras(); ++c) {
    const Camera& k = cameras[c];
    const std::string who = "camera " + std::to_string(c) + " (" + k.name + ")";
    if (k.width <= 0 || k.height <= 0) throw std::invalid_argument(who + ": width and height must be positive");
    if (!(std::isfinite(k.fx) && std::isfinite(k.fy) && std::isfinite(k.cx) && std::isfinite(k.cy)) ||
        !k.extrinsics.allFinite() || !k.distortion.allFinite())
      throw std::invalid_argument(who + ": parameters are not finite");
    if (!(k.fx > 0 && k.fy > 0)) throw std::invalid_argument(who + ": focal length must be > 0 (fx, fy)");
  }
}

bool turnUpright(Camera& c) {
  if (!(c.fx < 0 && c.fy < 0)) return false;
  c.fx = -c.fx;
  c.fy = -c.fy;
  c.distortion.tail<2>() = -c.distortion.tail<2>();
  Iso3 half_turn = Iso3::Identity();
  half_turn.linear() = Eigen::AngleAxisd(kPi, Vec3::UnitZ()).toRotationMatrix();
  c.extrinsics = isoToPose(half_turn * poseToIso(c.extrinsics));
  return true;
}

bool reflectMirroredModel(Model& m) {
  if (m.cameras.empty()) return false;
  for (const Camera& c : m.cameras)
    if (!((c.fx < 0) != (c.fy < 0))) return false;
  // the world, every link frame and the end effector's reflected through their xy plane (S);
  // a camera's frame through the plane of its optical axis and the image axis of its positive
  // focal length (C = diag(-1, 1, 1) for a negative fx): C E S maps the reflected world to the
  // reflected camera frame
  const Mat3 S = Eigen::Vector3d(1, 1, -1).asDiagonal();
  auto reflect = [](const Mat3& left, const Vec6& pose, const Mat3& right) {
    const Iso3 T = poseToIso(pose);
    Iso3 R = Iso3::Identity();
    R.linear() = left * T.linear() * right;
    R.translation() = left * T.translation();
    return isoToPose(R);
  };
  m.base = reflect(S, m.base, S);
  m.dh.col(1) = -m.dh.col(1);
  m.dh.col(3) = -m.dh.col(3);
  m.features = S * m.features;
  for (Camera& c : m.cameras) {
    const bool x = c.fx < 0;
    const Mat3 C = Eigen::Vector3d(x ? -1 : 1, x ? 1 : -1, 1).asDiagonal();
    c.extrinsics = reflect(C, c.extrinsics, S);
    (x ? c.fx : c.fy) *= -1;
    // the lens's tangential term of the reflected image axis changes sign: p2 with x, p1 with y
    c.distortion[x ? 3 : 2] *= -1;
  }
  return true;
}

void Workspace::resize(const Model& m) {
  frames.assign(m.dof() + 1, Iso3::Identity());
  cTw.assign(m.numCameras(), Iso3::Identity());
  baseJl.assign(1, Mat3::Identity());
  camJl.assign(m.numCameras(), Mat3::Identity());
  p_w.resize(3, m.numFeatures());
  J.resize(m.dof());
}

void updateCameras(const Model& m, Workspace& ws) {
  for (int c = 0; c < m.numCameras(); ++c) {
    ws.cTw[c] = poseToIso(m.cameras[c].extrinsics);
    ws.camJl[c] = leftJacobianSO3(m.cameras[c].extrinsics.tail<3>());
  }
}

void forward(const Model& m, const Eigen::Ref<const Eigen::VectorXd>& q, Workspace& ws) {
  const int n = m.dof();
  if (static_cast<int>(ws.frames.size()) != n + 1 || static_cast<int>(ws.cTw.size()) != m.numCameras() ||
      ws.p_w.cols() != m.numFeatures())
    ws.resize(m);
  ws.frames[0] = poseToIso(m.base);
  ws.baseJl[0] = leftJacobianSO3(m.base.tail<3>());
  for (int i = 0; i < n; ++i) {
    const auto r = m.dh.row(i);
    ws.frames[i + 1] = ws.frames[i] * dhTransform(q[i] + r[0], r[1], r[2], r[3]);
  }
  const Iso3& wTe = ws.frames[n];
  for (int j = 0; j < m.numFeatures(); ++j) ws.p_w.col(j) = wTe * m.features.col(j);
  updateCameras(m, ws);
}

namespace {

// The Brown-Conrady lens L = [k1, k2, p1, p2] at normalized (x, y) (model.hpp): the radial
// factor s and the tangential offset t of the distorted point (x s + t_x, y s + t_y).
void lensTerms(const Eigen::Vector4d& L, double x, double y, double& s, Vec2& t) {
  const double r2 = x * x + y * y;
  s = 1 + r2 * (L[0] + L[1] * r2);
  t << 2 * L[2] * x * y + L[3] * (r2 + 2 * x * x), L[2] * (r2 + 2 * y * y) + 2 * L[3] * x * y;
}

}  // namespace

bool projectPoint(const Camera& c, const Iso3& cTw, const Vec3& p_w, Vec2& uv, Mat23* duv_dpw,
                  Eigen::Matrix<double, 2, 4>* duv_dintr, Vec3* X_c, Eigen::Matrix<double, 2, 4>* duv_ddist) {
  const Vec3 X = cTw * p_w;
  if (!(X.z() > 1e-9)) return false;
  const double iz = 1.0 / X.z();
  const double xn = X.x() * iz, yn = X.y() * iz;
  const bool lens = c.distorted();
  double xd = xn, yd = yn;
  if (lens) {
    double s;
    Vec2 t;
    lensTerms(c.distortion, xn, yn, s, t);
    xd = xn * s + t.x();
    yd = yn * s + t.y();
  }
  uv << c.fx * xd + c.cx, c.fy * yd + c.cy;
  if (duv_dpw) {
    Mat23 dX;  // d(uv)/dX: the pinhole's, through D = d(xd, yd)/d(xn, yn) with a lens
    dX << c.fx * iz, 0, -c.fx * xn * iz, 0, c.fy * iz, -c.fy * yn * iz;
    if (lens) {
      const double k1 = c.distortion[0], k2 = c.distortion[1], p1 = c.distortion[2], p2 = c.distortion[3];
      const double r2 = xn * xn + yn * yn, s = 1 + r2 * (k1 + k2 * r2), ds = k1 + 2 * k2 * r2;  // ds: ds/dr2
      const double off = 2 * xn * yn * ds + 2 * p1 * xn + 2 * p2 * yn;
      Eigen::Matrix2d D;
      D << s + 2 * xn * xn * ds + 2 * p1 * yn + 6 * p2 * xn, off, off, s + 2 * yn * yn * ds + 6 * p1 * yn + 2 * p2 * xn;
      Mat23 dn;  // d(xn, yn)/dX
      dn << iz, 0, -xn * iz, 0, iz, -yn * iz;
      dX = Eigen::Vector2d(c.fx, c.fy).asDiagonal() * D * dn;
    }
    *duv_dpw = dX * cTw.linear();
  }
  if (duv_dintr) *duv_dintr << xd, 0, 1, 0, 0, yd, 0, 1;
  if (duv_ddist) {
    const double r2 = xn * xn + yn * yn;
    *duv_ddist << c.fx * xn * r2, c.fx * xn * r2 * r2, c.fx * 2 * xn * yn, c.fx * (r2 + 2 * xn * xn),
        c.fy * yn * r2, c.fy * yn * r2 * r2, c.fy * (r2 + 2 * yn * yn), c.fy * 2 * xn * yn;
  }
  if (X_c) *X_c = X;
  return true;
}

Vec2 normalizedFromPixel(const Camera& c, double u, double v) {
  const Vec2 d((u - c.cx) / c.fx, (v - c.cy) / c.fy);
  if (!c.distorted()) return d;
  Vec2 n = d;  // the fixed point of n = (d - t(n)) / s(n)
  for (int it = 0; it < 50; ++it) {
    double s;
    Vec2 t;
    lensTerms(c.distortion, n.x(), n.y(), s, t);
    const Vec2 next = (d - t) / s;
    const bool done = (next - n).cwiseAbs().sum() < 1e-14;
    n = next;
    if (done) break;
  }
  return n;
}

bool project(const Model& m, const Workspace& ws, int c, int j, Vec2& uv) {
  return projectPoint(m.cameras[c], ws.cTw[c], ws.p_w.col(j), uv);
}

bool projectWithJointJacobian(const Model& m, const Workspace& ws, int c, int j, Vec2& uv,
                              Eigen::Ref<Eigen::Matrix<double, 2, Eigen::Dynamic>> dq) {
  Mat23 G;
  const Vec3 p = ws.p_w.col(j);
  if (!projectPoint(m.cameras[c], ws.cTw[c], p, uv, &G)) return false;
  for (int i = 0; i < m.dof(); ++i) {
    const Iso3& F = ws.frames[i];  // joint i rotates about the z axis of frame i-1 (= frames[i])
    const Vec3 z = F.linear().col(2);
    dq.col(i) = G * z.cross(p - F.translation());
  }
  return true;
}

bool projectWithJacobians(const Model& m, const Workspace& ws, int c, int j, Vec2& uv, PixelJacobians& J) {
  const int n = m.dof();
  Mat23 G;
  Vec3 X;
  const Vec3 p = ws.p_w.col(j);
  if (!projectPoint(m.cameras[c], ws.cTw[c], p, uv, &G, &J.dintrinsics, &X, &J.ddistortion)) return false;
  if (J.dq.cols() != n) J.resize(n);
  for (int i = 0; i < n; ++i) {
    const Iso3& Fp = ws.frames[i];      // frame i-1: joint axis z, origin o
    const Iso3& Fi = ws.frames[i + 1];  // frame i: x axis after Rz Tz
    const Vec3 z = Fp.linear().col(2);
    const Vec3 x = Fi.linear().col(0);
    const Vec2 gq = G * z.cross(p - Fp.translation());
    J.dq.col(i) = gq;
    J.ddh.col(4 * i + 0) = gq;                                   // theta_offset
    J.ddh.col(4 * i + 1) = G * z;                                // d
    J.ddh.col(4 * i + 2) = G * x;                                // a
    J.ddh.col(4 * i + 3) = G * x.cross(p - Fi.translation());    // alpha
  }
  J.dbase = poseJacobian(G, p - ws.frames[0].translation(), ws.baseJl[0]);
  J.dfeature = G * ws.frames[n].linear();
  J.dextrinsics = cameraPoseJacobian(G, ws.cTw[c], X, ws.camJl[c]);
  return true;
}

void spatialJacobian(const Model& m, const Workspace& ws, Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> J) {
  for (int i = 0; i < m.dof(); ++i) {
    const Iso3& F = ws.frames[i];
    const Vec3 z = F.linear().col(2);
    // velocity of the body point at the world origin: w x (0 - o) = -z x o
    J.block<3, 1>(0, i) = -z.cross(F.translation());
    J.block<3, 1>(3, i) = z;
  }
}

void flangeJacobian(const Model& m, const Workspace& ws, Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> J) {
  const Vec3 pe = ws.frames.back().translation();
  for (int i = 0; i < m.dof(); ++i) {
    const Iso3& F = ws.frames[i];
    const Vec3 z = F.linear().col(2);
    J.block<3, 1>(0, i) = z.cross(pe - F.translation());
    J.block<3, 1>(3, i) = z;
  }
}

void endEffectorPointJacobians(const Model& m, const Workspace& ws, const Vec3& p,
                               Eigen::Ref<Eigen::Matrix<double, 3, 6>> dbase,
                               Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> ddh) {
  for (int i = 0; i < m.dof(); ++i) {
    const Iso3& Fp = ws.frames[i];
    const Iso3& Fi = ws.frames[i + 1];
    const Vec3 z = Fp.linear().col(2);
    const Vec3 x = Fi.linear().col(0);
    ddh.col(4 * i + 0) = z.cross(p - Fp.translation());
    ddh.col(4 * i + 1) = z;
    ddh.col(4 * i + 2) = x;
    ddh.col(4 * i + 3) = x.cross(p - Fi.translation());
  }
  const Iso3& B = ws.frames[0];
  dbase.leftCols<3>().setIdentity();
  dbase.rightCols<3>() = -skew(p - B.translation()) * ws.baseJl[0];
}

}  // namespace dvs
