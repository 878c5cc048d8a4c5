#include "dvs/refit.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "dvs/fit.hpp"
#include "util.hpp"

namespace dvs {
using namespace detail;
namespace {

// The model with d's cameras and features: new cameras (beyond m's) start with the image
// centre as principal point and no pose, new features at the origin of the end effector.
Model extendedModel(const Model& m, const Dataset& d) {
  if (d.dof != m.dof())
    throw std::invalid_argument("refit: the dataset has " + std::to_string(d.dof) + " joints, the model " +
                                std::to_string(m.dof()));
  if (d.numCameras() < m.numCameras() || d.features < m.numFeatures())
    throw std::invalid_argument("refit: the dataset has fewer cameras (" + std::to_string(d.numCameras()) +
                                ") or features (" + std::to_string(d.features) + ") than the model (" +
                                std::to_string(m.numCameras()) + ", " + std::to_string(m.numFeatures()) + ")");
  for (int c = 0; c < m.numCameras(); ++c) {
    const CameraInfo& ci = d.cameras[c];
    const Camera& k = m.cameras[c];
    if (ci.name != k.name || ci.width != k.width || ci.height != k.height)
      throw std::invalid_argument("refit: dataset camera " + std::to_string(c) + " is '" + ci.name + "' (" +
                                  std::to_string(ci.width) + "x" + std::to_string(ci.height) + "), the model's '" +
                                  k.name + "' (" + std::to_string(k.width) + "x" + std::to_string(k.height) +
                                  "); new cameras go after the model's");
  }
  Model out = m;
  for (int c = m.numCameras(); c < d.numCameras(); ++c) out.cameras.push_back(guessCamera(d.cameras[c], 1.2 * d.cameras[c].width));
  out.features.conservativeResize(3, d.features);
  for (int j = m.numFeatures(); j < d.features; ++j) out.features.col(j).setZero();
  return out;
}

// Rays closer than this (the widest angle between two detections' rays of a feature, in the
// end-effector frame) meet anywhere along them: a robot held still, or moved by a few mrad,
// sees a feature from one viewpoint, and its depth is noise. At 2 degrees a detection's 1 px
// (at 600 px focal length, 1.7 mrad) moves the depth by 5%; the samples of a refit are 10
// degrees apart or more (dvs adapt and durable.yaml, 2026-12-25).
constexpr double kMinParallaxRad = 2.0 * M_PI / 180.0;

enum class Triangulated { Placed, Never, Once, OneViewpoint, Behind };

// Why a feature seen `views` times was not triangulated, after "new feature J".
std::string triangulationText(Triangulated t, int views) {
  switch (t) {
    case Triangulated::OneViewpoint:
      return "is seen " + std::to_string(views) + " times from one viewpoint (its rays less than 2 degrees apart)";
    case Triangulated::Behind: return "has rays that do not meet in front of the cameras";
    case Triangulated::Never: return "is never seen";
    case Triangulated::Once:
    case Triangulated::Placed: break;
  }
  return "is seen once";
}

// Linear triangulation of feature j in the end-effector frame from its active observations in
// the cameras with usable[c]: each gives two rows of A [F; 1] = 0 with P = K cTw wTe(q).
// Placed only when two observations or more see it from viewpoints kMinParallaxRad apart, and
// the rays cross in front of every camera.
Triangulated triangulateFeature(const Observations& ob, const Model& m, int j, const std::vector<char>& usable,
                                Vec3& F) {
  const Dataset& d = ob.d;
  Workspace ws(m);
  std::vector<Eigen::Matrix<double, 3, 4>> P;
  std::vector<Vec2> uv;
  std::vector<Vec3> rays;  // the detections' directions in the end-effector frame
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    bool moved = false;
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      const Observation& o = d.samples[k].obs[a];
      if (o.feature != j || !usable[o.camera] || !ob.active[ob.off[k] + a]) continue;
      if (!moved) forward(m, d.samples[k].q, ws);
      moved = true;
      const Camera& c = m.cameras[o.camera];
      Mat3 K;
      K << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
      const Iso3 cTe = ws.cTw[o.camera] * endEffector(ws);
      P.push_back(K * cTe.matrix().topRows<3>());
      uv.emplace_back(o.u, o.v);
      rays.push_back((cTe.linear().transpose() * Vec3((o.u - c.cx) / c.fx, (o.v - c.cy) / c.fy, 1.0)).normalized());
    }
  }
  if (P.size() < 2) return P.empty() ? Triangulated::Never : Triangulated::Once;
  double widest = 1;  // the cosine of the widest angle between two of the rays
  for (std::size_t i = 0; i < rays.size(); ++i)
    for (std::size_t k = i + 1; k < rays.size(); ++k) widest = std::min(widest, rays[i].dot(rays[k]));
  if (widest > std::cos(kMinParallaxRad)) return Triangulated::OneViewpoint;
  Eigen::MatrixXd A(2 * P.size(), 4);
  for (std::size_t i = 0; i < P.size(); ++i) {
    // rows scaled by the depth row's norm so that every observation weighs about the same
    const double s = 1.0 / P[i].row(2).head<3>().norm();
    A.row(2 * i) = s * (uv[i].x() * P[i].row(2) - P[i].row(0));
    A.row(2 * i + 1) = s * (uv[i].y() * P[i].row(2) - P[i].row(1));
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (std::abs(h[3]) < 1e-12) return Triangulated::Behind;
  F = h.head<3>() / h[3];
  for (const auto& Pi : P)
    if (Pi.row(2).dot(h / h[3]) <= 0) return Triangulated::Behind;
  return F.allFinite() ? Triangulated::Placed : Triangulated::Behind;
}

// Prior of a pose parameter block (6 entries of the model's parameter vector at `off`): a
// residual w_t (p - p0) on its position, w_r log(R R0^T) on its orientation, where p is the
// translation itself (a base pose wTb) or the centre -R^T t of a camera (cTw).
struct PosePrior {
  int off = 0;
  Vec6 mean = Vec6::Zero();
  double w_t = 0, w_r = 0;
  bool camera = false;
  Vec6 residual(const Vec6& v) const {
    const Mat3 R = rotationFromVector(v.tail<3>()), R0 = rotationFromVector(mean.tail<3>());
    const Vec3 p = camera ? Vec3(-R.transpose() * v.head<3>()) : Vec3(v.head<3>());
    const Vec3 p0 = camera ? Vec3(-R0.transpose() * mean.head<3>()) : Vec3(mean.head<3>());
    Vec6 r;
    r.head<3>() = w_t * (p - p0);
    r.tail<3>() = w_r * vectorFromRotation(R * R0.transpose());
    return r;
  }
};

// Prior of one parameter: w (x - mean).
struct ScalarPrior {
  int full = 0;
  double mean = 0, w = 0;
};

// Prior of square pixels of a camera whose fx is at `fx` (fy follows): w (fy / fx - 1).
struct AspectPrior {
  int fx = 0;
  double w = 0;
};

// MAP problem: the pixels of StageC plus the small-change prior (not robust: a Gaussian), its
// spreads `prior_scale` times those of the terms given (RefitPrior::wide: a larger change).
class MapProblem : public LsqProblem {
 public:
  MapProblem(const StageC& pixels, const ParamMap& pm, const Model& start, std::vector<ScalarPrior> scalars,
             std::vector<PosePrior> poses, std::vector<AspectPrior> aspects, const std::vector<Square>& squares,
             double square_w, double prior_scale = 1)
      : pixels_(pixels),
        pm_(pm),
        start_(start),
        full0_(start.toParams()),
        scalars_(std::move(scalars)),
        poses_(std::move(poses)),
        aspects_(std::move(aspects)),
        squares_(squares),
        square_w_(square_w) {
    for (ScalarPrior& q : scalars_) q.w /= prior_scale;
    for (PosePrior& q : poses_) q.w_t /= prior_scale, q.w_r /= prior_scale;
    for (AspectPrior& q : aspects_) q.w /= prior_scale;
  }
  int numParams() const override { return pixels_.numParams(); }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    pixels_.evaluate(x, acc);
    evaluatePrior(x, acc);
    evaluateSquares(x, acc);
  }
  /// The small-change prior's terms alone (scalars, poses, aspects).
  void evaluatePrior(const Eigen::VectorXd& x, Accumulator& acc) const {
    for (const ScalarPrior& s : scalars_) {
      const int i = pm_.index[s.full];
      if (i < 0) continue;
      const double r = s.w * (x[i] - s.mean), J = s.w;
      acc.add(&r, 1, &J, &i, 1, 1.0, false);
    }
    for (const PosePrior& p : poses_) {
      Vec6 v;
      int idx[6];
      for (int a = 0; a < 6; ++a) {
        idx[a] = pm_.index[p.off + a];
        v[a] = idx[a] >= 0 ? x[idx[a]] : full0_[p.off + a];
      }
      const Vec6 r = p.residual(v);
      Eigen::Matrix<double, 6, 6> J;  // central differences: 12 small evaluations
      for (int a = 0; a < 6; ++a) {
        const double h = 1e-6;
        Vec6 vp = v, vm = v;
        vp[a] += h;
        vm[a] -= h;
        J.col(a) = (p.residual(vp) - p.residual(vm)) / (2 * h);
      }
      acc.add(r.data(), 6, J.data(), idx, 6, 1.0, false);
    }
    for (const AspectPrior& a : aspects_) {
      const int idx[2] = {pm_.index[a.fx], pm_.index[a.fx + 1]};
      const double fx = idx[0] >= 0 ? x[idx[0]] : full0_[a.fx], fy = idx[1] >= 0 ? x[idx[1]] : full0_[a.fx + 1];
      const double r = a.w * (fy / fx - 1), J[2] = {-a.w * fy / (fx * fx), a.w / fx};
      acc.add(&r, 1, J, idx, 2, 1.0, false);
    }
  }
  void evaluateSquares(const Eigen::VectorXd& x, Accumulator& acc) const {
    if (square_w_ > 0 && !squares_.empty()) {
      const int m = start_.numFeatures();
      Eigen::Matrix3Xd F(3, m);
      std::vector<int> first(m);
      for (int j = 0; j < m; ++j) {
        const int o = start_.offsetFeature(j);
        first[j] = pm_.index[o];
        for (int a = 0; a < 3; ++a) F(a, j) = pm_.index[o + a] >= 0 ? x[pm_.index[o + a]] : full0_[o + a];
      }
      addSquareTerms(squares_, F, first, square_w_, acc);
    }
  }

