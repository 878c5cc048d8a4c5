#include "dvs/learn.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "dvs/evaluate.hpp"
#include "dvs/fit.hpp"
#include "dvs/init.hpp"
#include "dvs/lsq.hpp"

namespace dvs {
using namespace detail;
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// ---------------------------------------------------------------------------------------
// Stage A: cameras + structure + a free end-effector pose per sample.
class StageA : public LsqProblem {
 public:
  StageA(const Dataset& d, const std::vector<char>& active, const std::vector<std::size_t>& obs_offset,
         const std::vector<int>& samples, const Gauge& g, const Model& shape)
      : d_(d), active_(active), off_(obs_offset), samples_(samples), g_(g), shape_(shape) {
    nc_ = shape.numCameras();
    m_ = shape.numFeatures();
    offF_ = 10 * nc_;
    offP_ = offF_ + 3 * m_;
  }
  int numParams() const override { return offP_ + 6 * static_cast<int>(samples_.size()); }
  Eigen::VectorXd pack(const Model& m, const std::vector<Vec6>& poses) const {
    Eigen::VectorXd x(numParams());
    for (int c = 0; c < nc_; ++c) {
      const Camera& k = m.cameras[c];
      x.segment<4>(10 * c) << k.fx, k.fy, k.cx, k.cy;
      x.segment<6>(10 * c + 4) = k.extrinsics;
    }
    for (int j = 0; j < m_; ++j) x.segment<3>(offF_ + 3 * j) = m.features.col(j);
    for (std::size_t s = 0; s < samples_.size(); ++s) x.segment<6>(offP_ + 6 * s) = poses[s];
    return x;
  }
  void unpack(const Eigen::VectorXd& x, Model& m, std::vector<Vec6>& poses) const {
    for (int c = 0; c < nc_; ++c) {
      Camera& k = m.cameras[c];
      k.fx = x[10 * c];
      k.fy = x[10 * c + 1];
      k.cx = x[10 * c + 2];
      k.cy = x[10 * c + 3];
      if (c != g_.ref_camera) k.extrinsics = x.segment<6>(10 * c + 4);
    }
    for (int j = 0; j < m_; ++j) m.features.col(j) = x.segment<3>(offF_ + 3 * j);
    poses.resize(samples_.size());
    for (std::size_t s = 0; s < samples_.size(); ++s) poses[s] = x.segment<6>(offP_ + 6 * s);
  }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    std::vector<Iso3> cTw(nc_);
    std::vector<Mat3> cJl(nc_);
    std::vector<Camera> cams(nc_);
    for (int c = 0; c < nc_; ++c) {
      cams[c].fx = x[10 * c];
      cams[c].fy = x[10 * c + 1];
      cams[c].cx = x[10 * c + 2];
      cams[c].cy = x[10 * c + 3];
      const Vec6 e = c == g_.ref_camera ? Vec6(shape_.cameras[c].extrinsics) : Vec6(x.segment<6>(10 * c + 4));
      cTw[c] = poseToIso(e);
      cJl[c] = leftJacobianSO3(e.tail<3>());
    }
    double J[2 * 19];
    int idx[19];
    for (std::size_t s = 0; s < samples_.size(); ++s) {
      const int k = samples_[s];
      const Vec6 pz = x.segment<6>(offP_ + 6 * s);
      const Iso3 T = poseToIso(pz);
      const Mat3 Jl = leftJacobianSO3(pz.tail<3>());
      const auto& obs = d_.samples[k].obs;
      for (std::size_t o = 0; o < obs.size(); ++o) {
        if (!active_[off_[k] + o]) continue;
        const Observation& ob = obs[o];
        const Vec3 F = x.segment<3>(offF_ + 3 * ob.feature);
        const Vec3 RF = T.linear() * F;
        const Vec3 p = RF + T.translation();
        Vec2 uv;
        Mat23 G;
        Eigen::Matrix<double, 2, 4> Di;
        Vec3 X;
        if (!projectPoint(cams[ob.camera], cTw[ob.camera], p, uv, &G, &Di, &X)) {
          // behind the camera: a large constant cost (no gradient) keeps the optimiser away
          const double r[2] = {1e3, 1e3};
          acc.add(r, 2, J, idx, 0);
          continue;
        }
        const double r[2] = {uv.x() - ob.u, uv.y() - ob.v};
        Eigen::Map<Eigen::Matrix<double, 2, 19>> Jm(J);
        int c = ob.camera;
        Jm.block<2, 4>(0, 0) = Di;
        const Mat23 Gc = G * cTw[c].linear().transpose();
        Jm.block<2, 3>(0, 4) = Gc;
        Jm.block<2, 3>(0, 7) = -Gc * skew(X - cTw[c].translation()) * cJl[c];
        Jm.block<2, 3>(0, 10) = G * T.linear();
        Jm.block<2, 3>(0, 13) = G;
        Jm.block<2, 3>(0, 16) = -G * skew(RF) * Jl;
        for (int a = 0; a < 4; ++a) idx[a] = 10 * c + a;
        for (int a = 0; a < 6; ++a) idx[4 + a] = c == g_.ref_camera ? -1 : 10 * c + 4 + a;
        for (int a = 0; a < 3; ++a) idx[10 + a] = offF_ + 3 * ob.feature + a;
        for (int a = 0; a < 6; ++a) idx[13 + a] = offP_ + 6 * static_cast<int>(s) + a;
        acc.add(r, 2, J, idx, 19);
      }
    }
    Eigen::Matrix3Xd F(3, m_);
    for (int j = 0; j < m_; ++j) F.col(j) = x.segment<3>(offF_ + 3 * j);
    addScaleGauge(F, offF_, g_, acc, jbuf_, ibuf_);
  }

