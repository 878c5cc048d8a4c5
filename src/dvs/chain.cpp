#include "dvs/chain.hpp"

#include "dvs/init.hpp"

namespace dvs::chain {
namespace {

Vec6 fullPose(const double* x) {
  Vec6 p;
  p << x[0], x[1], 0, x[2], x[3], 0;
  return p;
}

}  // namespace

Iso3 perturbation(const double* x) { return poseToIso(fullPose(x)); }

Chain fromDh(const Model& m) {
  Chain c;
  c.base = poseToIso(m.base);
  c.link.resize(m.dof());
  for (int i = 0; i < m.dof(); ++i) c.link[i] = dhTransform(m.dh(i, 0), m.dh(i, 1), m.dh(i, 2), m.dh(i, 3));
  return c;
}

void forward(const Chain& c, const double* x, const Eigen::Ref<const Eigen::VectorXd>& q, Frames& f) {
  const int n = c.dof();
  f.pre.resize(n);
  f.preJl.resize(n);
  f.W.resize(n + 1);
  auto perturb = [&](int b, const Iso3& pre) {
    const Vec6 p = fullPose(x + 4 * b);
    f.pre[b] = pre;
    f.preJl[b] = pre.linear() * leftJacobianSO3(p.tail<3>());
    return pre * poseToIso(p);
  };
  f.W[0] = perturb(0, c.base);
  for (int i = 1; i <= n; ++i) {
    Iso3 Rz = Iso3::Identity();
    Rz.linear() = Eigen::AngleAxisd(q[i - 1], Vec3::UnitZ()).toRotationMatrix();
    const Iso3 pre = f.W[i - 1] * Rz * c.link[i - 1];
    f.W[i] = i < n ? perturb(i, pre) : pre;
  }
}

void pointJacobian(const Frames& f, const Vec3& p, Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> J) {
  const int n = static_cast<int>(f.pre.size());
  for (int b = 0; b < n; ++b) {
    const Mat3& R = f.pre[b].linear();
    const Vec3 lever = p - f.W[b].translation();
    J.col(4 * b + 0) = R.col(0);
    J.col(4 * b + 1) = R.col(1);
    J.col(4 * b + 2) = f.preJl[b].col(0).cross(lever);
    J.col(4 * b + 3) = f.preJl[b].col(1).cross(lever);
  }
}

Chain fold(const Chain& c, const double* x) {
  Chain out = c;
  const int n = c.dof();
  out.base = c.base * poseToIso(fullPose(x));
  for (int i = 1; i < n; ++i) out.link[i - 1] = c.link[i - 1] * poseToIso(fullPose(x + 4 * i));
  return out;
}

Model toDh(const Chain& c, const Eigen::Matrix3Xd& features_e, const std::vector<Camera>& cams) {
  const int n = c.dof();
  const Eigen::VectorXd x = Eigen::VectorXd::Zero(4 * n);
  Frames f;
  forward(c, x.data(), Eigen::VectorXd::Zero(n), f);
  init::PoeFit p;
  p.q_ref = Eigen::VectorXd::Zero(n);
  p.omega.resize(3, n);
  p.point.resize(3, n);
  for (int i = 0; i < n; ++i) {
    // joint i+1 turns about the z axis of W[i]
    p.omega.col(i) = f.W[i].linear().col(2);
    p.point.col(i) = f.W[i].translation();
  }
  p.R_ref = f.W[n].linear();
  p.t_ref = f.W[n].translation();
  Model m = init::dhFromPoe(p, features_e, 1e-9);
  m.cameras = cams;
  return m;
}

std::string toString(const AxisGeometry& g) {
  const std::string pair = std::to_string(g.link) + "-" + std::to_string(g.link + 1);
  switch (g.kind) {
    case AxisGeometry::Parallel: return pair + " parallel";
    case AxisGeometry::Perpendicular: return pair + " perpendicular";
    case AxisGeometry::Intersecting: return pair + " perpendicular, intersecting";
  }
  return pair;
}

int axisResiduals(AxisGeometry::Kind kind, const Iso3& T, double r[2]) {
  const Vec3 z = T.linear().col(2);
  if (kind == AxisGeometry::Parallel) {
    r[0] = z.x();
    r[1] = z.y();
    return 2;
  }
  r[0] = z.z();
  if (kind == AxisGeometry::Perpendicular) return 1;
  const Vec3 across = Vec3::UnitZ().cross(z);
  r[1] = across.norm() > 1e-12 ? T.translation().dot(across.normalized()) : 0.0;
  return 2;
}

std::vector<AxisGeometry> nearCanonicalAxes(const Chain& c, double angle_rad, double dist) {
  std::vector<AxisGeometry> out;
  for (int b = 1; b < c.dof(); ++b) {
    const Iso3& L = c.link[b - 1];
    double r[2];
    axisResiduals(AxisGeometry::Parallel, L, r);
    if (std::hypot(r[0], r[1]) < std::sin(angle_rad)) {  // sin of the angle between the axes
      out.push_back({AxisGeometry::Parallel, b});
      continue;
    }
    axisResiduals(AxisGeometry::Intersecting, L, r);  // cos of that angle; the axes' distance
    if (std::abs(r[0]) >= std::sin(angle_rad)) continue;
    out.push_back({std::abs(r[1]) < dist ? AxisGeometry::Intersecting : AxisGeometry::Perpendicular, b});
  }
  return out;
}

}  // namespace dvs::chain