 private:
  const StageC& pixels_;
  const ParamMap& pm_;
  const Model& start_;
  Eigen::VectorXd full0_;
  std::vector<ScalarPrior> scalars_;
  std::vector<PosePrior> poses_;
  std::vector<AspectPrior> aspects_;
  const std::vector<Square>& squares_;
  double square_w_;
};

// Which of two sizes of change the samples make more likely (Bayesian model choice): the prior
// as given (a bump) or every spread `wide` times larger (the camera or link moved further), by
// the evidence p(pixels | size) of the fit linearised at x. With u the prior's residuals in
// units of their spreads (N(0, lambda^2 I) under size lambda), B the pixels' Jacobian in u (in
// units of the noise), y the pixels' pseudo-data, z = B^T y and H = B^T B:
//   log p = 1/2 lambda^2 z^T (I + lambda^2 H)^-1 z - 1/2 log det(I + lambda^2 H) + const.
// Returns 1 or `wide`; 1 when the linearisation is degenerate.
double likelierPriorSize(const StageC& pixels, const MapProblem& P, const Eigen::VectorXd& x, double huber_px,
                         double noise_px, double wide) {
  const int n = P.numParams();
  Accumulator data(n, huber_px, true), prior(n, huber_px, true);
  pixels.evaluate(x, data);
  P.evaluatePrior(x, prior);
  data.finish();
  prior.finish();
  const Eigen::LLT<Eigen::MatrixXd> L(prior.normal);
  if (L.info() != Eigen::Success) return 1.0;
  const Eigen::MatrixXd Linv = L.matrixL().solve(Eigen::MatrixXd::Identity(n, n));
  if (!Linv.allFinite()) return 1.0;
  // in u: H = L^-1 Hd L^-T, u* = L^-1 g_p / s, B^T e* = L^-1 g_d / s (g = J^T r: half the gradient)
  const Eigen::MatrixXd H = Linv * data.normal * Linv.transpose();
  const Eigen::VectorXd u = Linv * (0.5 * prior.gradient) / noise_px;
  const Eigen::VectorXd Be = Linv * (0.5 * data.gradient) / noise_px;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (H + H.transpose()));
  if (es.info() != Eigen::Success) return 1.0;
  const Eigen::VectorXd d = es.eigenvalues().cwiseMax(0.0);
  const Eigen::VectorXd w = es.eigenvectors().transpose() * (H * u - Be);
  auto logp = [&](double lam) {
    const double l2 = lam * lam;
    double v = 0;
    for (int i = 0; i < n; ++i) v += 0.5 * l2 * w[i] * w[i] / (1 + l2 * d[i]) - 0.5 * std::log1p(l2 * d[i]);
    return v;
  };
  const double a = logp(1.0), b = logp(wide);
  return std::isfinite(a) && std::isfinite(b) && b > a ? wide : 1.0;
}