 private:
  const Dataset& d_;
  const std::vector<char>& active_;
  const std::vector<std::size_t>& off_;
  std::vector<int> samples_;
  Gauge g_;
  const Model& shape_;
  int nc_, m_, offF_, offP_;
  mutable std::vector<double> jbuf_;
  mutable std::vector<int> ibuf_;
};

// Stage B: kinematics (base, DH) and structure fitted to the stage-A feature positions.
class StageB : public ModelProblem {
 public:
  StageB(const Dataset& d, const std::vector<int>& samples, const std::vector<Eigen::Matrix3Xd>& targets,
         const Model& start, const ParamMap& map)
      : ModelProblem(start, map), d_(d), samples_(samples), targets_(targets) {}
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    Model m = modelAt(x);
    Workspace ws(m);
    const int n = m.dof();
    const int K = 6 + 4 * n + 3;
    Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, K);
    Eigen::Matrix<double, 3, 6> db;
    Eigen::Matrix<double, 3, Eigen::Dynamic> dd(3, 4 * n);
    std::vector<int> idx(K);
    for (std::size_t s = 0; s < samples_.size(); ++s) {
      forward(m, d_.samples[samples_[s]].q, ws);
      const Mat3 R = endEffector(ws).linear();
      for (int j = 0; j < m.numFeatures(); ++j) {
        const Vec3 p = ws.p_w.col(j);
        const Vec3 r = p - targets_[s].col(j);
        endEffectorPointJacobians(m, ws, p, db, dd);
        J.leftCols<6>() = db;
        J.middleCols(6, 4 * n) = dd;
        J.rightCols<3>() = R;
        for (int a = 0; a < 6 + 4 * n; ++a) idx[a] = map_.index[a];
        for (int a = 0; a < 3; ++a) idx[6 + 4 * n + a] = map_.index[m.offsetFeature(j) + a];
        acc.add(r.data(), 3, J.data(), idx.data(), K, 1.0, false);
      }
    }
  }

 private:
  const Dataset& d_;
  std::vector<int> samples_;
  const std::vector<Eigen::Matrix3Xd>& targets_;
};

