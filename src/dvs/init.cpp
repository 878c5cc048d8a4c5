#include "dvs/init.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "dvs/lsq.hpp"
#include "util.hpp"

namespace dvs::init {
using detail::kNaN;
namespace {


// Pixels of one camera as a dense table: uv[k][j], seen[k][j].
struct CameraTable {
  int N = 0, m = 0;
  std::vector<Vec2> uv;
  std::vector<char> seen;
  Vec2& at(int k, int j) { return uv[k * m + j]; }
  bool vis(int k, int j) const { return seen[k * m + j] != 0; }
};

// One row per (sample, camera) view: row k * cameras + c. Every view of the rigid features
// is an affine camera of the same structure, so all cameras help to find it.
CameraTable tableOf(const Dataset& d) {
  CameraTable t;
  const int nc = d.numCameras();
  t.N = static_cast<int>(d.samples.size()) * nc;
  t.m = d.features;
  t.uv.assign(t.N * t.m, Vec2::Zero());
  t.seen.assign(t.N * t.m, 0);
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (const Observation& o : d.samples[k].obs) {
      const int row = static_cast<int>(k) * nc + o.camera;
      t.at(row, o.feature) = Vec2(o.u, o.v);
      t.seen[row * t.m + o.feature] = 1;
    }
  return t;
}

// Affine camera of one sample: uv = A F + b, from known visible features; false if the
// features it sees do not span 3D well enough.
bool solveAffineCamera(const CameraTable& t, int k, const Eigen::Matrix3Xd& F, const std::vector<char>& known,
                       Eigen::Matrix<double, 2, 3>& A, Vec2& b) {
  std::vector<int> js;
  for (int j = 0; j < t.m; ++j)
    if (t.vis(k, j) && known[j]) js.push_back(j);
  if (js.size() < 4) return false;
  Vec3 c = Vec3::Zero();
  for (int j : js) c += F.col(j);
  c /= js.size();
  Eigen::MatrixXd P(js.size(), 3);
  Eigen::MatrixXd Y(js.size(), 2);
  Vec2 ybar = Vec2::Zero();
  for (std::size_t i = 0; i < js.size(); ++i) ybar += t.uv[k * t.m + js[i]];
  ybar /= js.size();
  for (std::size_t i = 0; i < js.size(); ++i) {
    P.row(i) = (F.col(js[i]) - c).transpose();
    Y.row(i) = (t.uv[k * t.m + js[i]] - ybar).transpose();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(P, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto sv = svd.singularValues();
  if (sv[2] < 0.08 * sv[0]) return false;  // (nearly) coplanar: the normal column is unknown
  A = svd.solve(Y).transpose();
  b = ybar - A * c;
  return A.allFinite();
}

bool solveFeature(const CameraTable& t, int j, const std::vector<char>& solved,
                  const std::vector<Eigen::Matrix<double, 2, 3>>& A, const std::vector<Vec2>& b, Vec3& F) {
  std::vector<int> ks;
  for (int k = 0; k < t.N; ++k)
    if (solved[k] && t.vis(k, j)) ks.push_back(k);
  if (ks.size() < 2) return false;
  Eigen::MatrixXd M(2 * ks.size(), 3);
  Eigen::VectorXd y(2 * ks.size());
  for (std::size_t i = 0; i < ks.size(); ++i) {
    M.block<2, 3>(2 * i, 0) = A[ks[i]];
    y.segment<2>(2 * i) = t.uv[ks[i] * t.m + j] - b[ks[i]];
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto sv = svd.singularValues();
  if (sv[2] < 0.05 * sv[0]) return false;
  F = svd.solve(y);
  return F.allFinite();
}

}  // namespace

namespace {
bool factorizeTable(const CameraTable& t, Factorization out[2], std::string* why);
}

bool factorizeCamera(const Dataset& d, int cam, Factorization out[2], std::string* why) {
  // Wrong detections spoil the linear algebra: factorise, set aside observations far beyond
  // the median affine residual, and factorise again.
  CameraTable t = tableOf(d);
  const int nc = d.numCameras();
  // keep the views of camera `cam`, indexed by sample
  auto select = [&]() {
    int kept = 0;
    for (int br = 0; br < 2; ++br) {
      Factorization& f = out[br];
      Factorization g;
      g.F = f.F;
      g.known = f.known;
      g.residual_px = f.residual_px;
      for (std::size_t a = 0; a < f.samples.size(); ++a)
        if (f.samples[a] % nc == cam) {
          g.samples.push_back(f.samples[a] / nc);
          g.R.push_back(f.R[a]);
          g.s.push_back(f.s[a]);
          g.b.push_back(f.b[a]);
        }
      kept = static_cast<int>(g.samples.size());
      f = std::move(g);
    }
    if (kept < 4) {
      if (why) *why = "fewer than 4 of its views could be placed";
      return false;
    }
    return true;
  };
  for (int round = 0;; ++round) {
    if (!factorizeTable(t, out, why)) return false;
    if (round == 3) return select();
    const Factorization& f = out[0];
    std::vector<double> res;
    std::vector<std::pair<int, double>> err;  // (table index, residual)
    for (std::size_t a = 0; a < f.samples.size(); ++a) {
      const int k = f.samples[a];
      for (int j = 0; j < t.m; ++j)
        if (t.vis(k, j) && f.known[j]) {
          const double e = (f.s[a] * (f.R[a] * f.F.col(j)).head<2>() + f.b[a] - t.uv[k * t.m + j]).norm();
          res.push_back(e);
          err.emplace_back(k * t.m + j, e);
        }
    }
    if (res.empty()) return select();
    std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
    const double thr = std::max(2.0, 6.0 * res[res.size() / 2]);
    int removed = 0;
    for (const auto& [i, e] : err)
      if (e > thr) {
        t.seen[i] = 0;
        ++removed;
      }
    if (removed == 0) return select();
  }
}

namespace {
bool factorizeTable(const CameraTable& t, Factorization out[2], std::string* why) {
  const int N = t.N, m = t.m;
  auto failWith = [&](const std::string& s) {
    if (why) *why = s;
    return false;
  };
  // 1. A complete block: greedily drop features to maximise |samples seeing all| * |features|.
  std::vector<char> inS(m, 0);
  std::vector<int> seenCount(m, 0);
  for (int j = 0; j < m; ++j)
    for (int k = 0; k < N; ++k)
      if (t.vis(k, j)) {
        inS[j] = 1;
        ++seenCount[j];
      }
  auto samplesSeeing = [&](const std::vector<char>& S) {
    std::vector<int> ks;
    for (int k = 0; k < N; ++k) {
      bool all = true;
      for (int j = 0; j < m && all; ++j)
        if (S[j] && !t.vis(k, j)) all = false;
      if (all) ks.push_back(k);
    }
    return ks;
  };
  // candidate blocks met on the way, best first; the first that is not planar is used
  std::vector<std::pair<double, std::vector<char>>> candidates;
  for (;;) {
    const int size = std::accumulate(inS.begin(), inS.end(), 0);
    if (size < 4) break;
    const auto ks = samplesSeeing(inS);
    if (ks.size() >= 4) candidates.emplace_back(static_cast<double>(ks.size()) * std::min(size, 10), inS);
    // drop the feature whose removal leaves most complete samples; on a tie (often zero
    // early on) the one seen least
    int bestDrop = -1;
    std::size_t bestCount = 0;
    for (int j = 0; j < m; ++j) {
      if (!inS[j]) continue;
      inS[j] = 0;
      const std::size_t c = samplesSeeing(inS).size();
      inS[j] = 1;
      if (bestDrop < 0 || c > bestCount || (c == bestCount && seenCount[j] < seenCount[bestDrop])) {
        bestDrop = j;
        bestCount = c;
      }
    }
    inS[bestDrop] = 0;
  }
  if (candidates.empty()) return failWith("no 4 samples see 4 common features");
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<int> S, K;
  Eigen::MatrixXd Ablock, Fblock;
  Eigen::VectorXd rowMean;
  bool found = false;
  for (const auto& cand : candidates) {
    S.clear();
    K = samplesSeeing(cand.second);
    for (int j = 0; j < m; ++j)
      if (cand.second[j]) S.push_back(j);
    // Tomasi-Kanade on the block
    Eigen::MatrixXd W(2 * K.size(), S.size());
    for (std::size_t a = 0; a < K.size(); ++a)
      for (std::size_t i = 0; i < S.size(); ++i) W.block<2, 1>(2 * a, i) = t.uv[K[a] * m + S[i]];
    rowMean = W.rowwise().mean();
    W.colwise() -= rowMean;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(W, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const auto sv = svd.singularValues();
    // planar features leave the third singular value at the noise level
    if (sv.size() < 3 || sv[2] < 0.03 * sv[1]) continue;
    const Eigen::Vector3d sq = sv.head<3>().cwiseSqrt();
    Ablock = svd.matrixU().leftCols<3>() * sq.asDiagonal();
    Fblock = sq.asDiagonal() * svd.matrixV().leftCols<3>().transpose();
    found = true;
    break;
  }
  if (!found) return failWith("the features it sees together look planar (no 3D block of features)");
  Eigen::Matrix3Xd F = Eigen::Matrix3Xd::Constant(3, m, kNaN);
  std::vector<char> known(m, 0), solved(N, 0);
  std::vector<Eigen::Matrix<double, 2, 3>> A(N, Eigen::Matrix<double, 2, 3>::Zero());
  std::vector<Vec2> b(N, Vec2::Zero());
  for (std::size_t i = 0; i < S.size(); ++i) {
    F.col(S[i]) = Fblock.col(i);
    known[S[i]] = 1;
  }
  for (std::size_t a = 0; a < K.size(); ++a) {
    A[K[a]] = Ablock.block<2, 3>(2 * a, 0);
    b[K[a]] = rowMean.segment<2>(2 * a);
    solved[K[a]] = 1;
  }
  // 3. Grow: resect samples, intersect features, then alternate over everything.
  for (int pass = 0; pass < 25; ++pass) {
    bool grew = false;
    for (int k = 0; k < N; ++k)
      if (!solved[k] && solveAffineCamera(t, k, F, known, A[k], b[k])) solved[k] = grew = 1;
    for (int j = 0; j < m; ++j) {
      Vec3 Fj;
      if (!known[j] && solveFeature(t, j, solved, A, b, Fj)) {
        F.col(j) = Fj;
        known[j] = grew = 1;
      }
    }
    if (!grew && pass > 0) {
      // alternation sweep to settle the estimates
      for (int k = 0; k < N; ++k)
        if (solved[k]) solveAffineCamera(t, k, F, known, A[k], b[k]);
      for (int j = 0; j < m; ++j) {
        Vec3 Fj;
        if (known[j] && solveFeature(t, j, solved, A, b, Fj)) F.col(j) = Fj;
      }
      if (pass > 12) break;
    }
  }
  int nsolved = std::accumulate(solved.begin(), solved.end(), 0);
  if (nsolved < 4) return failWith("fewer than 4 samples could be placed");
  // 4. Metric upgrade: find M = Q Q^T with a1 M a1 = a2 M a2, a1 M a2 = 0 for every sample.
  auto quad = [](const Vec3& x, const Vec3& y) {
    Eigen::Matrix<double, 1, 6> r;
    r << x[0] * y[0], x[0] * y[1] + x[1] * y[0], x[0] * y[2] + x[2] * y[0], x[1] * y[1], x[1] * y[2] + x[2] * y[1],
        x[2] * y[2];
    return r;
  };
  Eigen::MatrixXd C(2 * nsolved, 6);
  int row = 0;
  for (int k = 0; k < N; ++k) {
    if (!solved[k]) continue;
    const Vec3 a1 = A[k].row(0).transpose(), a2 = A[k].row(1).transpose();
    const double nrm = a1.squaredNorm() + a2.squaredNorm();
    C.row(row++) = (quad(a1, a1) - quad(a2, a2)) / nrm;
    C.row(row++) = quad(a1, a2) / nrm;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> csvd(C, Eigen::ComputeFullV);
  Eigen::Matrix<double, 6, 1> mv = csvd.matrixV().col(5);
  Mat3 M;
  M << mv[0], mv[1], mv[2], mv[1], mv[3], mv[4], mv[2], mv[4], mv[5];
  if (M.trace() < 0) M = -M;
  Eigen::SelfAdjointEigenSolver<Mat3> es(M);
  Eigen::Vector3d ev = es.eigenvalues();
  if (ev.maxCoeff() <= 0) return failWith("metric upgrade failed");
  for (int i = 0; i < 3; ++i) ev[i] = std::max(ev[i], 1e-6 * ev.maxCoeff());
  const Mat3 Q = es.eigenvectors() * ev.cwiseSqrt().asDiagonal();
  const Mat3 Qinv = Q.inverse();
  // structure: centre and scale to unit RMS radius
  Eigen::Matrix3Xd Fm = Eigen::Matrix3Xd::Constant(3, m, kNaN);
  Vec3 centre = Vec3::Zero();
  int nk = 0;
  for (int j = 0; j < m; ++j)
    if (known[j]) {
      Fm.col(j) = Qinv * F.col(j);
      centre += Fm.col(j);
      ++nk;
    }
  centre /= nk;
  double ms = 0;
  for (int j = 0; j < m; ++j)
    if (known[j]) ms += (Fm.col(j) - centre).squaredNorm();
  const double rms = std::sqrt(ms / nk);
  if (!(rms > 0)) return failWith("degenerate structure");
  for (int j = 0; j < m; ++j)
    if (known[j]) Fm.col(j) = (Fm.col(j) - centre) / rms;
  const Mat3 Dm = Eigen::Vector3d(1, 1, -1).asDiagonal();
  for (int br = 0; br < 2; ++br) {
    Factorization& f = out[br];
    f = Factorization{};
    f.known = known;
    f.F = br == 0 ? Fm : Eigen::Matrix3Xd(Dm * Fm);
    double err = 0;
    int nerr = 0;
    for (int k = 0; k < N; ++k) {
      if (!solved[k]) continue;
      // A Q maps metric structure (before centring/scaling) to pixels
      const Eigen::Matrix<double, 2, 3> AQ = A[k] * Q * rms;
      Vec3 r1 = AQ.row(0).transpose(), r2 = AQ.row(1).transpose();
      const double s = 0.5 * (r1.norm() + r2.norm());
      if (!(s > 0)) continue;
      r1.normalize();
      r2 = (r2 - r1.dot(r2) * r1).normalized();
      if (br == 1) {
        r1 = Dm * r1;
        r2 = Dm * r2;
      }
      Mat3 R;
      R.row(0) = r1.transpose();
      R.row(1) = r2.transpose();
      R.row(2) = r1.cross(r2).transpose();
      const Vec2 bk = b[k] + A[k] * Q * centre;
      f.samples.push_back(k);
      f.R.push_back(R);
      f.s.push_back(s);
      f.b.push_back(bk);
      for (int j = 0; j < m; ++j)
        if (known[j] && t.vis(k, j)) {
          const Vec2 pred = s * (R * f.F.col(j)).head<2>() + bk;
          err += (pred - t.uv[k * m + j]).norm();
          ++nerr;
        }
    }
    f.residual_px = nerr ? err / nerr : 0;
  }
  return true;
}
}  // namespace

namespace {

// Homography H (image = H * plane point, plane points [x y 1]) by normalised DLT.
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

}  // namespace

bool planarStart(const Dataset& d, int cam, double f, Factorization& out, double* cost, std::string* why) {
  auto failWith = [&](const std::string& s) {
    if (why) *why = s;
    return false;
  };
  const CameraInfo& ci = d.cameras[cam];
  const double cx = 0.5 * ci.width - 0.5, cy = 0.5 * ci.height - 0.5;
  const int m = d.features;
  // the reference view: the sample of this camera that sees most features
  std::vector<std::vector<std::pair<int, Vec2>>> views(d.samples.size());
  int ref = -1;
  std::size_t most = 0;
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    for (const Observation& o : d.samples[k].obs)
      if (o.camera == cam) views[k].emplace_back(o.feature, Vec2(o.u, o.v));
    if (views[k].size() > most) {
      most = views[k].size();
      ref = static_cast<int>(k);
    }
  }
  if (ref < 0 || most < 4) return failWith("no view sees 4 features");
  std::vector<Vec3> ray(m, Vec3::Zero());
  std::vector<char> inref(m, 0);
  for (const auto& [j, uv] : views[ref]) {
    ray[j] = Vec3((uv.x() - cx) / f, (uv.y() - cy) / f, 1.0);
    inref[j] = 1;
  }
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
    const Vec3 any = std::abs(e3.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    const Vec3 e1 = (any - any.dot(e3) * e3).normalized(), e2 = e3.cross(e1);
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
    Mat3 Kinv;
    Kinv << 1 / f, 0, -cx / f, 0, 1 / f, -cy / f, 0, 0, 1;
    for (std::size_t k = 0; k < views.size(); ++k) {
      std::vector<Vec2> P, uv;
      for (const auto& [j, u] : views[k])
        if (inref[j]) {
          P.push_back(P2[j]);
          uv.push_back(u);
        }
      if (P.size() < 4) continue;
      Mat3 H;
      if (!homographyDlt(P, uv, H)) continue;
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
        fz->samples.push_back(static_cast<int>(k));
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
  double best = HUGE_VAL;
  for (int a = 0; a <= 18; ++a) {
    const double th = a * (80.0 / 18.0) * M_PI / 180;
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
  for (double step = 2.0 * M_PI / 180; step > 0.01 * M_PI / 180; step *= 0.5) {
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
  if (!std::isfinite(best)) return failWith("no plane explains the views");
  evaluateNormal(best_n, &out);
  out.residual_px = best;
  if (cost) *cost = best;
  if (out.samples.size() < 4) return failWith("fewer than 4 views could be placed on the plane");
  return true;
}

namespace {

Mat3 expSO3(const Vec3& w) { return rotationFromVector(w); }

// Rotation of the PoE model at joints q: prod_i exp(omega_i (q_i - q_ref_i)) R_ref.
Mat3 poeRotation(const Eigen::Matrix3Xd& omega, const Eigen::VectorXd& dq, const Mat3& R_ref) {
  Mat3 P = Mat3::Identity();
  for (int i = 0; i < dq.size(); ++i) P = P * expSO3(omega.col(i) * dq[i]);
  return P * R_ref;
}

// Gauss-Newton on the rotation-only PoE with numeric derivatives (small problem).
class PoeRotationProblem : public LsqProblem {
 public:
  PoeRotationProblem(const std::vector<Eigen::VectorXd>& dq, const std::vector<Mat3>& R, int n)
      : dq_(dq), R_(R), n_(n) {}
  int numParams() const override { return 3 * n_ + 3; }
  void unpack(const Eigen::VectorXd& x, Eigen::Matrix3Xd& om, Mat3& Rref) const {
    om.resize(3, n_);
    for (int i = 0; i < n_; ++i) om.col(i) = x.segment<3>(3 * i).normalized();
    Rref = expSO3(x.segment<3>(3 * n_)) * base_;
  }
  Eigen::Matrix<double, 9, 1> residual(const Eigen::VectorXd& x, int k) const {
    Eigen::Matrix3Xd om;
    Mat3 Rref;
    unpack(x, om, Rref);
    const Mat3 E = poeRotation(om, dq_[k], Rref) - R_[k];
    return Eigen::Map<const Eigen::Matrix<double, 9, 1>>(E.data());
  }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    const int P = numParams();
    std::vector<int> idx(P);
    std::iota(idx.begin(), idx.end(), 0);
    Eigen::Matrix<double, 9, Eigen::Dynamic> J(9, P);
    for (std::size_t k = 0; k < dq_.size(); ++k) {
      const Eigen::Matrix<double, 9, 1> r = residual(x, static_cast<int>(k));
      // central differences: a small problem, used once per start
      Eigen::VectorXd xp = x;
      for (int a = 0; a < P; ++a) {
        const double h = 1e-6;
        xp[a] = x[a] + h;
        const auto rp = residual(xp, static_cast<int>(k));
        xp[a] = x[a] - h;
        const auto rm = residual(xp, static_cast<int>(k));
        xp[a] = x[a];
        J.col(a) = (rp - rm) / (2 * h);
      }
      acc.add(r.data(), 9, J.data(), idx.data(), P, 1.0, false);
    }
  }
  Mat3 base_ = Mat3::Identity();

 private:
  const std::vector<Eigen::VectorXd>& dq_;
  const std::vector<Mat3>& R_;
  int n_;
};

}  // namespace

bool fitPoe(const Dataset& d, const Factorization& f, double cx, double cy, PoeFit& out, std::string* why,
            double fixed_focal) {
  auto failWith = [&](const std::string& s) {
    if (why) *why = s;
    return false;
  };
  const int n = d.dof;
  const int K = static_cast<int>(f.samples.size());
  if (K < n + 2) return failWith("too few samples placed for the kinematics");
  // reference sample: closest to the median joints
  Eigen::VectorXd med(n);
  for (int i = 0; i < n; ++i) {
    std::vector<double> v;
    for (int k : f.samples) v.push_back(d.samples[k].q[i]);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    med[i] = v[v.size() / 2];
  }
  int r = 0;
  double best = HUGE_VAL;
  for (int a = 0; a < K; ++a) {
    const double dist = (d.samples[f.samples[a]].q - med).norm();
    if (dist < best) {
      best = dist;
      r = a;
    }
  }
  out.q_ref = d.samples[f.samples[r]].q;
  std::vector<Eigen::VectorXd> dq(K);
  for (int a = 0; a < K; ++a) dq[a] = d.samples[f.samples[a]].q - out.q_ref;
  out.moving.assign(n, 0);
  std::vector<int> mov;
  for (int i = 0; i < n; ++i) {
    double ss = 0;
    for (int a = 0; a < K; ++a) ss += dq[a][i] * dq[a][i];
    if (std::sqrt(ss / K) > 1e-3) {
      out.moving[i] = 1;
      mov.push_back(i);
    }
  }
  // linear initial axes: log(R_k R_ref^T) ~ Omega dq_k
  const Mat3& Rr = f.R[r];
  Eigen::MatrixXd Dq(mov.size(), K), Wl(3, K);
  for (int a = 0; a < K; ++a) {
    for (std::size_t c = 0; c < mov.size(); ++c) Dq(c, a) = dq[a][mov[c]];
    Wl.col(a) = vectorFromRotation(f.R[a] * Rr.transpose());
  }
  const Eigen::MatrixXd Om = Wl * Dq.transpose() * (Dq * Dq.transpose()).inverse();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3 * n + 3);
  for (int i = 0; i < n; ++i) x.segment<3>(3 * i) = Vec3(0, 0, 1);
  for (std::size_t c = 0; c < mov.size(); ++c) {
    Vec3 w = Om.col(c);
    if (w.norm() < 1e-9) w = Vec3(0, 0, 1);
    x.segment<3>(3 * mov[c]) = w.normalized();
  }
  // a joint that never moves: its axis is arbitrary; any unit vector predicts the same
  PoeRotationProblem prob(dq, f.R, n);
  prob.base_ = Rr;
  MinimizeOptions mo;
  mo.max_iterations = 40;
  mo.ftol_rel = 1e-12;
  minimizeLm(prob, x, mo);
  prob.unpack(x, out.omega, out.R_ref);
  // translations: sum_i (P_{i-1} - P_i) p_i + P_n t_ref - e3 f / s_k = [(b_k - c)/s_k; 0]
  const int U = 3 * n + 3 + 1;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * K + n, U);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(3 * K + n);
  const Vec2 c(cx, cy);
  for (int a = 0; a < K; ++a) {
    Mat3 P = Mat3::Identity();
    for (int i = 0; i < n; ++i) {
      const Mat3 Pn = P * expSO3(out.omega.col(i) * dq[a][i]);
      A.block<3, 3>(3 * a, 3 * i) = P - Pn;
      P = Pn;
    }
    A.block<3, 3>(3 * a, 3 * n) = P;
    A(3 * a + 2, 3 * n + 3) = -1.0 / f.s[a];
    y.segment<2>(3 * a) = (f.b[a] - c) / f.s[a];
    if (fixed_focal > 0) {
      y[3 * a + 2] = fixed_focal / f.s[a];
      A(3 * a + 2, 3 * n + 3) = 0;
    }
  }
  // pin each axis point along its axis (the point on a line is free along it)
  const double reg = 1e-3 * std::sqrt(static_cast<double>(K));
  for (int i = 0; i < n; ++i) A.block<1, 3>(3 * K + i, 3 * i) = reg * out.omega.col(i).transpose();
  // joints that never move have no data: also pin their points to the origin softly
  const Eigen::VectorXd sol = A.colPivHouseholderQr().solve(y);
  out.point.resize(3, n);
  for (int i = 0; i < n; ++i) out.point.col(i) = sol.segment<3>(3 * i);
  out.t_ref = sol.segment<3>(3 * n);
  out.focal = fixed_focal > 0 ? fixed_focal : sol[3 * n + 3];
  const Eigen::VectorXd res = (A * sol - y).head(3 * K);
  // spread of the observed positions, for a relative misfit
  Eigen::Matrix3Xd T(3, K);
  for (int a = 0; a < K; ++a) T.col(a) << (f.b[a] - c) / f.s[a], out.focal / f.s[a];
  const double spread = std::sqrt((T.colwise() - T.rowwise().mean()).squaredNorm() / K);
  out.residual = std::sqrt(res.squaredNorm() / K) / std::max(spread, 1e-12);
  if (!(out.focal > 0) || !std::isfinite(out.focal)) return failWith("focal length from the kinematics is not positive");
  return true;
}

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
  Vec3 o_prev = p.point.col(0), x_prev = Vec3::Zero();
  Vec3 any = std::abs(z[0].x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  x_prev = (any - any.dot(z[0]) * z[0]).normalized();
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