// The prior's terms for the chosen modules of the old model m0 (inside the extended model m).
void priorTerms(const Model& m0, const Model& m, const Dataset& d, const RefitModules& which,
                std::vector<ScalarPrior>& scalars, std::vector<PosePrior>& poses, std::vector<AspectPrior>& aspects) {
  const RefitPrior& p = which.prior;
  if (!p.enabled) return;
  const double s = p.noise_px;  // MAP: pixel residuals are in units of s, so is the prior
  if (!which.cameras.empty()) {
    // a camera's distance to the features, averaged over the samples
    Workspace ws(m0);
    std::vector<double> dist(m0.numCameras(), 0.0);
    int n = 0;
    for (const Sample& smp : d.samples) {
      forward(m0, smp.q, ws);
      const Vec3 c = ws.p_w.rowwise().mean();
      for (int k = 0; k < m0.numCameras(); ++k) dist[k] += (ws.cTw[k] * c).norm();
      ++n;
    }
    for (int c : which.cameras) {
      if (c >= m0.numCameras()) continue;
      const Camera& k = m0.cameras[c];
      PosePrior pp;
      pp.off = m.offsetCamera(c) + 4;
      pp.mean = k.extrinsics;
      pp.w_t = s / (p.camera_shift * std::max(1e-9, n ? dist[c] / n : 1.0));
      pp.w_r = s / p.camera_turn_rad;
      pp.camera = true;
      poses.push_back(pp);
      if (which.intrinsics) {
        const int o = m.offsetCamera(c);
        scalars.push_back({o, k.fx, s / (p.focal * k.fx)});
        scalars.push_back({o + 1, k.fy, s / (p.focal * k.fy)});
        scalars.push_back({o + 2, k.cx, s / p.principal_px});
        scalars.push_back({o + 3, k.cy, s / p.principal_px});
      }
    }
  }
  // a new camera: square pixels, the principal point near the image centre
  for (int c = m0.numCameras(); c < m.numCameras(); ++c) {
    const Camera& k = m.cameras[c];
    const int o = m.offsetCamera(c);
    aspects.push_back({o, s / p.new_camera_aspect});
    const Vec2 centre = imageCentre(k.width, k.height);
    scalars.push_back({o + 2, centre.x(), s / (p.new_camera_principal * k.width)});
    scalars.push_back({o + 3, centre.y(), s / (p.new_camera_principal * k.width)});
  }
  if (which.structure && m0.numFeatures() > 0) {
    const double radius = std::sqrt(featureMs(m0.features));
    for (int j = 0; j < m0.numFeatures(); ++j)
      for (int a = 0; a < 3; ++a)
        scalars.push_back({m.offsetFeature(j) + a, m0.features(a, j), s / (p.feature_shift * radius)});
  }
  if (which.kinematics) {
    double reach = 0;
    for (int i = 0; i < m0.dof(); ++i) reach += std::abs(m0.dh(i, 1)) + std::abs(m0.dh(i, 2));
    reach = std::max(reach, 1e-9);
    PosePrior pb;
    pb.off = Model::offsetBase();
    pb.mean = m0.base;
    pb.w_t = s / (p.link_length * reach);
    pb.w_r = s / p.link_angle_rad;
    poses.push_back(pb);
    for (int i = 0; i < m0.dof(); ++i)
      for (int a = 0; a < 4; ++a) {
        const bool length = a == 1 || a == 2;
        scalars.push_back({m.offsetDh(i) + a, m0.dh(i, a), s / (length ? p.link_length * reach : p.link_angle_rad)});
      }
  }
}

