#include "dvs/fit.hpp"

#include <cmath>

#include "dvs/init.hpp"

namespace dvs {
namespace detail {

bool dhFixedByGauge(int link, int entry, int dof) { return (link == 0 && entry < 2) || link == dof - 1; }

double featureMs(const Eigen::Matrix3Xd& F) {
  const Vec3 c = F.rowwise().mean();
  return (F.colwise() - c).squaredNorm() / F.cols();
}

Gauge startGauge(const Model& m, int ref, std::size_t observations) {
  Gauge g;
  g.ref_camera = ref;
  g.feature_ms = featureMs(m.features);
  g.weight = 10.0 * std::sqrt(static_cast<double>(observations));
  return g;
}

Camera guessCamera(const CameraInfo& ci, double focal) {
  Camera cam;
  cam.name = ci.name;
  cam.width = ci.width;
  cam.height = ci.height;
  cam.fx = cam.fy = focal;
  const Vec2 centre = imageCentre(cam.width, cam.height);
  cam.cx = centre.x();
  cam.cy = centre.y();
  return cam;
}

// Adds the scale gauge residual w (ms(F) / ms0 - 1), F at x[off + 3j]. Relative, so that it
// holds the scale as firmly whatever the model's units: a start in metres (learnFrom's, whose
// features span a few centimetres) as one whose features have unit RMS radius.
void addScaleGauge(const Eigen::Matrix3Xd& F, int off, const Gauge& g, Accumulator& acc, std::vector<double>& Jbuf,
                   std::vector<int>& idx) {
  const int m = static_cast<int>(F.cols());
  const Vec3 c = F.rowwise().mean();
  const double ms0 = std::max(g.feature_ms, 1e-300);
  const double r = g.weight * (featureMs(F) / ms0 - 1);
  Jbuf.resize(3 * m);
  idx.resize(3 * m);
  for (int j = 0; j < m; ++j)
    for (int a = 0; a < 3; ++a) {
      Jbuf[3 * j + a] = g.weight * 2.0 * (F(a, j) - c[a]) / (m * ms0);
      idx[3 * j + a] = off < 0 ? -1 : off + 3 * j + a;
    }
  acc.add(&r, 1, Jbuf.data(), idx.data(), 3 * m, 1.0, false);
}

ParamMap ParamMap::make(const Model& m, const Gauge& g, bool kin, bool feat, bool cams) {
  ParamMap p;
  p.index.assign(m.numParams(), -1);
  if (kin) p.freeKinematics(m);
  if (feat)
    for (int j = 0; j < m.numFeatures(); ++j) p.freeFeature(m, j);
  if (cams)
    for (int c = 0; c < m.numCameras(); ++c) p.freeCamera(m, c, true, c != g.ref_camera);
  return p;
}

void ParamMap::freeKinematics(const Model& m) {
  const int n = m.dof();
  for (int a = 0; a < 6; ++a)
    if (index[a] < 0) index[a] = free++;
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 4; ++a)
      if (!dhFixedByGauge(i, a, n) && index[m.offsetDh(i) + a] < 0) index[m.offsetDh(i) + a] = free++;
}

void ParamMap::freeFeature(const Model& m, int j) {
  for (int a = 0; a < 3; ++a)
    if (index[m.offsetFeature(j) + a] < 0) index[m.offsetFeature(j) + a] = free++;
}

void ParamMap::freeCamera(const Model& m, int c, bool intrinsics, bool extrinsics) {
  for (int a = intrinsics ? 0 : 4; a < (extrinsics ? 10 : 4); ++a)
    if (index[m.offsetCamera(c) + a] < 0) index[m.offsetCamera(c) + a] = free++;
}

void StageC::evaluate(const Eigen::VectorXd& x, Accumulator& acc) const {
  Eigen::VectorXd full = full_;
  map_.scatter(x, full);
  Model& m = work_;
  if (m.numParams() != model_.numParams()) m = model_;
  m.fromParams(full);
  const int n = m.dof();
  const int K = 6 + 4 * n + 3 + Model::kCameraParams;
  std::vector<double>& J = jb_;
  std::vector<int>& idx = ib_;
  J.resize(2 * K);
  idx.resize(K);
  for (std::size_t k = 0; k < d_.samples.size(); ++k) {
    const auto& obs = d_.samples[k].obs;
    if (obs.empty()) continue;
    forward(m, d_.samples[k].q, ws_);
    for (std::size_t o = 0; o < obs.size(); ++o) {
      if (!active_[off_[k] + o]) continue;
      const Observation& ob = obs[o];
      Vec2 uv;
      if (!acc.want_gradient) {  // the cost alone: the same pixels, no Jacobian
        addPixelCost(acc, project(m, ws_, ob.camera, ob.feature, uv), uv, ob);
        continue;
      }
      if (!projectWithJacobians(m, ws_, ob.camera, ob.feature, uv, J_)) {
        const double r[2] = {kBehindCameraPx, kBehindCameraPx};
        acc.add(r, 2, J.data(), idx.data(), 0);
        continue;
      }
      const double r[2] = {uv.x() - ob.u, uv.y() - ob.v};
      Eigen::Map<Eigen::Matrix<double, 2, Eigen::Dynamic>> Jm(J.data(), 2, K);
      int col = 0;
      for (int a = 0; a < 6; ++a, ++col) {
        Jm.col(col) = J_.dbase.col(a);
        idx[col] = map_.index[a];
      }
      for (int a = 0; a < 4 * n; ++a, ++col) {
        Jm.col(col) = J_.ddh.col(a);
        idx[col] = map_.index[6 + a];
      }
      for (int a = 0; a < 3; ++a, ++col) {
        Jm.col(col) = J_.dfeature.col(a);
        idx[col] = map_.index[m.offsetFeature(ob.feature) + a];
      }
      const int oc = m.offsetCamera(ob.camera);
      for (int a = 0; a < 4; ++a, ++col) {
        Jm.col(col) = J_.dintrinsics.col(a);
        idx[col] = map_.index[oc + a];
      }
      for (int a = 0; a < 6; ++a, ++col) {
        Jm.col(col) = J_.dextrinsics.col(a);
        idx[col] = map_.index[oc + 4 + a];
      }
      for (int a = 0; a < 4; ++a, ++col) {
        Jm.col(col) = J_.ddistortion.col(a);
        idx[col] = map_.index[oc + 10 + a];
      }
      acc.add(r, 2, J.data(), idx.data(), K);
    }
  }
  if (gauge_scale_) {
    const int off0 = map_.index[m.offsetFeature(0)];
    // features are contiguous in the free vector when free
    addScaleGauge(m.features, off0, g_, acc, gj_, gi_);
  }
}

std::size_t rejectOutliers(Observations& ob, const Model& model, const LearnOptions& o, double* threshold,
                           double* sigma, const std::vector<char>& held) {
  const Dataset& d = ob.d;
  const std::vector<double> err = ob.errors(model);
  std::vector<double> res;
  for (std::size_t i = 0; i < err.size(); ++i)
    if (ob.active[i]) res.push_back(err[i]);
  std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
  const double med = res[res.size() / 2];
  *sigma = med / 1.1774;  // median radius of a 2D Gaussian is 1.1774 sigma
  const double thr = std::max(o.outlier_px, 4.5 * med);
  *threshold = thr;
  std::vector<int> beyond(d.features, 0);
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
      beyond[d.samples[k].obs[a].feature] += err[ob.off[k] + a] > thr;
  std::size_t changed = 0;
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      const std::size_t i = ob.off[k] + a;
      const int j = d.samples[k].obs[a].feature;
      const bool fixed = !held.empty() && held[j];
      if (!fixed && ob.per_feature[j] < 2) continue;  // unidentifiable: stays out
      const char in = err[i] <= thr || (!fixed && beyond[j] > 0.4 * ob.per_feature[j]);
      if (ob.active[i] != in) {
        ob.active[i] = in;
        ++changed;
      }
    }
  return changed;
}