StageSummary runStage(const std::string& name, const LsqProblem& p, Eigen::VectorXd& x, const LearnOptions& o,
                      double delta, std::size_t nobs, const Reporter& rep) {
  const auto t0 = Clock::now();
  MinimizeOptions mo;
  mo.max_iterations = o.max_iterations * 5;
  mo.huber_delta = delta;
  mo.progress = [&](int it, double c) { rep.progress(name, it, c); };
  StageSummary s;
  s.name = name;
  const MinimizeResult r1 = minimizeLbfgs(p, x, mo);
  s.cost_before = r1.cost_before;
  s.iterations = r1.iterations;
  double after = r1.cost_after;
  // the dense LM polish costs O(params^3) per iteration: stage A on hundreds of samples
  // (6 parameters each) is left to L-BFGS; it only starts stage B
  if (p.numParams() <= 800) {
    MinimizeOptions lm = mo;
    lm.max_iterations = 60;
    const MinimizeResult r2 = minimizeLm(p, x, lm);
    s.iterations += r2.iterations;
    after = r2.cost_after;
  }
  const double per = nobs ? 1.0 / nobs : 1.0;
  s.cost_before *= per;
  s.cost_after = after * per;
  s.seconds = secondsSince(t0);
  rep.line(s.brief());
  return s;
}

}  // namespace

const char* toString(LearnMethod m) {
  switch (m) {
    case LearnMethod::Dvs: return "dvs";
    case LearnMethod::NoFull: return "nofull";
    case LearnMethod::OnlyFull: return "onlyfull";
  }
  return "?";
}

bool parseLearnMethod(const std::string& s, LearnMethod* out) {
  for (LearnMethod m : {LearnMethod::Dvs, LearnMethod::NoFull, LearnMethod::OnlyFull})
    if (s == toString(m)) {
      *out = m;
      return true;
    }
  return false;
}

std::string LearnOptions::validate() const {
  if (!(huber_px > 0)) return "huber_px must be positive";
  if (!(outlier_px > 0)) return "outlier_px must be positive";
  if (focal_hint && !(*focal_hint > 0)) return "the focal length hint must be positive";
  if (max_iterations < 1) return "max_iterations must be at least 1";
  return "";
}

std::string StageSummary::brief() const {
  char buf[256];
  std::snprintf(buf, sizeof buf, "stage %-8s cost %.4g -> %.4g px^2/obs, %d iterations, %.2f s", name.c_str(),
                cost_before, cost_after, iterations, seconds);
  return buf;
}

int minimumSamples(const Dataset& d) {
  // enough samples for the factorisation and the kinematic fit: the joint axes need more
  // samples than joints, with margin for noise
  return std::max(10, d.dof + 4);
}

