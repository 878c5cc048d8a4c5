// The DH extraction (init.hpp, 3.): joint axes as lines become a standard DH table through
// their common normals; base and structure follow at the reference joints.
#include "dvs/init.hpp"

#include <Eigen/Dense>
#include <cmath>

#include "dvs/init_detail.hpp"

namespace dvs::init {
using detail::perpendicularTo;

Model dhFromPoe(const PoeFit& p, const Eigen::Matrix3Xd& F_object, double parallel_tol) {
  const int n = static_cast<int>(p.omega.cols());
  Model m;
  m.dh = Eigen::Matrix<double, Eigen::Dynamic, 4>::Zero(n, 4);
  // Axis lines in the reference configuration.
  auto commonNormal = [parallel_tol](const Vec3& o1, const Vec3& z1, const Vec3& o2, const Vec3& z2, const Vec3& x_hint,
                         double& s, double& a, Vec3& x, Vec3& o) {
    const Vec3 cr = z1.cross(z2);
    if (cr.norm() > parallel_tol) {
      x = cr.normalized();
      // o1 + s z1 + a x = o2 + t z2
      Mat3 M;
      M.col(0) = z1;
      M.col(1) = x;
      M.col(2) = -z2;
      const Vec3 sol = M.colPivHouseholderQr().solve(o2 - o1);
      s = sol[0];
      a = sol[1];
      o = o2 + sol[2] * z2;
    } else {
      s = 0;
      const Vec3 w = (o2 - o1) - (o2 - o1).dot(z1) * z1;
      a = w.norm();
      x = a > 1e-9 ? Vec3(w / a) : Vec3(x_hint - x_hint.dot(z1) * z1).normalized();
      o = o1 + w;
    }
  };
  // frame 0: on axis 1; we choose it after link 1's common normal so theta_1 = d_1 = 0.
  std::vector<Vec3> z(n), org(n), xs(n);
  for (int i = 0; i < n; ++i) z[i] = p.omega.col(i);
  // link i (1-based) joins axis i and axis i+1: frames 1..n-1
  Vec3 o_prev = p.point.col(0), x_prev = perpendicularTo(z[0]);
  Iso3 wT0 = Iso3::Identity();
  for (int i = 0; i + 1 < n; ++i) {
    double s, a;
    Vec3 x, o;
    commonNormal(o_prev, z[i], p.point.col(i + 1), z[i + 1], x_prev, s, a, x, o);
    const Vec3 foot = o_prev + s * z[i];
    if (i == 0) {
      // base frame 0 at the foot with x_0 rotated so that theta_1 (at q_ref) is q_ref_1
      const double q1 = p.q_ref[0];
      const Mat3 Rz = Eigen::AngleAxisd(-q1, z[0]).toRotationMatrix();
      const Vec3 x0 = Rz * x;
      wT0.linear().col(0) = x0;
      wT0.linear().col(1) = z[0].cross(x0);
      wT0.linear().col(2) = z[0];
      wT0.translation() = foot;
      m.dh(0, 0) = 0;
      m.dh(0, 1) = 0;
    } else {
      const double th = std::atan2(x_prev.cross(x).dot(z[i]), x_prev.dot(x));
      m.dh(i, 0) = wrapAngle(th - p.q_ref[i]);
      m.dh(i, 1) = s;
    }
    m.dh(i, 2) = a;
    m.dh(i, 3) = std::atan2(z[i].cross(z[i + 1]).dot(x), z[i].dot(z[i + 1]));
    x_prev = x;
    o_prev = o;
  }
  if (n == 1) {
    wT0.linear().col(0) = x_prev;
    wT0.linear().col(1) = z[0].cross(x_prev);
    wT0.linear().col(2) = z[0];
    wT0.translation() = o_prev;
  }
  m.base = isoToPose(wT0);
  // structure in the flange frame (last link zero): F = (wTn(q_ref))^-1 wTobj(q_ref) F_obj
  Workspace ws;
  m.features = Eigen::Matrix3Xd::Zero(3, F_object.cols());
  Camera dummy;
  dummy.width = dummy.height = 1;
  dummy.fx = dummy.fy = 1;
  m.cameras.push_back(dummy);
  ws.resize(m);
  forward(m, p.q_ref, ws);
  Iso3 wTo = Iso3::Identity();
  wTo.linear() = p.R_ref;
  wTo.translation() = p.t_ref;
  const Iso3 eTo = endEffector(ws).inverse() * wTo;
  for (int j = 0; j < F_object.cols(); ++j)
    m.features.col(j) = F_object.col(j).allFinite() ? Vec3(eTo * F_object.col(j)) : Vec3(eTo.translation());
  m.cameras.clear();
  return m;
}

}  // namespace dvs::init