bool resectFromModel(const Observations& ob, int c, Model& model, const std::vector<char>& placed) {
  const Dataset& d = ob.d;
  Workspace ws(model);
  std::vector<Vec3> X;
  std::vector<Vec2> uv;
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    if (d.samples[k].obs.empty()) continue;
    forward(model, d.samples[k].q, ws);
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      const Observation& o = d.samples[k].obs[a];
      if (o.camera == c && ob.active[ob.off[k] + a] && (placed.empty() || placed[o.feature])) {
        X.push_back(ws.p_w.col(o.feature));
        uv.emplace_back(o.u, o.v);
      }
    }
  }
  Camera cam = model.cameras[c];
  if (!init::resectCamera(X, uv, cam)) return false;
  cam.fy = cam.fx = 0.5 * (cam.fx + cam.fy);
  model.cameras[c] = cam;
  return true;
}

void summarizeTraining(const Observations& ob, const Model& m, LearnSummary& sum) {
  const Dataset& d = ob.d;
  const std::vector<double> err = ob.errors(m);
  double se = 0;
  std::size_t cnt = 0;
  sum.rejected_samples.clear();
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    bool rejected = false;
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      const std::size_t i = ob.off[k] + a;
      if (!ob.active[i]) rejected = true;
      else if (std::isfinite(err[i])) {
        se += err[i];
        ++cnt;
      }
    }
    if (rejected) sum.rejected_samples.push_back(static_cast<int>(k));
  }
  sum.observations = ob.off.back();
  sum.rejected = sum.observations - ob.numActive();
  sum.train_mean_px = cnt ? se / cnt : HUGE_VAL;  // nothing predicted in front of a camera: no fit
}