namespace {

// Refuses data that cannot determine a model; warns about what it cannot identify and takes
// the observations of unidentifiable features out of the fit.
void checkIdentifiable(Observations& ob, LearnSummary& sum) {
  const Dataset& d = ob.d;
  int usable = 0;
  for (const Sample& s : d.samples) usable += s.obs.size() >= 3;
  const int need = minimumSamples(d);
  if (usable < need)
    throw std::invalid_argument("too few samples to determine the model: " + std::to_string(usable) +
                                " samples with at least 3 detections, at least " + std::to_string(need) +
                                " are needed (50 recommended)");
  if (d.features < 4)
    throw std::invalid_argument("at least 4 features are needed, the dataset has " + std::to_string(d.features));
  for (int j = 0; j < d.features; ++j)
    if (ob.per_feature[j] < 2) {
      sum.warnings.push_back("feature " + std::to_string(j) + " is seen " + std::to_string(ob.per_feature[j]) +
                             " time(s): its position cannot be identified");
      for (std::size_t k = 0; k < d.samples.size(); ++k)
        for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
          if (d.samples[k].obs[a].feature == j) ob.active[ob.off[k] + a] = 0;
    }
  for (int i = 0; i < d.dof; ++i) {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const Sample& s : d.samples) {
      lo = std::min(lo, s.q[i]);
      hi = std::max(hi, s.q[i]);
    }
    if (hi - lo < 1e-3)
      sum.warnings.push_back("joint " + std::to_string(i) + " never moves: its axis cannot be identified "
                             "(predictions hold only at q" + std::to_string(i) + " = " + std::to_string(lo) + ")");
  }
  for (int c = 0; c < d.numCameras(); ++c)
    if (ob.per_camera[c] < 12)
      sum.warnings.push_back("camera " + std::to_string(c) + " (" + d.cameras[c].name + ") has only " +
                             std::to_string(ob.per_camera[c]) + " detections: it cannot be calibrated");
  // detections that do not move while the joints do come from no robot: nothing to learn
  for (int c = 0; c < d.numCameras(); ++c) {
    if (ob.per_camera[c] < 12) continue;
    std::vector<Eigen::Vector2d> first(d.features, Eigen::Vector2d::Constant(NAN));
    double spread = 0;
    for (const Sample& s : d.samples)
      for (const Observation& x : s.obs) {
        if (x.camera != c) continue;
        Eigen::Vector2d& f0 = first[x.feature];
        if (std::isnan(f0[0])) f0 = Eigen::Vector2d(x.u, x.v);
        spread = std::max(spread, (Eigen::Vector2d(x.u, x.v) - f0).norm());
      }
    if (spread < 1.0)
      throw std::invalid_argument("camera " + std::to_string(c) + " (" + d.cameras[c].name +
                                  "): no detection moves by 1 px or more across the samples while the joints move; "
                                  "the detections do not come from the robot (a frozen image or a fixed marker?)");
  }
}

// The initial model from camera c alone: factorisation, then candidates over both reflection
// branches x {the focal length the kinematics give, the hint, a grid over 0.6..4 image
// widths}; each is refined briefly on this camera's pixels and the cheapest wins. False (with
// the reason appended to *why) when camera c cannot start the model.
bool initialiseFromCamera(const Observations& ob, int c, const LearnOptions& o, double delta, Model& model, Gauge& g,
                          std::string& line, std::string& why) {
  const Dataset& d = ob.d;
  const int nc = d.numCameras();
  const double cx = 0.5 * d.cameras[c].width - 0.5, cy = 0.5 * d.cameras[c].height - 0.5;
  const double W = d.cameras[c].width;
  std::vector<double> grid;
  if (o.focal_hint) grid.push_back(*o.focal_hint);
  for (double s : {0.6, 1.0, 1.6, 2.5, 4.0}) grid.push_back(s * W);
  // starts: a structure with the views of camera c, and the focal lengths to try with it
  std::vector<std::pair<init::Factorization, std::vector<double>>> starts;
  std::string w;
  init::Factorization fz[2];
  if (init::factorizeCamera(d, c, fz, &w)) {
    for (int b = 0; b < 2; ++b) {
      std::vector<double> focals = grid;
      init::PoeFit free_fit;
      if (init::fitPoe(d, fz[b], cx, cy, free_fit, &w) && free_fit.focal > 0.2 * W && free_fit.focal < 10 * W)
        focals.push_back(free_fit.focal);
      starts.emplace_back(fz[b], focals);
    }
  } else {
    // features in one plane (a single tag): a perspective start per focal length
    std::string pw;
    for (double f0 : grid) {
      init::Factorization pf;
      double cost;
      if (init::planarStart(d, c, f0, pf, &cost, &pw)) starts.emplace_back(pf, std::vector<double>{f0});
    }
    if (starts.empty()) {
      why += "camera " + d.cameras[c].name + ": " + w + " (planar start: " + pw + "); ";
      return false;
    }
  }
  std::vector<char> mine(ob.off.back(), 0);
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
      mine[ob.off[k] + a] = ob.active[ob.off[k] + a] && d.samples[k].obs[a].camera == c;
  double best_cost = HUGE_VAL;
  for (std::size_t b = 0; b < starts.size(); ++b) {
    const init::Factorization& fzb = starts[b].first;
    const std::vector<double>& focals = starts[b].second;
    for (double f0 : focals) {
      init::PoeFit poe;
      if (!init::fitPoe(d, fzb, cx, cy, poe, &w, f0)) continue;
      Model cand = init::dhFromPoe(poe, fzb.F);
      for (int k = 0; k < nc; ++k) {
        Camera cam;
        cam.name = d.cameras[k].name;
        cam.width = d.cameras[k].width;
        cam.height = d.cameras[k].height;
        cam.fx = cam.fy = k == c ? f0 : (o.focal_hint ? *o.focal_hint : 1.2 * cam.width);
        cam.cx = 0.5 * cam.width - 0.5;
        cam.cy = 0.5 * cam.height - 0.5;
        cand.cameras.push_back(cam);
      }
      Gauge gc;
      gc.ref_camera = c;
      gc.feature_ms = featureMs(cand.features);
      gc.weight = 10.0 * std::sqrt(static_cast<double>(ob.off.back()));
      ParamMap pm = ParamMap::make(cand, gc, true, true, false);
      for (int a = 0; a < 4; ++a) pm.index[cand.offsetCamera(c) + a] = pm.free++;
      StageC quick(d, mine, ob.off, cand, pm, gc, true);
      Eigen::VectorXd x = pm.gather(cand.toParams());
      MinimizeOptions mo;
      mo.huber_delta = 3.0 * delta;
      mo.max_iterations = 12;
      const MinimizeResult r = minimizeLm(quick, x, mo);
      if (!(r.cost_after < best_cost)) continue;
      best_cost = r.cost_after;
      model = quick.modelAt(x);
      g = gc;
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "init: camera %s: %zu samples placed (start error %.3f px); start f = %.1f px, start %zu "
                    "-> cost %.4g px^2/obs, f = %.1f px",
                    d.cameras[c].name.c_str(), fzb.samples.size(), fzb.residual_px, f0, b,
                    r.cost_after / std::max<std::size_t>(1, std::count(mine.begin(), mine.end(), 1)),
                    model.cameras[c].fx);
      line = buf;
    }
  }
  if (!std::isfinite(best_cost)) {
    why += "camera " + d.cameras[c].name + ": " + w + "; ";
    return false;
  }
  return true;
}

