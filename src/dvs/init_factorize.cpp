// Affine structure from motion with missing data (init.hpp, 1.): the views of every camera as
// one table, a complete block factorised (Tomasi-Kanade), grown by resection and intersection,
// upgraded to metric; factorizeCamera sets wrong detections aside and keeps one camera's views.
#include "dvs/init.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "dvs/init_detail.hpp"
#include "util.hpp"

namespace dvs::init {
using detail::fail;
using dvs::detail::kNaN;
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

// The table rows (samples) that see every feature of the set S.
std::vector<int> samplesSeeing(const CameraTable& t, const std::vector<char>& S) {
  std::vector<int> ks;
  for (int k = 0; k < t.N; ++k) {
    bool all = true;
    for (int j = 0; j < t.m && all; ++j)
      if (S[j] && !t.vis(k, j)) all = false;
    if (all) ks.push_back(k);
  }
  return ks;
}

// 1. Complete blocks: greedily drop features to maximise |samples seeing all| * |features|.
// Returns the feature sets met on the way that at least 4 samples see completely, best first.
std::vector<std::vector<char>> completeBlocks(const CameraTable& t) {
  const int N = t.N, m = t.m;
  std::vector<char> inS(m, 0);
  std::vector<int> seenCount(m, 0);
  for (int j = 0; j < m; ++j)
    for (int k = 0; k < N; ++k)
      if (t.vis(k, j)) {
        inS[j] = 1;
        ++seenCount[j];
      }
  std::vector<std::pair<double, std::vector<char>>> candidates;
  for (;;) {
    const int size = std::accumulate(inS.begin(), inS.end(), 0);
    if (size < 4) break;
    const auto ks = samplesSeeing(t, inS);
    if (ks.size() >= 4) candidates.emplace_back(static_cast<double>(ks.size()) * std::min(size, 10), inS);
    // drop the feature whose removal leaves most complete samples; on a tie (often zero
    // early on) the one seen least
    int bestDrop = -1;
    std::size_t bestCount = 0;
    for (int j = 0; j < m; ++j) {
      if (!inS[j]) continue;
      inS[j] = 0;
      const std::size_t c = samplesSeeing(t, inS).size();
      inS[j] = 1;
      if (bestDrop < 0 || c > bestCount || (c == bestCount && seenCount[j] < seenCount[bestDrop])) {
        bestDrop = j;
        bestCount = c;
      }
    }
    inS[bestDrop] = 0;
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<std::vector<char>> blocks;
  for (auto& cand : candidates) blocks.push_back(std::move(cand.second));
  return blocks;
}

// The affine reconstruction being grown: uv(k, j) = A_k F_j + b_k for the samples solved[k]
// and the features known[j].
struct AffineReconstruction {
  Eigen::Matrix3Xd F;
  std::vector<char> known, solved;
  std::vector<Eigen::Matrix<double, 2, 3>> A;
  std::vector<Vec2> b;
};

// 2. Tomasi-Kanade on the first block (best first) that is not planar: the rank-3 SVD of its
// centred measurements gives the affine cameras of its samples and its features. False when
// every block is planar.
bool factorizeBlock(const CameraTable& t, const std::vector<std::vector<char>>& blocks, AffineReconstruction& x) {
  const int N = t.N, m = t.m;
  std::vector<int> S, K;
  Eigen::MatrixXd Ablock, Fblock;
  Eigen::VectorXd rowMean;
  bool found = false;
  for (const std::vector<char>& block : blocks) {
    S.clear();
    K = samplesSeeing(t, block);
    for (int j = 0; j < m; ++j)
      if (block[j]) S.push_back(j);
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
  if (!found) return false;
  x.F = Eigen::Matrix3Xd::Constant(3, m, kNaN);
  x.known.assign(m, 0);
  x.solved.assign(N, 0);
  x.A.assign(N, Eigen::Matrix<double, 2, 3>::Zero());
  x.b.assign(N, Vec2::Zero());
  for (std::size_t i = 0; i < S.size(); ++i) {
    x.F.col(S[i]) = Fblock.col(i);
    x.known[S[i]] = 1;
  }
  for (std::size_t a = 0; a < K.size(); ++a) {
    x.A[K[a]] = Ablock.block<2, 3>(2 * a, 0);
    x.b[K[a]] = rowMean.segment<2>(2 * a);
    x.solved[K[a]] = 1;
  }
  return true;
}

// 3. Grow: resect samples, intersect features, then alternate over everything.
void grow(const CameraTable& t, AffineReconstruction& x) {
  const int N = t.N, m = t.m;
  for (int pass = 0; pass < 25; ++pass) {
    bool grew = false;
    for (int k = 0; k < N; ++k)
      if (!x.solved[k] && solveAffineCamera(t, k, x.F, x.known, x.A[k], x.b[k])) x.solved[k] = grew = 1;
    for (int j = 0; j < m; ++j) {
      Vec3 Fj;
      if (!x.known[j] && solveFeature(t, j, x.solved, x.A, x.b, Fj)) {
        x.F.col(j) = Fj;
        x.known[j] = grew = 1;
      }
    }
    if (!grew && pass > 0) {
      // alternation sweep to settle the estimates
      for (int k = 0; k < N; ++k)
        if (x.solved[k]) solveAffineCamera(t, k, x.F, x.known, x.A[k], x.b[k]);
      for (int j = 0; j < m; ++j) {
        Vec3 Fj;
        if (x.known[j] && solveFeature(t, j, x.solved, x.A, x.b, Fj)) x.F.col(j) = Fj;
      }
      if (pass > 12) break;
    }
  }
}

// The row of the symmetric M's six entries [m00 m01 m02 m11 m12 m22] in x^T M y.
Eigen::Matrix<double, 1, 6> symmetricForm(const Vec3& x, const Vec3& y) {
  Eigen::Matrix<double, 1, 6> r;
  r << x[0] * y[0], x[0] * y[1] + x[1] * y[0], x[0] * y[2] + x[2] * y[0], x[1] * y[1], x[1] * y[2] + x[2] * y[1],
      x[2] * y[2];
  return r;
}

// 4. Metric upgrade: find M = Q Q^T with a1 M a1 = a2 M a2, a1 M a2 = 0 for every sample (rows
// a1, a2 of its affine camera), so that A_k Q is a scaled orthographic camera. False when M has
// no positive eigenvalue.
bool metricUpgrade(const AffineReconstruction& x, int nsolved, Mat3& Q) {
  Eigen::MatrixXd C(2 * nsolved, 6);
  int row = 0;
  for (std::size_t k = 0; k < x.A.size(); ++k) {
    if (!x.solved[k]) continue;
    const Vec3 a1 = x.A[k].row(0).transpose(), a2 = x.A[k].row(1).transpose();
    const double nrm = a1.squaredNorm() + a2.squaredNorm();
    C.row(row++) = (symmetricForm(a1, a1) - symmetricForm(a2, a2)) / nrm;
    C.row(row++) = symmetricForm(a1, a2) / nrm;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> csvd(C, Eigen::ComputeFullV);
  Eigen::Matrix<double, 6, 1> mv = csvd.matrixV().col(5);
  Mat3 M;
  M << mv[0], mv[1], mv[2], mv[1], mv[3], mv[4], mv[2], mv[4], mv[5];
  if (M.trace() < 0) M = -M;
  Eigen::SelfAdjointEigenSolver<Mat3> es(M);
  Eigen::Vector3d ev = es.eigenvalues();
  if (ev.maxCoeff() <= 0) return false;
  for (int i = 0; i < 3; ++i) ev[i] = std::max(ev[i], 1e-6 * ev.maxCoeff());
  Q = es.eigenvectors() * ev.cwiseSqrt().asDiagonal();
  return true;
}

// The metric structure: F = (Q^-1 F_affine - centre) / rms, at unit RMS radius about its
// centroid, with the Q, centre and rms that undo it.
struct MetricStructure {
  Mat3 Q;
  Eigen::Matrix3Xd F;
  Vec3 centre;
  double rms = 0;
};

// 5. Structure: centre and scale the metric structure to unit RMS radius; false when it has
// no extent.
bool unitStructure(const AffineReconstruction& x, const Mat3& Q, MetricStructure& s) {
  const int m = static_cast<int>(x.known.size());
  const Mat3 Qinv = Q.inverse();
  s.Q = Q;
  s.F = Eigen::Matrix3Xd::Constant(3, m, kNaN);
  Vec3 centre = Vec3::Zero();
  int nk = 0;
  for (int j = 0; j < m; ++j)
    if (x.known[j]) {
      s.F.col(j) = Qinv * x.F.col(j);
      centre += s.F.col(j);
      ++nk;
    }
  centre /= nk;
  double ms = 0;
  for (int j = 0; j < m; ++j)
    if (x.known[j]) ms += (s.F.col(j) - centre).squaredNorm();
  const double rms = std::sqrt(ms / nk);
  if (!(rms > 0)) return false;
  for (int j = 0; j < m; ++j)
    if (x.known[j]) s.F.col(j) = (s.F.col(j) - centre) / rms;
  s.centre = centre;
  s.rms = rms;
  return true;
}

// 6. One reflection branch (`reflected`: the structure mirrored in z, the Necker reversal):
// per solved sample the rotation, scale and image of the origin from its affine camera, and
// the mean affine reprojection error.
Factorization reflectionBranch(const CameraTable& t, const AffineReconstruction& x, const MetricStructure& s,
                               bool reflected) {
  const int N = t.N, m = t.m;
  const Mat3 Dm = Eigen::Vector3d(1, 1, -1).asDiagonal();
  Factorization f;
  f.known = x.known;
  f.F = reflected ? Eigen::Matrix3Xd(Dm * s.F) : s.F;
  double err = 0;
  int nerr = 0;
  for (int k = 0; k < N; ++k) {
    if (!x.solved[k]) continue;
    // A Q maps metric structure (before centring/scaling) to pixels
    const Eigen::Matrix<double, 2, 3> AQ = x.A[k] * s.Q * s.rms;
    Vec3 r1 = AQ.row(0).transpose(), r2 = AQ.row(1).transpose();
    const double sk = 0.5 * (r1.norm() + r2.norm());
    if (!(sk > 0)) continue;
    r1.normalize();
    r2 = (r2 - r1.dot(r2) * r1).normalized();
    if (reflected) {
      r1 = Dm * r1;
      r2 = Dm * r2;
    }
    Mat3 R;
    R.row(0) = r1.transpose();
    R.row(1) = r2.transpose();
    R.row(2) = r1.cross(r2).transpose();
    const Vec2 bk = x.b[k] + x.A[k] * s.Q * s.centre;
    f.samples.push_back(k);
    f.R.push_back(R);
    f.s.push_back(sk);
    f.b.push_back(bk);
    for (int j = 0; j < m; ++j)
      if (x.known[j] && t.vis(k, j)) {
        const Vec2 pred = sk * (R * f.F.col(j)).head<2>() + bk;
        err += (pred - t.uv[k * m + j]).norm();
        ++nerr;
      }
  }
  f.residual_px = nerr ? err / nerr : 0;
  return f;
}

// Affine factorisation of the whole table, both reflection branches; the steps above in turn.
bool factorizeTable(const CameraTable& t, Factorization out[2], std::string* why) {
  // 1. complete blocks
  const std::vector<std::vector<char>> blocks = completeBlocks(t);
  if (blocks.empty()) return fail(why, "no 4 samples see 4 common features");
  // 2. Tomasi-Kanade on the best block that is not planar
  AffineReconstruction x;
  if (!factorizeBlock(t, blocks, x))
    return fail(why, "the features it sees together look planar (no 3D block of features)");
  // 3. grow to the other samples and features
  grow(t, x);
  const int nsolved = std::accumulate(x.solved.begin(), x.solved.end(), 0);
  if (nsolved < 4) return fail(why, "fewer than 4 samples could be placed");
  // 4. metric upgrade
  Mat3 Q;
  if (!metricUpgrade(x, nsolved, Q)) return fail(why, "metric upgrade failed");
  // 5. structure at unit RMS radius
  MetricStructure s;
  if (!unitStructure(x, Q, s)) return fail(why, "degenerate structure");
  // 6. both reflection branches
  for (int br = 0; br < 2; ++br) out[br] = reflectionBranch(t, x, s, br == 1);
  return true;
}

}  // namespace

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
    if (kept < 4) return fail(why, "fewer than 4 of its views could be placed");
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

}  // namespace dvs::init