Eigen::Matrix<double, 5, 1> squareShape(const Vec3 p[4]) {
  const Vec3 d1 = p[0] - p[2], d2 = p[1] - p[3];
  const double L2 = std::max(0.5 * (d1.squaredNorm() + d2.squaredNorm()), 1e-300);
  Eigen::Matrix<double, 5, 1> g;
  g.head<3>() = (p[0] - p[1] + p[2] - p[3]) / std::sqrt(L2);
  g[3] = (d1.squaredNorm() - d2.squaredNorm()) / (2 * L2);
  g[4] = d1.dot(d2) / L2;
  return g;
}

void addSquareTerms(const std::vector<Square>& squares, const Eigen::Matrix3Xd& F, const std::vector<int>& first,
                    double w, Accumulator& acc) {
  for (const Square& q : squares) {
    int idx[12];
    Vec3 p[4];
    bool free = false;
    for (int c = 0; c < 4; ++c) {
      p[c] = F.col(q[c]);
      for (int a = 0; a < 3; ++a) idx[3 * c + a] = first[q[c]] >= 0 ? first[q[c]] + a : -1;
      free = free || first[q[c]] >= 0;
    }
    if (!free) continue;
    const Eigen::Matrix<double, 5, 1> r = w * squareShape(p);
    const double h = 1e-6 * std::max(1e-12, (p[0] - p[2]).norm());
    Eigen::Matrix<double, 5, 12> J;
    for (int k = 0; k < 12; ++k) {
      Vec3 pp[4] = {p[0], p[1], p[2], p[3]}, pm[4] = {p[0], p[1], p[2], p[3]};
      pp[k / 3][k % 3] += h;
      pm[k / 3][k % 3] -= h;
      J.col(k) = w * (squareShape(pp) - squareShape(pm)) / (2 * h);
    }
    acc.add(r.data(), 5, J.data(), idx, 12, 1.0, false);
  }
}

void completeSquares(const std::vector<Square>& squares, Eigen::Matrix3Xd& F, std::vector<char>& placed) {
  for (const Square& q : squares)
    for (int c = 0; c < 4; ++c) {
      const int j = q[c], prev = q[(c + 3) % 4], next = q[(c + 1) % 4], opp = q[(c + 2) % 4];
      if (placed[j] || !placed[prev] || !placed[next] || !placed[opp]) continue;
      F.col(j) = F.col(prev) + F.col(next) - F.col(opp);
      placed[j] = 1;
    }
}

Eigen::MatrixXd pixelRows(const Model& m, Workspace& ws, const Eigen::VectorXd& q, const ParamMap& pm,
                          const std::vector<char>& rows_of, const std::vector<char>& seen,
                          std::vector<int>* cameras) {
  forward(m, q, ws);
  const int n = m.dof();
  std::vector<Eigen::Matrix<double, 2, Eigen::Dynamic>> rows;
  for (int c = 0; c < m.numCameras(); ++c) {
    if (!rows_of[c]) continue;
    const Camera& cam = m.cameras[c];
    for (int j = 0; j < m.numFeatures(); ++j) {
      if (!seen[j]) continue;
      Vec2 uv;
      if (!projectWithJacobians(m, ws, c, j, uv, ws.J)) continue;
      if (!insideImage(cam, uv.x(), uv.y())) continue;
      Eigen::Matrix<double, 2, Eigen::Dynamic> r = Eigen::Matrix<double, 2, Eigen::Dynamic>::Zero(2, pm.free);
      auto put = [&](int full, const Eigen::Ref<const Eigen::Vector2d>& col) {
        if (pm.index[full] >= 0) r.col(pm.index[full]) += col;
      };
      for (int a = 0; a < 6; ++a) put(Model::offsetBase() + a, ws.J.dbase.col(a));
      for (int i = 0; i < 4 * n; ++i) put(m.offsetDh(0) + i, ws.J.ddh.col(i));
      for (int a = 0; a < 3; ++a) put(m.offsetFeature(j) + a, ws.J.dfeature.col(a));
      for (int a = 0; a < 4; ++a) put(m.offsetCamera(c) + a, ws.J.dintrinsics.col(a));
      for (int a = 0; a < 6; ++a) put(m.offsetCamera(c) + 4 + a, ws.J.dextrinsics.col(a));
      for (int a = 0; a < 4; ++a) put(m.offsetCamera(c) + 10 + a, ws.J.ddistortion.col(a));
      rows.push_back(r);
      if (cameras) cameras->push_back(c);
    }
  }
  Eigen::MatrixXd J(2 * rows.size(), pm.free);
  for (std::size_t i = 0; i < rows.size(); ++i) J.middleRows(2 * i, 2) = rows[i];
  return J;
}


}  // namespace detail
}  // namespace dvs
