// The planar start (init.hpp, planarStart): features in one plane, a grid search over the
// plane's normal in a reference view, every other view's pose from its homography (the view's
// homography from the reference view, found once, composed with the normal's plane).
#include "dvs/init.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "dvs/init_detail.hpp"
#include "util.hpp"

namespace dvs::init {
using detail::fail;
using detail::perpendicularTo;
using dvs::detail::kNaN;

bool homographyDlt(const std::vector<Vec2>& P, const std::vector<Vec2>& uv, Mat3& H) {
  const int n = static_cast<int>(P.size());
  if (n < 4) return false;
  auto norm = [](const std::vector<Vec2>& x, Mat3& T) {
    Vec2 c = Vec2::Zero();
    for (const Vec2& p : x) c += p;
    c /= x.size();
    double s = 0;
    for (const Vec2& p : x) s += (p - c).norm();
    s = std::sqrt(2.0) * x.size() / std::max(s, 1e-12);
    T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
  };
  Mat3 Tp, Tu;
  norm(P, Tp);
  norm(uv, Tu);
  Eigen::MatrixXd A(2 * n, 9);
  for (int i = 0; i < n; ++i) {
    const Vec3 p = Tp * Vec3(P[i].x(), P[i].y(), 1);
    const Vec3 q = Tu * Vec3(uv[i].x(), uv[i].y(), 1);
    A.row(2 * i) << p.transpose(), 0, 0, 0, -q.x() * p.transpose();
    A.row(2 * i + 1) << 0, 0, 0, p.transpose(), -q.y() * p.transpose();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Matrix<double, 9, 1> h = svd.matrixV().col(8);
  Mat3 Hn;
  Hn << h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8];
  H = Tu.inverse() * Hn * Tp;
  return H.allFinite();
}

namespace {

using Views = std::vector<std::vector<std::pair<int, Vec2>>>;  // per sample: (feature, pixel)

// The planar start from the reference view `ref` of `views` (camera `cam` of d); `best` is the
// mean reprojection error of the views it places.
bool planarStartFrom(const Dataset& d, int cam, double f, const Views& views, int ref, Factorization& out,
                     double& best, std::string* why) {
  const CameraInfo& ci = d.cameras[cam];
  const Vec2 centre = imageCentre(ci.width, ci.height);
  const double cx = centre.x(), cy = centre.y();
  const int m = d.features;
  std::vector<Vec3> ray(m, Vec3::Zero());
  std::vector<char> inref(m, 0);
  for (const auto& [j, uv] : views[ref]) {
    ray[j] = Vec3((uv.x() - cx) / f, (uv.y() - cy) / f, 1.0);
    inref[j] = 1;
  }
  // Every view's homography from the reference view's pixels (of the features both see): a
  // plane's pixels in two views are related by one homography whatever the plane's normal, so
  // each normal tried below only composes it with the map from its plane to the reference view.
  struct View {
    int sample;                 // dataset sample index
    std::vector<int> features;  // seen in this view and in the reference view
    std::vector<Vec2> uv;
    Mat3 H;                     // reference view's pixels -> this view's
  };
  std::vector<View> placeable;  // views with 4 such features and a homography
  {
    std::vector<Vec2> uv_ref(m);
    for (const auto& [j, uv] : views[ref]) uv_ref[j] = uv;
    for (std::size_t k = 0; k < views.size(); ++k) {
      View v;
      v.sample = static_cast<int>(k);
      std::vector<Vec2> from;
      for (const auto& [j, u] : views[k])
        if (inref[j]) {
          v.features.push_back(j);
          v.uv.push_back(u);
          from.push_back(uv_ref[j]);
        }
      if (v.features.size() < 4 || !homographyDlt(from, v.uv, v.H)) continue;
      placeable.push_back(std::move(v));
    }
  }
  Mat3 K, Kinv;
  K << f, 0, cx, 0, f, cy, 0, 0, 1;
  Kinv << 1 / f, 0, -cx / f, 0, 1 / f, -cy / f, 0, 0, 1;
  // evaluates a plane normal n (camera-ref frame, plane n.X = 1): mean reprojection error of
  // the rigid poses of every view that sees >= 4 of the reference view's features
  auto evaluateNormal = [&](const Vec3& n, Factorization* fz) {
    std::vector<Vec3> X(m, Vec3::Zero());
    for (int j = 0; j < m; ++j)
      if (inref[j]) {
        const double den = n.dot(ray[j]);
        if (den <= 1e-6) return HUGE_VAL;  // the plane would be behind the camera
        X[j] = ray[j] / den;
      }
    // plane frame: origin at the centroid, axes e1, e2 in the plane, e3 = n
    Vec3 c = Vec3::Zero();
    int cnt = 0;
    for (int j = 0; j < m; ++j)
      if (inref[j]) {
        c += X[j];
        ++cnt;
      }
    c /= cnt;
    const Vec3 e3 = n.normalized();
    const Vec3 e1 = perpendicularTo(e3), e2 = e3.cross(e1);
    std::vector<Vec2> P2(m);
    double rms = 0;
    for (int j = 0; j < m; ++j)
      if (inref[j]) {
        P2[j] = Vec2((X[j] - c).dot(e1), (X[j] - c).dot(e2));
        rms += P2[j].squaredNorm();
      }
    rms = std::sqrt(rms / cnt);
    for (int j = 0; j < m; ++j) P2[j] /= rms;
    double err = 0;
    int nerr = 0;
    if (fz) {
      *fz = Factorization{};
      fz->F = Eigen::Matrix3Xd::Constant(3, m, kNaN);
      fz->known.assign(m, 0);
      for (int j = 0; j < m; ++j)
        if (inref[j]) {
          fz->F.col(j) = Vec3(P2[j].x(), P2[j].y(), 0);
          fz->known[j] = 1;
        }
    }
    // plane point (x, y) -> X = c + rms (x e1 + y e2) -> the reference view's pixel K X
    Mat3 plane_to_ref;
    plane_to_ref << rms * e1, rms * e2, c;
    plane_to_ref = K * plane_to_ref;
    std::vector<Vec2> P;
    for (const View& view : placeable) {
      const std::vector<Vec2>& uv = view.uv;
      P.clear();
      for (int j : view.features) P.push_back(P2[j]);
      const Mat3 H = view.H * plane_to_ref;
      Mat3 G = Kinv * H;  // = lambda [r1 r2 t]
      const double lam = 0.5 * (G.col(0).norm() + G.col(1).norm());
      G /= lam;
      if (G(2, 2) < 0) G = -G;  // the plane in front of the camera
      Mat3 R;
      R.col(0) = G.col(0);
      R.col(1) = G.col(1);
      R.col(2) = G.col(0).cross(G.col(1));
      Eigen::JacobiSVD<Mat3> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
      R = svd.matrixU() * svd.matrixV().transpose();
      if (R.determinant() < 0) continue;
      const Vec3 t = G.col(2);
      if (t.z() <= 0) continue;
      for (std::size_t i = 0; i < P.size(); ++i) {
        const Vec3 Xc = R * Vec3(P[i].x(), P[i].y(), 0) + t;
        if (Xc.z() <= 0) {
          err += 1e3;
          ++nerr;
          continue;
        }
        err += (Vec2(f * Xc.x() / Xc.z() + cx, f * Xc.y() / Xc.z() + cy) - uv[i]).norm();
        ++nerr;
      }
      if (fz) {
        fz->samples.push_back(view.sample);
        fz->R.push_back(R);
        fz->s.push_back(f / t.z());
        fz->b.push_back(Vec2(f * t.x() / t.z() + cx, f * t.y() / t.z() + cy));
      }
    }
    if (nerr < 8) return HUGE_VAL;
    return err / nerr;
  };
  // grid over the hemisphere facing the camera (normals with n.z < 0 after the plane at n.X = 1
  // is in front: n points from the camera to the plane, n.z > 0), then a local refinement
  Vec3 best_n = Vec3::UnitZ();
  best = HUGE_VAL;
  for (int a = 0; a <= 18; ++a) {
    const double th = degToRad(a * (80.0 / 18.0));
    const int nphi = a == 0 ? 1 : 36;
    for (int b = 0; b < nphi; ++b) {
      const double ph = b * 2 * M_PI / nphi;
      const Vec3 n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      const double e = evaluateNormal(n, nullptr);
      if (e < best) {
        best = e;
        best_n = n;
      }
    }
  }
  for (double step = degToRad(2.0); step > degToRad(0.01); step *= 0.5) {
    bool moved = true;
    while (moved) {
      moved = false;
      for (int axis = 0; axis < 2; ++axis)
        for (int sgn = -1; sgn <= 1; sgn += 2) {
          const Vec3 dir = axis == 0 ? best_n.cross(Vec3::UnitX()).normalized() : best_n.cross(Vec3::UnitY()).normalized();
          const Vec3 n = Eigen::AngleAxisd(sgn * step, dir) * best_n;
          const double e = evaluateNormal(n, nullptr);
          if (e < best) {
            best = e;
            best_n = n;
            moved = true;
          }
        }
    }
  }
  if (!std::isfinite(best)) return fail(why, "no plane explains the views");
  evaluateNormal(best_n, &out);
  out.residual_px = best;
  if (out.samples.size() < 4) return fail(why, "fewer than 4 views could be placed on the plane");
  return true;
}

}  // namespace

bool planarStart(const Dataset& d, int cam, double f, Factorization& out, double* cost, std::string* why) {
  // Reference views: the first sample of this camera that sees most features, and the
  // kPlanarReferences - 1 of those whose features spread widest in the image. The plane's
  // normal is read from the reference view's rays, and a view with little perspective reads it
  // poorly (one tag, one camera, seed 12: the first view's start was 63 px off, and three of
  // its four focal lengths' fits lost the perspective); the start that places the views best is
  // kept.
  constexpr std::size_t kPlanarReferences = 3;
  Views views(d.samples.size());
  std::size_t most = 0;
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    for (const Observation& o : d.samples[k].obs)
      if (o.camera == cam) views[k].emplace_back(o.feature, Vec2(o.u, o.v));
    most = std::max(most, views[k].size());
  }
  if (most < 4) return fail(why, "no view sees 4 features");
  std::vector<std::pair<double, int>> wide;  // (-spread, sample) of the views that see most
  int first = -1;
  for (std::size_t k = 0; k < views.size(); ++k) {
    if (views[k].size() != most) continue;
    if (first < 0) first = static_cast<int>(k);
    Vec2 c = Vec2::Zero();
    for (const auto& [j, uv] : views[k]) c += uv;
    c /= static_cast<double>(most);
    double spread = 0;
    for (const auto& [j, uv] : views[k]) spread += (uv - c).squaredNorm();
    if (static_cast<int>(k) != first) wide.emplace_back(-spread, static_cast<int>(k));
  }
  std::sort(wide.begin(), wide.end());
  std::vector<int> refs{first};
  for (std::size_t i = 0; i < wide.size() && refs.size() < kPlanarReferences; ++i) refs.push_back(wide[i].second);
  double best = HUGE_VAL;
  bool found = false;
  for (int ref : refs) {
    Factorization fz;
    double e = HUGE_VAL;
    if (!planarStartFrom(d, cam, f, views, ref, fz, e, why) || !(e < best)) continue;
    best = e;
    out = std::move(fz);
    found = true;
  }
  if (!found) return false;
  if (cost) *cost = best;
  return true;
}

}  // namespace dvs::init