// Start values of the new features and cameras: features triangulated by the cameras the
// model knows, then each new camera resected on the placed features, then the features only
// a new camera sees, then the corner of a square tag whose three others are placed (the square
// places it, seen or not); a feature seen once, or from one viewpoint, is put at the marker's
// depth on its ray, with a prior (`weak`) of the marker's size around it, and marked unplaced. A
// feature that cannot be placed keeps its observations out of the fit. why[j]: how feature j's
// triangulation ended.
void placeNewModules(Observations& ob, Model& model, int old_cameras, int old_features, double weak_noise_px,
                     std::vector<ScalarPrior>& weak, LearnSummary& sum, std::vector<Triangulated>& why) {
  const Dataset& d = ob.d;
  std::vector<char> placed(d.features, 0), usable(d.numCameras(), 0);
  std::fill(placed.begin(), placed.begin() + old_features, 1);
  std::fill(usable.begin(), usable.begin() + old_cameras, 1);
  why.assign(d.features, Triangulated::Placed);
  auto triangulate = [&]() {
    for (int j = old_features; j < d.features; ++j) {
      if (placed[j]) continue;
      Vec3 F;
      why[j] = triangulateFeature(ob, model, j, usable, F);
      if (why[j] == Triangulated::Placed) {
        model.features.col(j) = F;
        placed[j] = 1;
      }
    }
  };
  triangulate();
  for (int c = old_cameras; c < d.numCameras(); ++c) {
    if (!resectFromModel(ob, c, model, placed)) {
      std::size_t seen = 0;
      for (std::size_t k = 0; k < d.samples.size(); ++k)
        for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
          const Observation& o = d.samples[k].obs[a];
          seen += o.camera == c && placed[o.feature] && ob.active[ob.off[k] + a];
        }
      throw std::invalid_argument(
          "refit: new camera '" + d.cameras[c].name + "' sees " + std::to_string(seen) +
          " detections of features the model can place; " +
          (seen < 6 ? std::string("at least 6 (not all in one plane) are needed")
                    : std::string("they do not determine it (too near one plane, or too few views: more samples "
                                  "are needed)")));
    }
    usable[c] = 1;
  }
  if (d.numCameras() > old_cameras) triangulate();
  // a corner of a square tag whose other three are placed completes the square
  completeSquares(d.squares, model.features, placed);
  // the marker's size and the placed new features (old ones when none is new)
  std::vector<int> ref;
  for (int j = old_features; j < d.features; ++j)
    if (placed[j]) ref.push_back(j);
  if (ref.empty())
    for (int j = 0; j < old_features; ++j) ref.push_back(j);
  Eigen::Matrix3Xd R(3, ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i) R.col(i) = model.features.col(ref[i]);
  const double radius = ref.size() > 1 ? std::sqrt(featureMs(R)) : 0;
  Workspace ws(model);
  for (int j = old_features; j < d.features; ++j) {
    if (placed[j]) continue;
    // seen once: on its ray, at the depth of the marker's centroid in that view
    for (std::size_t k = 0; k < d.samples.size() && !placed[j] && radius > 0; ++k)
      for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
        const Observation& o = d.samples[k].obs[a];
        if (o.feature != j || !usable[o.camera] || !ob.active[ob.off[k] + a]) continue;
        forward(model, d.samples[k].q, ws);
        const Camera& c = model.cameras[o.camera];
        const Iso3 cTe = ws.cTw[o.camera] * endEffector(ws);
        const double Z = (cTe * Vec3(R.rowwise().mean())).z();
        if (!(Z > 0)) continue;
        const Vec3 X_c((o.u - c.cx) / c.fx * Z, (o.v - c.cy) / c.fy * Z, Z);
        model.features.col(j) = cTe.inverse() * X_c;
        placed[j] = 1;
        for (int e = 0; e < 3; ++e)
          weak.push_back({model.offsetFeature(j) + e, model.features(e, j), weak_noise_px / radius});
        sum.warnings.push_back("new feature " + std::to_string(j) + " " + triangulationText(why[j], ob.per_feature[j]) +
                               ": placed at the marker's depth as a guess, marked unplaced");
        sum.unplaced_features.push_back(j);
        break;
      }
    if (placed[j]) continue;
    if (ob.per_feature[j] > 0)
      sum.warnings.push_back("new feature " + std::to_string(j) + " could not be placed (seen " +
                             std::to_string(ob.per_feature[j]) + " time(s)): left out");
    sum.unplaced_features.push_back(j);
    for (std::size_t k = 0; k < d.samples.size(); ++k)
      for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
        if (d.samples[k].obs[a].feature == j) ob.active[ob.off[k] + a] = 0;
    ob.per_feature[j] = 0;  // unidentifiable: outlier rejection leaves it out
  }
}

