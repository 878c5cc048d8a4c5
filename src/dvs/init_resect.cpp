// Camera resection (init.hpp, 4.): normalised DLT on world points and their pixels, then an RQ
// decomposition into intrinsics and cTw.
#include "dvs/init.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>

namespace dvs::init {

bool resectCamera(const std::vector<Vec3>& X, const std::vector<Vec2>& uv, Camera& cam) {
  const int N = static_cast<int>(X.size());
  if (N < 6) return false;
  // Hartley normalisation
  Vec3 cX = Vec3::Zero();
  Vec2 cu = Vec2::Zero();
  for (int i = 0; i < N; ++i) {
    cX += X[i];
    cu += uv[i];
  }
  cX /= N;
  cu /= N;
  double sX = 0, su = 0;
  for (int i = 0; i < N; ++i) {
    sX += (X[i] - cX).norm();
    su += (uv[i] - cu).norm();
  }
  sX = std::sqrt(3.0) * N / sX;
  su = std::sqrt(2.0) * N / su;
  Eigen::MatrixXd A(2 * N, 12);
  for (int i = 0; i < N; ++i) {
    const Eigen::Vector4d P((X[i] - cX).x() * sX, (X[i] - cX).y() * sX, (X[i] - cX).z() * sX, 1);
    const Vec2 p = (uv[i] - cu) * su;
    A.row(2 * i) << P.transpose(), Eigen::RowVector4d::Zero(), -p.x() * P.transpose();
    A.row(2 * i + 1) << Eigen::RowVector4d::Zero(), P.transpose(), -p.y() * P.transpose();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const auto sv = svd.singularValues();
  if (sv[10] < 1e-8 * sv[0]) return false;
  Eigen::Matrix<double, 12, 1> v = svd.matrixV().col(11);
  Eigen::Matrix<double, 3, 4> Pn;
  Pn.row(0) = v.segment<4>(0).transpose();
  Pn.row(1) = v.segment<4>(4).transpose();
  Pn.row(2) = v.segment<4>(8).transpose();
  // undo normalisation: P = Tu^-1 Pn TX
  Mat3 Tu_inv = Mat3::Identity();
  Tu_inv(0, 0) = Tu_inv(1, 1) = 1.0 / su;
  Tu_inv(0, 2) = cu.x();
  Tu_inv(1, 2) = cu.y();
  Eigen::Matrix4d TX = Eigen::Matrix4d::Identity();
  TX.block<3, 3>(0, 0) *= sX;
  TX.block<3, 1>(0, 3) = -sX * cX;
  Eigen::Matrix<double, 3, 4> P = Tu_inv * Pn * TX;
  // a proper rotation needs det(M) > 0 (P is defined up to sign)
  if (P.leftCols<3>().determinant() < 0) P = -P;
  // RQ decomposition of M = K R, K with positive diagonal
  const Mat3 M = P.leftCols<3>();
  Mat3 Pflip;
  Pflip << 0, 0, 1, 0, 1, 0, 1, 0, 0;
  Eigen::HouseholderQR<Mat3> qr((Pflip * M).transpose());
  const Mat3 Qm = qr.householderQ();
  const Mat3 Rm = qr.matrixQR().triangularView<Eigen::Upper>();
  Mat3 Kq = Pflip * Rm.transpose() * Pflip;
  Mat3 Rq = Pflip * Qm.transpose();
  for (int i = 0; i < 3; ++i)
    if (Kq(i, i) < 0) {
      Kq.col(i) *= -1;
      Rq.row(i) *= -1;
    }
  if (Rq.determinant() < 0) return false;
  const Eigen::Vector3d t = Kq.inverse() * P.col(3);
  Kq /= Kq(2, 2);
  if ((Rq * cX + t).z() <= 0) return false;  // the points would be behind the camera
  cam.fx = Kq(0, 0);
  cam.fy = Kq(1, 1);
  cam.cx = Kq(0, 2);
  cam.cy = Kq(1, 2);
  Iso3 cTw = Iso3::Identity();
  cTw.linear() = Rq;
  cTw.translation() = t;
  cam.extrinsics = isoToPose(cTw);
  return std::isfinite(cam.fx) && std::isfinite(cam.fy) && cam.extrinsics.allFinite();
}

}  // namespace dvs::init