// Every camera but the reference: DLT resection on the features the model predicts, then
// that camera alone refined against the model.
void placeOtherCameras(const Observations& ob, const Gauge& g, double delta, Model& model, LearnSummary& sum) {
  const Dataset& d = ob.d;
  for (int c = 0; c < d.numCameras(); ++c) {
    if (c == g.ref_camera) continue;
    if (!resectFromModel(ob, c, model))
      sum.warnings.push_back("camera " + d.cameras[c].name + " could not be placed from its detections");
    ParamMap pm;
    pm.index.assign(model.numParams(), -1);
    for (int a = 0; a < 10; ++a) pm.index[model.offsetCamera(c) + a] = pm.free++;
    StageC cam_only(d, ob.active, ob.off, model, pm, g, false);
    Eigen::VectorXd x = pm.gather(model.toParams());
    MinimizeOptions mo;
    mo.huber_delta = 5.0 * delta;
    mo.max_iterations = 50;
    minimizeLm(cam_only, x, mo);
    model = cam_only.modelAt(x);
  }
}

}  // namespace

Model learn(const Dataset& d, const LearnOptions& o, LearnSummary* summary) {
  const auto t0 = Clock::now();
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument(e);
  LearnSummary sum;
  Reporter rep(o);
  Observations ob(d);
  checkIdentifiable(ob, sum);
  // ---- initialisation from the camera with most detections that can start the model
  std::vector<int> order(d.numCameras());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return ob.per_camera[a] > ob.per_camera[b]; });
  Gauge g;
  Model model;
  std::string why, line;
  double delta = o.huber_px;
  bool ok = false;
  for (int c : order) {
    if (ob.per_camera[c] < 12) break;
    if ((ok = initialiseFromCamera(ob, c, o, delta, model, g, line, why))) break;
  }
  if (!ok) throw std::invalid_argument("could not initialise the model from the data: " + why);
  rep.line(line);
  placeOtherCameras(ob, g, delta, model, sum);
  const std::size_t nobs = ob.numActive();
  if (o.method != LearnMethod::OnlyFull) {
    // ---- stage A: cameras, structure, a pose per sample (samples with >= 3 detections)
    std::vector<int> samples;
    std::vector<Vec6> poses;
    Workspace ws(model);
    for (std::size_t k = 0; k < d.samples.size(); ++k) {
      int cnt = 0;
      for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) cnt += ob.active[ob.off[k] + a];
      if (cnt < 3) continue;
      samples.push_back(static_cast<int>(k));
      forward(model, d.samples[k].q, ws);
      poses.push_back(isoToPose(endEffector(ws)));
    }
    StageA A(d, ob.active, ob.off, samples, g, model);
    Eigen::VectorXd xa = A.pack(model, poses);
    sum.stages.push_back(runStage("A", A, xa, o, delta, nobs, rep));
    A.unpack(xa, model, poses);
    // ---- stage B: kinematics to the stage-A poses (targets: the features they place)
    std::vector<Eigen::Matrix3Xd> targets(samples.size());
    for (std::size_t s = 0; s < samples.size(); ++s) targets[s] = poseToIso(poses[s]) * model.features;
    const ParamMap pb = ParamMap::make(model, g, true, true, false);
    StageB B(d, samples, targets, model, pb);
    Eigen::VectorXd xb = pb.gather(model.toParams());
    sum.stages.push_back(runStage("B", B, xb, o, 1e9, samples.size() * d.features, rep));
    model = B.modelAt(xb);
  }
  if (o.method != LearnMethod::NoFull) {
    // ---- stage C: everything, joints -> pixels; then set outliers aside and refit
    const ParamMap pc = ParamMap::make(model, g, true, true, true);
    {
      StageC C(d, ob.active, ob.off, model, pc, g, true);
      Eigen::VectorXd xc = pc.gather(model.toParams());
      sum.stages.push_back(runStage("C", C, xc, o, delta, nobs, rep));
      model = C.modelAt(xc);
    }
    for (int round = 0; round < 2; ++round) {
      double thr, sigma;
      const std::size_t changed = rejectOutliers(ob, model, o, &thr, &sigma);
      delta = std::max(0.3, 3.0 * sigma);
      if (changed == 0 && round > 0) break;
      StageC C(d, ob.active, ob.off, model, pc, g, true);
      Eigen::VectorXd xc = pc.gather(model.toParams());
      MinimizeOptions mo;
      mo.huber_delta = delta;
      mo.max_iterations = 40;
      const auto t1 = Clock::now();
      const MinimizeResult r = minimizeLm(C, xc, mo);
      model = C.modelAt(xc);
      char buf[200];
      std::snprintf(buf, sizeof buf, "refit    %zu observations beyond %.2f px set aside, cost %.4g -> %.4g, %.2f s",
                    ob.active.size() - ob.numActive(), thr, r.cost_before / std::max<std::size_t>(1, nobs),
                    r.cost_after / std::max<std::size_t>(1, nobs), secondsSince(t1));
      rep.line(buf);
    }
  }
  summarizeTraining(ob, model, sum);
  // a model that cannot even explain its own training detections is not a model: refuse it
  if (sum.train_mean_px > 5.0)
    throw std::invalid_argument("the data did not determine the model: the best fit found explains its own training "
                                "detections only to " + std::to_string(sum.train_mean_px) +
                                " px (mean); collect more samples, or features seen together from more directions");
  sum.seconds = secondsSince(t0);
  for (const std::string& w : sum.warnings) rep.line("warning: " + w);
  if (summary) *summary = sum;
  return model;
}

}  // namespace dvs