// The forecast of RefitForecast: the free parameters' covariance over the noise's, N^-1 (N the
// fit's information at its end: Huber-weighted pixels and the prior, both in units of the
// prior's noise), carried to each detection the model predicts at f.at of the features the
// samples see.
void forecastRefit(const LsqProblem& P, const Eigen::VectorXd& x, const Observations& ob, const Model& model,
                   const ParamMap& pm, const std::vector<int>& unplaced, const RefitForecast& f, double huber_px,
                   LearnSummary& sum) {
  Accumulator acc(P.numParams(), huber_px, true);
  P.evaluate(x, acc);
  acc.finish();
  Eigen::MatrixXd N = acc.normal;
  // a direction nothing informs (none should be left: every free parameter has a prior or
  // enough detections) would otherwise make the forecast infinite
  const double ridge = 1e-12 * std::max(1e-300, N.diagonal().maxCoeff());
  N.diagonal().array() += ridge;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(N);
  if (ldlt.info() != Eigen::Success) return;
  // the features the samples see: a marker swapped away is in the model still, but no longer
  // in the world
  std::vector<char> rows_of(model.numCameras(), 1), seen(model.numFeatures(), 0);
  for (int j = 0; j < model.numFeatures() && j < static_cast<int>(ob.per_feature.size()); ++j)
    seen[j] = ob.per_feature[j] > 0;
  for (int j : unplaced)
    if (j >= 0 && j < model.numFeatures()) seen[j] = 0;
  const double r0 = std::isfinite(f.model_ratio) && f.model_ratio >= 1 ? f.model_ratio : 1.0;
  std::vector<double> total(model.numCameras(), 0.0);
  std::vector<std::size_t> count(model.numCameras(), 0);
  Workspace ws(model);
  std::vector<int> cams;
  for (const Eigen::VectorXd& q : f.at) {
    cams.clear();
    const Eigen::MatrixXd J = pixelRows(model, ws, q, pm, rows_of, seen, &cams);
    if (J.rows() == 0) continue;
    const Eigen::MatrixXd S = ldlt.solve(J.transpose());  // N^-1 J^T
    for (std::size_t i = 0; i < cams.size(); ++i) {
      const int r = static_cast<int>(2 * i);
      const double v = 0.5 * (J.row(r).dot(S.col(r)) + J.row(r + 1).dot(S.col(r + 1)));
      total[cams[i]] += std::sqrt(r0 * r0 + std::max(0.0, v));
      ++count[cams[i]];
    }
  }
  double all = 0;
  std::size_t n = 0;
  sum.camera_expected_ratio.assign(model.numCameras(), std::numeric_limits<double>::quiet_NaN());
  for (int c = 0; c < model.numCameras(); ++c) {
    if (count[c]) sum.camera_expected_ratio[c] = total[c] / count[c];
    all += total[c];
    n += count[c];
  }
  sum.expected_ratio = n ? all / n : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

std::string RefitPrior::validate() const {
  if (!enabled) return "";
  if (!(noise_px > 0)) return "prior noise_px must be positive";
  if (!(wide >= 1)) return "prior wide must be 1 or more";
  for (double v : {camera_shift, camera_turn_rad, focal, principal_px, feature_shift, link_length, link_angle_rad,
                   new_camera_aspect, new_camera_principal, square_tolerance})
    if (!(v > 0)) return "every prior spread must be positive";
  return "";
}

Model refit(const Model& m0, const Dataset& d, const RefitModules& which, const LearnOptions& o,
            LearnSummary* summary, const RefitForecast& forecast) {
  const auto t0 = Clock::now();
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument(e);
  if (const std::string e = which.prior.validate(); !e.empty()) throw std::invalid_argument("refit: " + e);
  if (const std::string e = checkSquares(d.squares, d.features); !e.empty())
    throw std::invalid_argument("refit: the dataset's " + e);
  for (const Eigen::VectorXd& q : forecast.at)
    if (q.size() != m0.dof())
      throw std::invalid_argument("refit: a forecast configuration has " + std::to_string(q.size()) +
                                  " joints, the model " + std::to_string(m0.dof()));
  Model model = extendedModel(m0, d);
  const int c0 = m0.numCameras(), f0 = m0.numFeatures();
  const bool anything_new = d.numCameras() > c0 || d.features > f0;
  const bool all_cameras = static_cast<int>(which.cameras.size()) >= c0;
  if (which.cameras.empty() && !which.structure && !which.kinematics && !anything_new)
    throw std::invalid_argument("refit: choose at least one module (a camera, the structure or the kinematics)");
  if (which.kinematics && which.structure && all_cameras)
    throw std::invalid_argument("refit: every module chosen; learn the model anew instead");
  // free parameters: the chosen modules (joint 1's theta/d and the last link stay absorbed),
  // every new camera and every new feature
  ParamMap pm;
  pm.index.assign(model.numParams(), -1);
  if (which.kinematics) pm.freeKinematics(model);
  for (int j = which.structure ? 0 : f0; j < d.features; ++j) pm.freeFeature(model, j);
  for (int c : which.cameras) {
    if (c < 0 || c >= c0) throw std::invalid_argument("refit: no camera " + std::to_string(c) + " in the model");
    pm.freeCamera(model, c, which.intrinsics, true);
  }
  for (int c = c0; c < d.numCameras(); ++c) pm.freeCamera(model, c, true, true);
  Observations ob(d);
  // A new feature is placed from two views or more (or as a square's fourth corner, when the
  // other three are): with none seen twice, nothing can be.
  if (d.features > f0 && std::none_of(ob.per_feature.begin() + f0, ob.per_feature.end(), [](int n) { return n >= 2; }))
    throw std::invalid_argument("refit: none of the " + std::to_string(d.features - f0) +
                                " new features is detected twice; a new feature is placed from two views or more");
  Reporter rep(o);
  LearnSummary sum;
  std::vector<ScalarPrior> weak;
  std::vector<Triangulated> why;
  if (anything_new) placeNewModules(ob, model, c0, f0, which.prior.noise_px, weak, sum, why);
  // What placement could not place (a guess with a weak prior, or left out) informs nothing,
  // so neither its unknowns nor its detections count in whether the samples determine the rest.
  std::vector<char> unplaced(d.features, 0);
  for (int j : sum.unplaced_features) unplaced[j] = 1;
  if (d.features > f0 && std::all_of(unplaced.begin() + f0, unplaced.end(), [](char u) { return u != 0; })) {
    int viewpoint = 0, behind = 0, once = 0, never = 0;
    for (int j = f0; j < d.features; ++j) {
      viewpoint += why[j] == Triangulated::OneViewpoint;
      behind += why[j] == Triangulated::Behind;
      once += why[j] == Triangulated::Once;
      never += why[j] == Triangulated::Never;
    }
    std::vector<std::string> parts;
    if (viewpoint)
      parts.push_back(std::to_string(viewpoint) +
                      " seen from one viewpoint only (rays less than 2 degrees apart: move the arm between samples)");
    if (behind) parts.push_back(std::to_string(behind) + " with rays that do not meet in front of the cameras");
    if (once) parts.push_back(std::to_string(once) + " seen once");
    if (never) parts.push_back(std::to_string(never) + " never seen");
    throw std::invalid_argument("refit: none of the " + std::to_string(d.features - f0) +
                                " new features could be placed: " + joined(parts, ", "));
  }
  // observations that inform the free parameters: every one for structure or kinematics,
  // those of the chosen or new cameras and of new features otherwise
  std::size_t useful = 0;
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      const Observation& x = d.samples[k].obs[a];
      useful += ob.active[ob.off[k] + a] && !unplaced[x.feature] &&
                (which.structure || which.kinematics || x.camera >= c0 || x.feature >= f0 ||
                 std::find(which.cameras.begin(), which.cameras.end(), x.camera) != which.cameras.end());
    }
  // two residuals each: 1.5 times determined (a new feature seen twice has 4 for its 3); a
  // square tag whose corners are all free has 7 unknowns (pose and size), not 12
  int unknowns = pm.free;
  for (int j = f0; j < d.features; ++j) unknowns -= 3 * unplaced[j];
  for (const Square& q : d.squares)
    unknowns -= 5 * std::all_of(q.begin(), q.end(), [&](int j) {
                  return pm.index[model.offsetFeature(j)] >= 0 && !unplaced[j];
                });
  const std::size_t need = static_cast<std::size_t>(std::ceil(0.75 * unknowns));
  if (useful < need)
    throw std::invalid_argument("refit: " + std::to_string(useful) + " useful detections for " +
                                std::to_string(unknowns) + " unknowns; at least " + std::to_string(need) +
                                " are needed");
  std::vector<ScalarPrior> scalars;
  std::vector<PosePrior> poses;
  std::vector<AspectPrior> aspects;
  priorTerms(m0, model, d, which, scalars, poses, aspects);
  if (which.prior.enabled) scalars.insert(scalars.end(), weak.begin(), weak.end());
  // the squares' weight, in units of the pixel noise as the prior's (0: not kept square)
  const RefitPrior& rp = which.prior;
  const double square_w = rp.noise_px > 0 && rp.square_tolerance > 0 ? rp.noise_px / rp.square_tolerance : 0.0;
  Gauge g;  // no scale residual: the fixed modules hold the gauge
  StageSummary st;
  st.name = "refit";
  double prior_scale = 1;  // the prior's spreads' factor: RefitPrior::wide when the samples chose it
  // one MAP fit of the parameters `free` from the model as it stands, which it then holds
  auto mapFit = [&](const ParamMap& free, int iterations) {
    StageC C(d, ob.active, ob.off, model, free, g, false);
    MapProblem P(C, free, model, scalars, poses, aspects, d.squares, square_w, prior_scale);
    Eigen::VectorXd x = free.gather(model.toParams());
    MinimizeOptions mo;
    mo.huber_delta = o.huber_px;
    mo.max_iterations = iterations;
    const MinimizeResult r = minimizeLm(P, x, mo);
    model = C.modelAt(x);
    st.iterations += r.iterations;
    st.cost_after = r.cost_after / std::max<std::size_t>(1, ob.numActive());
    return r;
  };
  if (which.kinematics && which.structure) {
    // a changed last link (a tool adapter) moves the features rigidly: the structure alone
    // takes it up first, so that the kinematics start near their own change
    ParamMap ps;
    ps.index.assign(model.numParams(), -1);
    for (int j = 0; j < d.features; ++j) ps.freeFeature(model, j);
    mapFit(ps, 30);
  }
  // the features the fit holds: a detection of one far from its prediction is a false one
  std::vector<char> held(d.features);
  for (int j = 0; j < d.features; ++j) held[j] = pm.index[model.offsetFeature(j)] < 0;
  // the MAP fit, with the detections beyond its residuals' spread set aside and fitted again
  bool first_fit = true;
  auto fitWithoutOutliers = [&] {
    for (int round = 0; round < 3; ++round) {
      const MinimizeResult r = mapFit(pm, 60);
      if (first_fit) st.cost_before = r.cost_before / std::max<std::size_t>(1, ob.numActive());
      first_fit = false;
      double thr, sigma;
      if (rejectOutliers(ob, model, o, &thr, &sigma, held) == 0) break;
    }
  };
  fitWithoutOutliers();
  if (rp.enabled && rp.wide > 1 && !anything_new) {
    StageC C(d, ob.active, ob.off, model, pm, g, false);
    MapProblem P(C, pm, model, scalars, poses, aspects, d.squares, square_w);
    prior_scale = likelierPriorSize(C, P, pm.gather(model.toParams()), o.huber_px, rp.noise_px, rp.wide);
    // the wide fit's residuals are smaller: a false detection hidden in the first fit's spread
    // now stands out, so the outliers are judged again
    if (prior_scale != 1.0) fitWithoutOutliers();
  }
  sum.prior_scale = prior_scale;
  if (!forecast.at.empty()) {
    StageC C(d, ob.active, ob.off, model, pm, g, false);
    MapProblem P(C, pm, model, scalars, poses, aspects, d.squares, square_w, prior_scale);
    forecastRefit(P, pm.gather(model.toParams()), ob, model, pm, sum.unplaced_features, forecast, o.huber_px, sum);
  }
  st.seconds = secondsSince(t0);
  rep.line(st.brief());
  sum.stages.push_back(st);
  summarizeTraining(ob, model, sum);
  sum.seconds = secondsSince(t0);
  for (const std::string& w : sum.warnings) rep.line("warning: " + w);
  if (summary) *summary = sum;
  return model;
}

}  // namespace dvs
