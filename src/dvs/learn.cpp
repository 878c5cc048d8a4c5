#include "dvs/learn.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "dvs/chain.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/fit.hpp"
#include "dvs/init.hpp"
#include "dvs/lsq.hpp"
#include "dvs/learn_stages.hpp"
#include "util.hpp"

namespace dvs {
using namespace detail;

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

const char* toString(LearnOptions::Lens l) {
  switch (l) {
    case LearnOptions::Lens::Off: return "off";
    case LearnOptions::Lens::Auto: return "auto";
    case LearnOptions::Lens::On: return "on";
  }
  return "?";
}

bool parseLens(const std::string& s, LearnOptions::Lens* out) {
  for (LearnOptions::Lens l : {LearnOptions::Lens::Off, LearnOptions::Lens::Auto, LearnOptions::Lens::On})
    if (s == toString(l)) {
      *out = l;
      return true;
    }
  return false;
}

std::string LearnOptions::validate() const {
  if (!(huber_px > 0)) return "huber_px must be positive";
  if (!(outlier_px > 0)) return "outlier_px must be positive";
  if (focal_hint && !(*focal_hint > 0)) return "the focal length hint must be positive";
  if (max_iterations < 1) return "max_iterations must be at least 1";
  if (max_starts < 1) return "max_starts must be at least 1";
  if (!(axis_tolerance_rad >= 0) || !std::isfinite(axis_tolerance_rad))
    return "axis_tolerance_rad must be 0 (off) or positive";
  if (axis_tolerance_rad > 0 && !(axis_tolerance_length > 0 && std::isfinite(axis_tolerance_length)))
    return "axis_tolerance_length must be positive";
  for (double v : {camera_aspect_tolerance, camera_principal_tolerance, lens_tangential_tolerance})
    if (!(v >= 0) || !std::isfinite(v))
      return "camera_aspect_tolerance, camera_principal_tolerance and lens_tangential_tolerance must be 0 (off) or "
             "positive";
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
  // samples with at least 3 detections, and of those the distinct views: the frames of an arm
  // held still repeat one view, and tell the joints' axes nothing more
  const std::vector<int> view = sampleViews(d);
  std::vector<char> counted(d.samples.size(), 0);
  int usable = 0, views = 0;
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    if (d.samples[k].obs.size() < 3) continue;
    ++usable;
    views += !counted[view[k]];
    counted[view[k]] = 1;
  }
  const int need = minimumSamples(d);
  if (usable < need)
    throw std::invalid_argument("too few samples to determine the model: " + std::to_string(usable) +
                                " samples with at least 3 detections, at least " + std::to_string(need) +
                                " are needed (50 recommended)");
  if (views < need)
    throw std::invalid_argument(
        "too few distinct arm configurations to determine the model: the " + std::to_string(usable) +
        " samples with at least 3 detections hold " + std::to_string(views) +
        " (the others repeat one of them, joints within 1 mrad: an arm held still), at least " +
        std::to_string(need) + " are needed (50 recommended); move the arm between samples");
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

// The focal length a camera not yet placed starts from: the hint, else 1.2 image widths.
double defaultFocal(const CameraInfo& ci, const LearnOptions& o) { return o.focal_hint ? *o.focal_hint : 1.2 * ci.width; }

// A start of the full fit: a model from one camera's views, its gauge, what it came from.
/// A focal length a real lens has, 0.3-10 image widths (a field of view of 5.7-118 degrees): the
/// fallback starts' test of a candidate after its short refinement.
bool realLens(const Camera& k) { return k.fx > 0.3 * k.width && k.fx < 10.0 * k.width; }

struct Start {
  Model model;
  Gauge g;
  std::string line;
  double cost = HUGE_VAL;  // after the brief refinement on the camera's pixels
  bool pixel_weighted_b = false;  // stage B weighs each view's target errors as its pixels tell them
  // a whole model (learnFrom): stage A reads the noise, stage C starts from it (no stage B)
  bool whole = false;
  // the cameras' focal lengths held at the start's through the short refinement and stage A
  // (StageA::holdFocalLengths); stages B and C free them
  bool hold_focal = false;
};

// The initial models from camera c alone: factorisation, then candidates over both reflection
// branches (or, for features in one plane, the planar starts) x {the focal length the
// kinematics give, the hint, a grid over 0.6..4 image widths}; each is refined briefly on this
// camera's pixels. Appends the cheapest candidate of each branch to `out`, cheapest first, and
// the branches' other candidates with a real lens's focal length (realLens) to `others` (when
// given). `planar`: the planar starts even when the factorisation succeeds; `*planar_used`
// (when given) says whether they were made. `hold_focal`: each candidate keeps its focal length
// through the short refinement (Start::hold_focal). False (with the reason appended to *why)
// when camera c cannot start the model.
bool initialiseFromCamera(const Observations& ob, int c, const LearnOptions& o, double delta, std::vector<Start>& out,
                          std::string& why, std::vector<Start>* others = nullptr, bool planar = false,
                          bool* planar_used = nullptr, bool hold_focal = false) {
  const Dataset& d = ob.d;
  const int nc = d.numCameras();
  const Vec2 centre = imageCentre(d.cameras[c].width, d.cameras[c].height);
  const double cx = centre.x(), cy = centre.y();
  const double W = d.cameras[c].width;
  std::vector<double> grid;
  if (o.focal_hint) grid.push_back(*o.focal_hint);
  for (double s : {0.6, 1.0, 1.6, 2.5, 4.0}) grid.push_back(s * W);
  // starts: a structure with the views of camera c, and the focal lengths to try with it
  std::vector<std::pair<init::Factorization, std::vector<double>>> starts;
  std::string w;
  init::Factorization fz[2];
  const bool factorised = !planar && init::factorizeCamera(d, c, fz, &w);
  if (planar_used) *planar_used = !factorised;
  if (factorised) {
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
  // The starts are told apart on at most kStartSamples of the solved samples (spread over the
  // dataset): a start needs no more, and stages A-C then fit every sample.
  constexpr std::size_t kStartSamples = 60;
  std::vector<std::size_t> placed;  // samples each start's factorisation solved
  for (auto& st : starts) {
    init::Factorization& f = st.first;
    const std::size_t n = f.samples.size();
    placed.push_back(n);
    if (n <= kStartSamples) continue;
    init::Factorization sub = f;
    sub.samples.clear(), sub.R.clear(), sub.s.clear(), sub.b.clear();
    for (std::size_t i = 0; i < kStartSamples; ++i) {
      const std::size_t k = i * n / kStartSamples;
      sub.samples.push_back(f.samples[k]);
      sub.R.push_back(f.R[k]);
      sub.s.push_back(f.s[k]);
      sub.b.push_back(f.b[k]);
    }
    f = sub;
  }
  std::vector<char> in_start(d.samples.size(), 0);
  for (const auto& st : starts)
    for (int k : st.first.samples) in_start[static_cast<std::size_t>(k)] = 1;
  std::vector<char> mine(ob.off.back(), 0);
  for (std::size_t k = 0; k < d.samples.size(); ++k)
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
      mine[ob.off[k] + a] = in_start[k] && ob.active[ob.off[k] + a] && d.samples[k].obs[a].camera == c;
  std::vector<Start> mine_best;
  for (std::size_t b = 0; b < starts.size(); ++b) {
    const init::Factorization& fzb = starts[b].first;
    const std::vector<double>& focals = starts[b].second;
    Start best;
    std::vector<Start> rest;  // the branch's other candidates (for `others`)
    init::PoeFit axes;  // the same for every focal length
    if (!init::fitPoeRotations(d, fzb, axes, &w)) continue;
    for (double f0 : focals) {
      init::PoeFit poe = axes;
      if (!init::fitPoeTranslations(d, fzb, cx, cy, poe, &w, f0)) continue;
      Model cand = init::dhFromPoe(poe, fzb.F);
      for (int k = 0; k < nc; ++k)
        cand.cameras.push_back(guessCamera(d.cameras[k], k == c ? f0 : defaultFocal(d.cameras[k], o)));
      const Gauge gc = startGauge(cand, c, ob.off.back());
      ParamMap pm = ParamMap::make(cand, gc, true, true, false);
      for (int a = hold_focal ? 2 : 0; a < 4; ++a) pm.index[cand.offsetCamera(c) + a] = pm.free++;
      StageC quick(d, mine, ob.off, cand, pm, gc, true);
      Eigen::VectorXd x = pm.gather(cand.toParams());
      MinimizeOptions mo;
      mo.huber_delta = 3.0 * delta;
      mo.max_iterations = 12;
      const MinimizeResult r = minimizeLm(quick, x, mo);
      if (!std::isfinite(r.cost_after)) continue;
      Start cur;
      cur.hold_focal = hold_focal;
      cur.cost = r.cost_after;
      cur.model = quick.modelAt(x);
      cur.g = gc;
      const Model& model = cur.model;
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "init: camera %s: %zu samples placed (start error %.3f px), %zu to choose the start; start f "
                    "= %.1f px, start %zu -> cost %.4g px^2/obs, f = %.1f px",
                    d.cameras[c].name.c_str(), placed[b], fzb.residual_px, fzb.samples.size(), f0, b,
                    r.cost_after / std::max<std::size_t>(1, std::count(mine.begin(), mine.end(), 1)),
                    model.cameras[c].fx);
      cur.line = buf;
      if (cur.cost < best.cost) std::swap(cur, best);
      if (std::isfinite(cur.cost)) rest.push_back(std::move(cur));
    }
    if (std::isfinite(best.cost)) mine_best.push_back(best);
    if (others)
      for (Start& r : rest)
        if (realLens(r.model.cameras[c])) others->push_back(std::move(r));
  }
  if (others)
    std::stable_sort(others->begin(), others->end(), [](const Start& a, const Start& b) { return a.cost < b.cost; });
  if (mine_best.empty()) {
    why += "camera " + d.cameras[c].name + ": " + w + "; ";
    return false;
  }
  std::stable_sort(mine_best.begin(), mine_best.end(), [](const Start& a, const Start& b) { return a.cost < b.cost; });
  out.insert(out.end(), mine_best.begin(), mine_best.end());
  return true;
}

// Every camera but the reference: DLT resection on the features the model predicts, then
// that camera alone refined against the model. A camera resection cannot place keeps its guess
// for the fit to place; a fit that explains its detections poorly fails (judge), so it is a
// line of the start, not a warning about the model (one tag, xArm 6, 0.3 px, seed 7: warned
// so, and learned to 1.05x).
void placeOtherCameras(const Observations& ob, const Gauge& g, double delta, Model& model, const Reporter& rep) {
  const Dataset& d = ob.d;
  for (int c = 0; c < d.numCameras(); ++c) {
    if (c == g.ref_camera) continue;
    if (!resectFromModel(ob, c, model))
      rep.line("init: camera " + d.cameras[c].name +
               " could not be placed from its detections by resection: its guess starts the fit");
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

namespace {

// One full fit from one start, and how well it explains the training data.
struct Attempt {
  Model model;
  Observations ob;
  std::vector<StageSummary> stages;
  std::vector<std::string> warnings;
  double noise_px = 0;            // per-axis sigma estimated from the stage-A residuals (0: no stage A)
  double train_mean_px = 0;       // mean error of the observations kept
  std::vector<double> camera_mean_px;  // the same per camera (NaN: none kept)
  std::vector<std::size_t> camera_kept;  // observations kept per camera
  double score = HUGE_VAL;        // mean of min(error, 10 px) over every observation: lower is better
  std::size_t clean_rejected = 0; // set aside, yet explained by stage A
  std::string verdict;            // empty: fits as well as the noise allows; else what is wrong (judge())
  bool invalid_model = false;     // the verdict is that the model is not one (a focal length <= 0)
  /// passed, but not as a fit at the noise level would (judge()): the next starts are tried too,
  /// and the best of them kept; never a reason to refuse
  std::string doubt;
  std::vector<double> errA;       // stage-A error per observation (empty: no stage A)
  std::vector<int> countA;        // active observations per sample in stage A
  // the last stage C's problem (when stage C ran): what the forecast of the held-out error reads
  bool fitted_c = false;
  Gauge g;
  ChainProblem::Free free;
  double delta = 0;
  explicit Attempt(const Observations& o) : ob(o) {}
  // train_mean_px, camera_mean_px, camera_kept and score of `model` (a detection behind its
  // camera counts 1000 px)
  void measureTraining() {
    const std::vector<double> err = ob.errors(model);
    const int nc = ob.d.numCameras();
    std::vector<double> sum(nc, 0.0);
    camera_kept.assign(nc, 0);
    double se = 0, sc = 0;
    std::size_t cnt = 0, all = 0;
    for (std::size_t k = 0; k < ob.d.samples.size(); ++k)
      for (std::size_t a = 0; a < ob.d.samples[k].obs.size(); ++a) {
        const std::size_t i = ob.off[k] + a;
        const double e = std::isfinite(err[i]) ? err[i] : 1e3;
        sc += std::min(e, 10.0);
        ++all;
        if (!ob.active[i]) continue;
        se += e;
        ++cnt;
        const int c = ob.d.samples[k].obs[a].camera;
        sum[c] += e;
        ++camera_kept[c];
      }
    train_mean_px = cnt ? se / cnt : 0;
    score = all ? sc / all : HUGE_VAL;
    camera_mean_px.assign(nc, std::numeric_limits<double>::quiet_NaN());
    for (int c = 0; c < nc; ++c)
      if (camera_kept[c]) camera_mean_px[c] = sum[c] / camera_kept[c];
  }
};

// A forecast above this is warned about (20 samples of most cases are forecast 1.07-1.21x).
constexpr double kPoorForecast = 1.2;
// One camera's own forecast above this is warned about. A camera's forecast rests on its own
// samples, and a few of them spread it: a UR5's second camera sees the marker cube in 12-18 of
// 50 samples (seeds 1-4), forecast 1.09-1.20x and measured 1.10-1.20x on 100 new samples, which
// is that camera's usual lot, not a poor one; one tag seen by a camera in 6 of 50 samples is
// forecast 1.35x, measured 1.30x.
constexpr double kPoorCameraForecast = 1.25;

// What the training data say about new samples: the forecast of the error a stage-C fit makes
// on samples it has not seen, over the detection noise's own (a ratio to the noise floor).
//
// Each sample's detections are predicted by the fit to the other samples (leave one sample
// out), to first order at the optimum; the frames of one view (an arm held still, joints within
// 1 mrad) are left out together, or each would be predicted by its copies. With N the
// Gauss-Newton matrix of the fit and J_s the rows of sample s, H = J_s N^+ J_s^T is the
// sample's block of the hat matrix, and the prediction without the sample errs with covariance
// sigma^2 H (I - H)^-1 (the Woodbury identity). A detection with noise sigma per axis, predicted with an error of covariance
// V = v sigma^2 I, is off by sqrt(1 + v) times the noise's mean radius; v is tr V / 2 sigma^2,
// so the ratio needs no sigma. Detections the other samples cannot predict (a direction of
// the model only their sample sees: H's eigenvalue ~1) are counted apart.
//
// The excess over the floor shrinks with the sample count n as A / (n - c): c is what the
// model's parameters take before the data say anything (about 9 samples for an xArm 6 with 12
// features and 2 cameras, whose forecasts from 12, 15, 20, 30 and 60 samples that law fits to
// 4%; about 12 for one tag and one camera, whose measured ratios from 33 to 100 samples it
// fits). A and c come from two leave-one-out means, over every sample and over two thirds of
// them: the forecast is for n samples (a leave-one-out mean is one for n - 1), and the samples
// that would bring it to 1.05 follow.
class HeldOutForecast {
 public:
  HeldOutForecast(const Observations& ob, const Model& m, const Gauge& g, const ChainProblem::Free& free,
                  double delta) {
    const Dataset& d = ob.d;
    ChainProblem C(d, ob.active, ob.off, m, free, g, true);
    p_ = C.numParams();
    // the pixel rows (the robust blocks: one per active detection, in sample order), dense,
    // each times the square root of its Huber weight (as N holds it)
    rows_.reserve(ob.numActive());
    Accumulator acc(p_, delta, true);
    acc.on_block = [&](const double* r, int dim, const double* J, const int* idx, int k, bool robust) {
      if (!robust || dim != 2) return;
      double unused = 0;
      const double w = std::sqrt(huber(r[0] * r[0] + r[1] * r[1], delta, unused));
      Eigen::Matrix<double, 2, Eigen::Dynamic> row = Eigen::Matrix<double, 2, Eigen::Dynamic>::Zero(2, p_);
      for (int a = 0; a < k; ++a)
        if (idx[a] >= 0) row.col(idx[a]) += w * Eigen::Map<const Eigen::Vector2d>(J + 2 * a);
      rows_.push_back(std::move(row));  // k == 0: behind its camera, no information
    };
    C.evaluate(C.start(), acc);
    acc.finish();
    N_ = acc.normal;
    ok_ = rows_.size() == ob.numActive();  // else not the layout expected: no forecast
    if (!ok_) return;
    // the rows by view: a view's samples are left out together
    samples_ = d.samples.size();
    const std::vector<int> view = sampleViews(d);
    std::vector<std::size_t> row_of(samples_ + 1, 0);  // the first row of each sample
    for (std::size_t k = 0; k < samples_; ++k)
      row_of[k + 1] = row_of[k] + std::count(ob.active.begin() + ob.off[k],
                                             ob.active.begin() + ob.off[k] + d.samples[k].obs.size(), char(1));
    std::vector<std::vector<int>> members(samples_);
    for (std::size_t k = 0; k < samples_; ++k) members[view[k]].push_back(static_cast<int>(k));
    std::vector<Eigen::Matrix<double, 2, Eigen::Dynamic>> by_view;
    by_view.reserve(rows_.size());
    cameras_ = d.numCameras();
    first_.assign(1, 0);
    for (std::size_t v = 0; v < samples_; ++v) {
      if (members[v].empty()) continue;
      cnt_.push_back(0);
      seen_.resize(seen_.size() + cameras_, 0);
      for (int k : members[v]) {
        std::size_t row = row_of[k];
        for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
          if (ob.active[ob.off[k] + a]) {
            ++cnt_.back();
            cam_.push_back(d.samples[k].obs[a].camera);
            seen_[seen_.size() - cameras_ + d.samples[k].obs[a].camera] = 1;
            by_view.push_back(std::move(rows_[row++]));
          }
      }
      first_.push_back(first_.back() + cnt_.back());
    }
    rows_ = std::move(by_view);
  }

  struct Result {
    double ratio = std::numeric_limits<double>::quiet_NaN();  // the forecast for the samples' count
    // per camera, the same forecast for its detections (NaN: none): a camera the training data
    // determine poorly stands out here, where the overall mean can hide it
    std::vector<double> camera_ratio;
    std::vector<int> camera_seen_for_105;  // per camera, samples it detects in that would give 1.05x (0: not known)
    int samples_for_105 = 0;
    std::size_t unpredictable = 0;
    int views = 0;  // distinct views among the samples (fewer than the samples: an arm held still)
  };

  Result run() const {
    Result res;
    res.views = static_cast<int>(cnt_.size());
    const std::size_t S = cnt_.size();
    std::vector<char> all(S, 1), part(S, 1);
    int n = 0, m = 0;
    for (std::size_t k = 0; k < S; ++k) {
      part[k] = k % 3 != 2;
      n += cnt_[k] > 0;
      m += cnt_[k] > 0 && part[k];
    }
    if (!ok_ || n < 3) return res;
    const LeaveOneOut full = leaveOneOut(all);
    res.unpredictable = full.unpredictable;
    if (!(full.excess >= 0)) return res;
    const LeaveOneOut sub = m >= 3 ? leaveOneOut(part) : LeaveOneOut{};
    const Law law = Law::through(full.excess, n, sub.excess, m);
    res.ratio = 1 + law.excessAt(n);
    // views with detections, counted as the dataset's samples (some of which see nothing, some
    // of which repeat a view)
    const double per = static_cast<double>(samples_) / n;
    res.samples_for_105 =
        law.excessAt(n) > 0.05 ? static_cast<int>(std::ceil(per * law.samplesFor105())) : static_cast<int>(samples_);
    // each camera by the same law, over the samples in which it detects something: a camera
    // that sees the marker in few of them gains much from each, which its leave-one-out mean
    // (over one sample fewer of its own) overstates
    if (full.camera_excess.size() != static_cast<std::size_t>(cameras_)) return res;
    for (int cam = 0; cam < cameras_; ++cam) {
      int nc = 0, mc = 0;
      for (std::size_t k = 0; k < S; ++k)
        if (seen_[k * cameras_ + cam]) {
          ++nc;
          mc += part[k];
        }
      const double e1 = full.camera_excess[cam];
      if (!(e1 >= 0) || nc < 2) {  // no detections (NaN), or too few samples for the law
        res.camera_ratio.push_back(1 + e1);
        res.camera_seen_for_105.push_back(0);
        continue;
      }
      const double e2 = sub.camera_excess.size() == full.camera_excess.size() ? sub.camera_excess[cam] : std::nan("");
      const Law cl = Law::through(e1, nc, mc >= 3 ? e2 : std::nan(""), mc);
      res.camera_ratio.push_back(1 + cl.excessAt(nc));
      res.camera_seen_for_105.push_back(cl.excessAt(nc) > 0.05 ? static_cast<int>(std::ceil(cl.samplesFor105())) : nc);
    }
    return res;
  }

 private:
  // The excess over the floor as A / (n - c), through two leave-one-out means: e1 over n
  // samples (a mean for n - 1 of them) and e2 over m of them (c = 0 when e2 says nothing more).
  struct Law {
    double A = 0, c = 0;
    static Law through(double e1, int n, double e2, int m) {
      Law l;
      if (e1 > 0 && e2 > e1) l.c = std::clamp(((m - 1) * e2 - (n - 1) * e1) / (e2 - e1), 0.0, m - 2.0);
      l.A = e1 * (n - 1 - l.c);
      return l;
    }
    double excessAt(int n) const { return A / (n - c); }
    // the samples (counted as n is) at which the excess is 0.05
    double samplesFor105() const { return c + A / 0.05; }
  };

  struct LeaveOneOut {
    double excess = std::numeric_limits<double>::quiet_NaN();  // mean sqrt(1 + v) - 1
    std::vector<double> camera_excess;                         // the same per camera
    std::size_t unpredictable = 0;
  };

  // The leave-one-out mean over the samples with in[k], each predicted by the fit to the others
  // of them. With very many detections per sample every stride-th sample is predicted (the
  // mean is as unbiased over a subset), to keep the work near 1e8 flops.
  LeaveOneOut leaveOneOut(const std::vector<char>& in) const {
    LeaveOneOut out;
    const std::size_t S = cnt_.size();
    Eigen::MatrixXd N = N_;
    double work = 0;
    for (std::size_t k = 0; k < S; ++k) {
      const int r = 2 * cnt_[k];
      if (!in[k]) {
        for (int i = 0; i < cnt_[k]; ++i) N.noalias() -= rows_[first_[k] + i].transpose() * rows_[first_[k] + i];
        continue;
      }
      work += double(r) * r * (r + p_);
    }
    // N^+ over the directions the fit determines (the scale gauge is in N through its own
    // term), on N scaled to a unit diagonal: pixels per focal length and per metre differ by
    // orders of magnitude that are no weakness of the fit. The gauge's null directions sit
    // near 1e-19 of the largest eigenvalue, the weakest real ones near 1e-9.
    Eigen::VectorXd D(p_);
    for (int i = 0; i < p_; ++i) D[i] = N(i, i) > 0 ? 1.0 / std::sqrt(N(i, i)) : 0.0;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(D.asDiagonal() * N * D.asDiagonal());
    if (es.info() != Eigen::Success) return out;
    const Eigen::VectorXd& ev = es.eigenvalues();
    const double floor = 1e-12 * std::max(ev.maxCoeff(), 1e-300);
    Eigen::VectorXd inv(p_);
    for (int i = 0; i < p_; ++i) inv[i] = ev[i] > floor ? 1.0 / ev[i] : 0.0;
    const Eigen::MatrixXd Ninv =
        D.asDiagonal() * es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose() * D.asDiagonal();
    const std::size_t stride = static_cast<std::size_t>(std::max(1.0, std::ceil(work / 1e8)));
    double sum = 0;
    std::size_t counted = 0, taken = 0;
    std::vector<double> csum(cameras_, 0.0);
    std::vector<std::size_t> ccount(cameras_, 0);
    for (std::size_t k = 0; k < S; ++k) {
      const int r = 2 * cnt_[k];
      if (!in[k] || r == 0 || taken++ % stride != 0) continue;
      Eigen::MatrixXd Js(r, p_);
      for (int i = 0; i < cnt_[k]; ++i) Js.middleRows(2 * i, 2) = rows_[first_[k] + i];
      const Eigen::MatrixXd H = Js * Ninv * Js.transpose();
      const Eigen::VectorXd v = excessOf(H);
      for (int i = 0; i < cnt_[k]; ++i) {
        if (!(v[i] < 1e4)) {  // beyond 100x the noise: not predicted
          ++out.unpredictable;
          continue;
        }
        const double e = std::sqrt(1 + std::max(v[i], 0.0));
        sum += e;
        ++counted;
        csum[cam_[first_[k] + i]] += e;
        ++ccount[cam_[first_[k] + i]];
      }
    }
    if (counted) out.excess = sum / counted - 1;
    for (int c = 0; c < cameras_; ++c)
      out.camera_excess.push_back(ccount[c] ? csum[c] / ccount[c] - 1 : std::numeric_limits<double>::quiet_NaN());
    return out;
  }

  // v of each detection of a sample: half the trace of its 2x2 block of V = H (I - H)^-1, by
  // LDLT for a large block, by H's eigenvalues for a small one (or a singular I - H, whose
  // directions of eigenvalue 1 no other sample sees: +inf).
  static Eigen::VectorXd excessOf(const Eigen::MatrixXd& H) {
    const int r = static_cast<int>(H.rows());
    Eigen::VectorXd v(r / 2);
    if (r > 96) {
      const Eigen::LDLT<Eigen::MatrixXd> L(Eigen::MatrixXd::Identity(r, r) - H);
      if (L.info() == Eigen::Success && L.vectorD().minCoeff() > 1e-6) {
        const Eigen::MatrixXd V = L.solve(H);
        for (int i = 0; i < r / 2; ++i) v[i] = 0.5 * (V(2 * i, 2 * i) + V(2 * i + 1, 2 * i + 1));
        return v;
      }
    }
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> hs(H);
    if (hs.info() != Eigen::Success) return Eigen::VectorXd::Constant(r / 2, HUGE_VAL);
    const Eigen::MatrixXd& U = hs.eigenvectors();
    const Eigen::VectorXd& h = hs.eigenvalues();
    for (int i = 0; i < r / 2; ++i) {
      double vi = 0;
      for (int e = 0; e < r; ++e) {
        const double load = U(2 * i, e) * U(2 * i, e) + U(2 * i + 1, e) * U(2 * i + 1, e);
        if (load < 1e-12) continue;
        if (h[e] > 1 - 1e-6) {
          vi = HUGE_VAL;
          break;
        }
        vi += load * std::max(h[e], 0.0) / (1 - h[e]);
      }
      v[i] = 0.5 * vi;
    }
    return v;
  }

  int p_ = 0, cameras_ = 0;
  bool ok_ = false;
  std::size_t samples_ = 0;  // the dataset's
  // Below, k counts views (the samples of one view, sampleViews, are one unit: each is a
  // random sample's, except where an arm held still repeats it), in the order of their first
  // samples; the rows of view k are rows_[first_[k]], ..., rows_[first_[k] + cnt_[k] - 1].
  std::vector<int> cam_;    // the camera of each row pair
  std::vector<char> seen_;  // view k has an active detection of camera c: [k * cameras_ + c]
  std::vector<Eigen::Matrix<double, 2, Eigen::Dynamic>> rows_;
  Eigen::MatrixXd N_;
  std::vector<std::size_t> first_;
  std::vector<int> cnt_;
};

// The rigid transform T that best maps the columns of `from` onto those of `to` (to ~ T from).
Iso3 rigidFit(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to) {
  const Vec3 cf = from.rowwise().mean(), ct = to.rowwise().mean();
  const Mat3 M = (to.colwise() - ct) * (from.colwise() - cf).transpose();
  Eigen::JacobiSVD<Mat3> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() > 0 ? 1 : -1;
  Iso3 T = Iso3::Identity();
  T.linear() = svd.matrixU() * D * svd.matrixV().transpose();
  T.translation() = ct - T.linear() * cf;
  return T;
}

// Per-observation pixel error of stage A (free poses), NaN where it does not apply.
std::vector<double> stageAErrors(const Observations& ob, const Model& m, const std::vector<int>& samples,
                                 const std::vector<Vec6>& poses) {
  const Dataset& d = ob.d;
  std::vector<double> e(ob.off.back(), std::numeric_limits<double>::quiet_NaN());
  std::vector<Iso3> cTw(m.numCameras());
  for (int c = 0; c < m.numCameras(); ++c) cTw[c] = poseToIso(m.cameras[c].extrinsics);
  for (std::size_t s = 0; s < samples.size(); ++s) {
    const int k = samples[s];
    const Iso3 T = poseToIso(poses[s]);
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
      const Observation& o = d.samples[k].obs[a];
      Vec2 uv;
      if (projectPoint(m.cameras[o.camera], cTw[o.camera], T * m.features.col(o.feature), uv))
        e[ob.off[k] + a] = (uv - Vec2(o.u, o.v)).norm();
      else
        e[ob.off[k] + a] = HUGE_VAL;
    }
  }
  return e;
}

constexpr double kLensFloorPx = 1e-6;

// Do the residuals of the pinhole fit `m` (at its optimum) hold a lens distortion? A score
// test: the Gauss-Newton decrease of the cost that freeing every camera's distortion
// [k1 k2 p1 p2] would bring, with every other parameter free to follow (g^T N^-1 g / 4 at m),
// against the cost left per residual degree of freedom: an F statistic on (4 cameras,
// residuals - parameters) degrees of freedom. Above 8 (never by chance at these counts) the
// lens is there; a note goes to `notes`. Nor is a lens there whose fit would gain less than
// kLensFloorPx (RMS per observation).
bool lensPattern(const Dataset& d, const Observations& ob, const Model& m, const Gauge& g, double delta,
                 std::vector<std::string>& notes) {
  ChainProblem::Free free;
  free.distortion.assign(m.numCameras(), 1);
  ChainProblem C(d, ob.active, ob.off, m, free, g, true);
  const Eigen::VectorXd x = C.start();
  const int p = C.numParams();
  Accumulator acc(p, delta, true);
  C.evaluate(x, acc);
  acc.finish();
  Eigen::MatrixXd N = acc.normal;
  N.diagonal() += 1e-12 * (N.diagonal().cwiseAbs().array() + 1).matrix();
  const double drop = 0.25 * acc.gradient.dot(N.ldlt().solve(acc.gradient));
  const double residual_dofs = 2.0 * ob.numActive() - p;
  if (!(residual_dofs > 10) || !(acc.cost > drop) || !(drop > 0)) return false;
  // A lens that would move the fit by less than a micro-pixel (RMS) is no lens: noise-free
  // data fitted to rounding error leave a pattern that is the rounding's (a UR5 marker cube
  // at 1e-15 px^2 per observation, F = 11).
  if (!(drop > kLensFloorPx * kLensFloorPx * ob.numActive())) return false;
  const double F = (drop / (4.0 * m.numCameras())) / ((acc.cost - drop) / residual_dofs);
  if (!(F > 8)) return false;
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "the pinhole fit leaves a lens pattern in the residuals (a distortion would take %.0f%% of their cost, "
                "F = %.0f): every camera's distortion is fitted",
                100 * drop / acc.cost, F);
  notes.push_back(buf);
  return true;
}

// Lenses the pinhole fit cannot explain (o.lens auto): when stage C's pinhole fit leaves a lens
// pattern, every camera's distortion joins (free.distortion), and the refits after it fit it
// too. `model` is the fit, the lens stages go to at.stages, and a lens that stays leaves its
// note in at.warnings.
void fitLensIfPatterned(Attempt& at, const Dataset& d, const Observations& ob, const Gauge& g, double delta,
                        std::size_t nobs, const LearnOptions& o, const Reporter& rep, Model& model,
                        ChainProblem::Free& free) {
  std::vector<std::string> first;  // the note of the pattern that fires; the one that stays is kept
  if (o.lens != LearnOptions::Lens::Auto || !lensPattern(d, ob, model, g, delta, first)) return;
  free.distortion.assign(model.numCameras(), 1);
  // The lens may only have led the fit out of a poor pinhole minimum (its pattern was the
  // misfit's): the pinhole fit again from there, and the lens stays only if that fit still
  // leaves its pattern. When that pinhole fit explains the data better than the lens fit it
  // came from (which holds it), the lens fit was in a poorer minimum: the lens is fitted
  // again from the pinhole fit, and judged again (one tag seen by two cameras: the first
  // lens fit ended at 10x the pinhole cost, its model 2.3x the floor held out). After
  // kLensRounds such rounds the pinhole fit, the cheaper, is kept without a lens (one tag, one
  // camera: the second pinhole fit was 15x cheaper than its lens fit, yet still on its way
  // down, and the lens model kept from there ended 2.3x the floor).
  constexpr int kLensRounds = 3;
  for (int round = 0;; ++round) {
    ChainProblem C(d, ob.active, ob.off, model, free, g, true);
    Eigen::VectorXd xc = C.start();
    at.stages.push_back(runStage("C-lens", C, xc, o, delta, nobs, rep, {0, o.max_iterations / 4, -1}));
    model = C.modelAt(xc);
    Model pinhole = model;
    for (Camera& cam : pinhole.cameras) cam.distortion.setZero();
    ChainProblem P(d, ob.active, ob.off, pinhole, ChainProblem::Free{}, g, true);
    Eigen::VectorXd xp = P.start();
    at.stages.push_back(runStage("C-pinhole", P, xp, o, delta, nobs, rep, {0, o.max_iterations / 4, -1}));
    pinhole = P.modelAt(xp);
    std::vector<std::string> again;
    if (!lensPattern(d, ob, pinhole, g, delta, again)) {
      model = pinhole;
      free.distortion.clear();
      rep.line("lens     not needed: the pinhole fit from the lens model leaves no lens pattern");
      break;
    }
    if (!(evaluateCost(P, xp, delta) < evaluateCost(C, xc, delta))) {
      at.warnings.insert(at.warnings.end(), again.begin(), again.end());
      break;
    }
    model = pinhole;
    if (round + 1 == kLensRounds) {
      free.distortion.clear();
      rep.line("lens     not kept: every lens fit was poorer than the pinhole fit made from it");
      break;
    }
  }
}

// Each of the samples' end-effector pose where model's kinematics place it.
std::vector<Vec6> kinematicPoses(const Model& model, const Dataset& d, const std::vector<int>& samples) {
  std::vector<Vec6> poses;
  poses.reserve(samples.size());
  Workspace ws(model);
  for (int k : samples) {
    forward(model, d.samples[k].q, ws);
    poses.push_back(isoToPose(endEffector(ws)));
  }
  return poses;
}

// Stage A's parameters that the pixels do not fit: the reference camera's pose (held), the
// structure's frame (a rigid motion of the structure that every pose undoes) and the scale (held
// by the gauge's residual).
constexpr int kStageAGauge = 6 + 6 + 1;

// The per-axis noise level that stage A's errors `errA` (over the observations `active`) show:
// the root mean square of the errors over stage A's residual degrees of freedom (its `params`
// less kStageAGauge), left to the errors within 4 times the level their median radius reads
// (1.1774 sigma for Gaussian pixels): a false detection does not count. 0 when no error applies.
// The median alone read 0.75-1.33x the true level over one tag's datasets, where a view of 4
// corners leaves 2 of its 8 coordinates to the noise and the errors' radii are far from a
// Gaussian's; the sum of squares is the chi-square's, whatever their leverage (dvs sweep
// scenarios/learner.yaml, seeds 1-24: one tag and one camera 0.80-1.22x, mean 0.997, sd 0.071,
// the spread of about 76 degrees of freedom; two cameras 0.91-1.10x, where the median read
// 0.77-1.17x over seeds 1-16, 0.96 on average).
double stageANoise(const std::vector<double>& errA, const std::vector<char>& active, int params) {
  std::vector<double> res;
  for (std::size_t i = 0; i < errA.size(); ++i)
    if (active[i] && std::isfinite(errA[i])) res.push_back(errA[i]);
  if (res.empty()) return 0;
  std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
  const auto level = [&](double n, double ss) {
    return std::sqrt(ss / std::max(1.0, 2.0 * n - params + kStageAGauge));
  };
  const double median = res[res.size() / 2];
  const double rough = median / 1.1774 * std::sqrt(2.0 * res.size()) * level(res.size(), 1);
  double ss = 0;
  int n = 0;
  for (double r : res)
    if (r <= 4 * rough) {
      ss += r * r;
      ++n;
    }
  return level(n, ss);
}

// A fit can end with a camera upside down (both focal lengths negative) when its start did:
// one tag at 1 px noise, UR5 seed 2, whose planar start's focal search gave -175 px, and whose
// stage C then explained the data to the noise with that camera, which Model::validate refuses.
// Such cameras are turned upright (turnUpright: the same pixels). A fit can also end in the
// mirror image of the world, every camera with one negative focal length (the same tag, seed
// 7): the model is then reflected (reflectMirroredModel: the same pixels). A mirror in some
// cameras only stays invalid.
void uprightModel(Model& m, const Reporter& rep) {
  for (Camera& k : m.cameras)
    if (turnUpright(k)) rep.line("camera   " + k.name + " was upside down (both focal lengths negative): turned upright");
  if (reflectMirroredModel(m))
    rep.line("model    the fit was the world's mirror image (each camera with one negative focal length): reflected");
}

// Per sample, the weights that turn its stage-B target errors (metres in the world) into about
// the pixels they move: in the frame of the camera with most of the sample's detections, a
// sideways error by f / Z, an error in depth by f rho / Z^2 (rho the features' RMS radius about
// their centroid: depth moves a feature that far off the view's centre by rho / Z of it). A
// view of one small tag tells its depth far less well than its sideways position, and stage B
// unweighted fits the kinematics to those depths as if it knew them.
std::vector<Mat3> pixelWeights(const Observations& ob, const std::vector<int>& samples, const std::vector<Vec6>& poses,
                               const Model& m) {
  const Dataset& d = ob.d;
  const Vec3 centroid = m.features.rowwise().mean();
  const double rho = std::sqrt(featureMs(m.features));
  std::vector<Mat3> w(samples.size(), Mat3::Identity());
  for (std::size_t s = 0; s < samples.size(); ++s) {
    const int k = samples[s];
    std::vector<int> per(m.numCameras(), 0);
    for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a)
      if (ob.active[ob.off[k] + a]) ++per[d.samples[k].obs[a].camera];
    const int c = static_cast<int>(std::max_element(per.begin(), per.end()) - per.begin());
    const Camera& cam = m.cameras[c];
    const Iso3 cTw = poseToIso(cam.extrinsics);
    const double Z = (cTw * (poseToIso(poses[s]) * centroid)).z();
    if (!(Z > 0)) continue;
    const double f = 0.5 * (std::abs(cam.fx) + std::abs(cam.fy));
    w[s] = Eigen::Vector3d(f / Z, f / Z, f * rho / (Z * Z)).asDiagonal() * cTw.linear();
  }
  return w;
}

// Stage A once more, from the full fit `model`: its cameras and structure, and each sample's
// pose where the kinematics place it. Stage A's parameters contain every full fit's, so this
// stage A can only explain the data better than the full fit does, and the first stage A
// should explain them better still. When this one explains them better (the first stuck in a
// poorer minimum, as in 6 of 54 marker-cube datasets of three arms: an xArm 6 at 1 px read the
// noise 2.6x too high, which would have let a poor full fit pass the judge and drawn the axes
// 2.6x too hard), its errors and noise level are the attempt's.
void checkStageA(Attempt& at, const Observations& ob, const std::vector<int>& samples,
                 const std::vector<char>& active, const Gauge& g, const LearnOptions& o, double delta,
                 std::size_t nobs, const Reporter& rep, const Model& model, std::vector<double>& errA) {
  // a fit that left an invalid model (a camera's focal length <= 0) reads no noise level
  auto valid = [](const Model& x) {
    try {
      x.validate();
      return true;
    } catch (const std::exception&) {
      return false;
    }
  };
  if (!valid(model)) return;
  const Dataset& d = ob.d;
  std::vector<Vec6> poses = kinematicPoses(model, d, samples);
  Model m = model;
  StageA A(d, active, ob.off, samples, g, m);
  Eigen::VectorXd xa = A.pack(m, poses);
  at.stages.push_back(
      runStage("A-check", A, xa, o, delta, nobs, rep, {0, o.max_iterations / 16, A.posesOffset()}));
  A.unpack(xa, m, poses);
  if (!valid(m)) return;
  std::vector<double> e = stageAErrors(ob, m, samples, poses);
  const double noise = stageANoise(e, active, A.numParams());
  if (noise > 0 && (!(at.noise_px > 0) || noise < at.noise_px)) {
    at.noise_px = noise;
    errA = std::move(e);
  }
}

// Stages A, B, C and the outlier refits from one start; judges the result against the noise
// level that stage A (a free pose per sample, so no kinematic error) leaves.
void fitFromStart(Attempt& at, const Start& st, const LearnOptions& o, const Reporter& rep) {
  Observations& ob = at.ob;
  const Dataset& d = ob.d;
  Model model = st.model;
  const Gauge& g = st.g;
  double delta = o.huber_px;
  placeOtherCameras(ob, g, delta, model, rep);
  const Model given = model;
  const std::size_t nobs = ob.numActive();
  std::vector<double> errA;  // stage-A error per observation
  std::vector<int> countA;   // active observations per sample in stage A
  std::vector<int> samplesA; // the samples stage A posed
  std::vector<char> activeA; // the observations stage A fitted
  if (o.method != LearnMethod::OnlyFull) {
    // ---- stage A: cameras, structure, a pose per sample (samples with >= 3 detections)
    std::vector<int> samples;
    countA.assign(d.samples.size(), 0);
    for (std::size_t k = 0; k < d.samples.size(); ++k) {
      int cnt = 0;
      for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) cnt += ob.active[ob.off[k] + a];
      countA[k] = cnt;
      if (cnt >= 3) samples.push_back(static_cast<int>(k));
    }
    std::vector<Vec6> poses = kinematicPoses(model, d, samples);
    StageA A(d, ob.active, ob.off, samples, g, model);
    if (st.hold_focal) A.holdFocalLengths();
    Eigen::VectorXd xa = A.pack(model, poses);
    // Levenberg-Marquardt with the poses eliminated (Schur complement): each pose is its own block
    at.stages.push_back(runStage("A", A, xa, o, delta, nobs, rep, {o.max_iterations, o.max_iterations / 4, A.posesOffset()}));
    A.unpack(xa, model, poses);
    // ---- stage B: kinematics to the stage-A poses (targets: the features they place)
    std::vector<Eigen::Matrix3Xd> targets(samples.size());
    std::vector<Mat3> weights;
    auto stageB = [&](const std::string& name) {
      for (std::size_t s = 0; s < samples.size(); ++s) targets[s] = poseToIso(poses[s]) * model.features;
      if (st.pixel_weighted_b) weights = pixelWeights(ob, samples, poses, model);
      ChainProblem B(d, samples, targets, model, st.pixel_weighted_b ? &weights : nullptr);
      Eigen::VectorXd xb = B.start();
      at.stages.push_back(runStage(name, B, xb, o, 1e9, samples.size() * d.features, rep, {0, o.max_iterations / 4, -1}));
      return B.modelAt(xb);
    };
    Model kin = given;
    if (!st.whole) kin = stageB("B");
    // A view of few features (one face of a marker: four coplanar corners) has two pose
    // solutions, and stage A may hold the wrong one: re-pose every sample from the kinematics'
    // prediction (the solution the kinematics agree with), polish stage A from there, and fit
    // the kinematics again.
    for (int round = 0; round < 2 && !st.whole; ++round) {
      Workspace wk(kin);
      std::vector<Iso3> cTw(model.numCameras());
      for (int c = 0; c < model.numCameras(); ++c) cTw[c] = poseToIso(model.cameras[c].extrinsics);
      // the stage-A structure in the kinematics' flange frame: kin's features are those
      Model posed = model;
      posed.features = kin.features;
      const Iso3 aTk = rigidFit(kin.features, model.features);
      std::size_t moved = 0;
      for (std::size_t s = 0; s < samples.size(); ++s) {
        const int k = samples[s];
        forward(kin, d.samples[k].q, wk);
        Eigen::VectorXd xp = isoToPose(endEffector(wk));
        PoseProblem P(d.samples[k].obs, ob.active, ob.off[k], posed, cTw);
        MinimizeOptions mo;
        mo.huber_delta = delta;
        mo.max_iterations = 20;
        const MinimizeResult r = minimizeLm(P, xp, mo);
        // the pose stage A found, moved to kin's flange frame
        Eigen::VectorXd xa_s = isoToPose(poseToIso(poses[s]) * aTk);
        const double ca = evaluateCost(P, xa_s, delta);
        if (r.cost_after < 1.5 * ca + 1e-9 * (1 + ca)) {
          moved += (poseToIso(Vec6(xp)).translation() - poseToIso(Vec6(xa_s)).translation()).norm() > 1e-6;
          poses[s] = xp;
        } else {
          poses[s] = xa_s;
        }
      }
      model.features = kin.features;
      if (moved == 0 && round > 0) break;
      xa = A.pack(model, poses);
      const std::string r = std::to_string(round + 1);  // each round's stages apart in the log
      at.stages.push_back(
          runStage("A-repose " + r, A, xa, o, delta, nobs, rep, {0, o.max_iterations / 16, A.posesOffset()}));
      A.unpack(xa, model, poses);
      kin = stageB("B-repose " + r);
    }
    errA = stageAErrors(ob, model, samples, poses);
    at.noise_px = stageANoise(errA, ob.active, A.fittedParams());
    model = kin;
    samplesA = std::move(samples);
    activeA = ob.active;
  }
  ChainProblem::Free free;
  if (o.lens == LearnOptions::Lens::On) free.distortion.assign(model.numCameras(), 1);
  if (o.method != LearnMethod::NoFull) {
    // ---- stage C: everything, joints -> pixels; then set outliers aside and refit
    {
      ChainProblem C(d, ob.active, ob.off, model, free, g, true);
      Eigen::VectorXd xc = C.start();
      at.stages.push_back(runStage("C", C, xc, o, delta, nobs, rep, {0, o.max_iterations / 4, -1}));
      model = C.modelAt(xc);
    }
    uprightModel(model, rep);
    fitLensIfPatterned(at, d, ob, g, delta, nobs, o, rep, model, free);
    for (int round = 0; round < 2; ++round) {
      double thr, sigma;
      const std::size_t changed = rejectOutliers(ob, model, o, &thr, &sigma);
      delta = std::max(0.3, 3.0 * sigma);
      if (changed == 0 && round > 0) break;
      ChainProblem C(d, ob.active, ob.off, model, free, g, true);
      Eigen::VectorXd xc = C.start();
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
    at.fitted_c = true;
    if (!samplesA.empty()) checkStageA(at, ob, samplesA, activeA, g, o, delta, nobs, rep, model, errA);
  }
  at.g = g;
  at.free = free;
  at.delta = delta;
  at.model = model;
  // ---- how well the model explains its own training data
  at.measureTraining();
  at.errA = std::move(errA);
  at.countA = std::move(countA);
}

// A camera whose kept training detections the fit explains far worse than the noise allows
// (a mean above `far`, judge()'s bound for every detection, from at least kJudgedDetections of
// them: their mean is then known to about 15%), the first of them; -1 when none. The overall mean can hide it: a camera
// that sees the marker in 5 of 50 samples has a tenth of the detections (one tag, two cameras:
// a start explained that camera's 16 kept detections to 0.86 px against a noise level of
// 0.54 px, and the other camera's to the noise; judged by the overall mean, such a model was
// written 4x the floor on new samples, that camera at 6 px).
constexpr std::size_t kJudgedDetections = 12;
int poorCamera(const Attempt& at, double far) {
  for (std::size_t c = 0; c < at.camera_mean_px.size(); ++c)
    if (at.camera_kept[c] >= kJudgedDetections && at.camera_mean_px[c] > far)
      return static_cast<int>(c);
  return -1;
}

// A camera that watches a robot's workspace sees it in a field of view of some degrees: a focal
// length over kMaxFocalWidths image widths (under 3 degrees) is a fit that lost the
// perspective of its views, not a camera (one tag seen by two cameras: a start whose focal
// length went to 51 widths read the noise 27x too high in its stage A, and its model was 40x
// the floor). The first such camera of m, -1 when none.
constexpr double kMaxFocalWidths = 20;
int implausibleFocal(const Model& m) {
  for (int c = 0; c < m.numCameras(); ++c) {
    const Camera& k = m.cameras[c];
    if (k.width > 0 && std::max(k.fx, k.fy) > kMaxFocalWidths * k.width) return c;
  }
  return -1;
}

// A fit's camera whose pixels are far from square (fy / fx off 1 by more than 20 times the
// camera prior's tolerance, 20% by default) or whose principal point lies outside its image is
// not a camera either, when cameras are taken to be made as cameras are (the camera prior on):
// one tag seen by two cameras, xArm 6, 1 px, seed 9 (as dvs synth writes it) passed with
// fy / fx = 0.21 and a principal point 384 px above the image, its stage A stuck, and the camera
// prior's final fit then bent it to a training error of 5.1 px, 4.8x the floor, written with
// no word. The first such camera of m, -1 when none.
int unlikeACamera(const Model& m, const LearnOptions& o) {
  if (!(o.camera_aspect_tolerance > 0) && !(o.camera_principal_tolerance > 0)) return -1;
  for (int c = 0; c < m.numCameras(); ++c) {
    const Camera& k = m.cameras[c];
    const bool aspect = o.camera_aspect_tolerance > 0 && k.fx > 0 &&
                        std::abs(k.fy / k.fx - 1) > 20 * o.camera_aspect_tolerance;
    const bool principal = o.camera_principal_tolerance > 0 && k.width > 0 && k.height > 0 &&
                           !insideImage(k, k.cx, k.cy);
    if (aspect || principal) return c;
  }
  return -1;
}

// The verdict on an attempt against `noise_px`, the lowest noise level that stage A of any
// start reached (a stage A stuck in a poor minimum reads the noise too high, and would let its
// own poor fit pass): empty when the attempt fits its training data as well as that noise
// allows, else what is wrong.
void judge(Attempt& at, const LearnOptions& o, double noise_px) {
  const Observations& ob = at.ob;
  const Dataset& d = ob.d;
  at.verdict.clear();
  at.invalid_model = false;
  at.doubt.clear();
  at.clean_rejected = 0;
  std::size_t untold_rejected = 0;
  const double thrA = std::max(o.outlier_px, 4.5 * 1.1774 * noise_px);
  if (!at.errA.empty())
    for (std::size_t k = 0; k < d.samples.size(); ++k) {
      std::size_t untold_here = 0;
      for (std::size_t a = 0; a < d.samples[k].obs.size(); ++a) {
        const std::size_t i = ob.off[k] + a;
        if (ob.active[i] || ob.per_feature[d.samples[k].obs[a].feature] < 2) continue;
        // a sample with few detections lets its free pose absorb a wrong one: not evidence
        if (at.countA[k] < 6) ++untold_here;
        else if (at.errA[i] <= thrA) ++at.clean_rejected;
      }
      // A false detection comes alone: two of a view's 4 corners false is rare (6 p^2 for a rate
      // p, 6e-4 at 1%), while a fit that misses a view sets two or more of its corners aside.
      // Counted alone, 1% false corners put every start of one tag in doubt (2.7x the time, for
      // the same ratios, dvs sweep with world.outliers 0.01).
      if (untold_here >= 2) untold_rejected += untold_here;
    }
  char buf[300];
  std::string invalid;
  try {
    at.model.validate();
  } catch (const std::exception& e) {
    invalid = e.what();
  }
  at.invalid_model = !invalid.empty();
  if (at.invalid_model) {
    at.verdict = "the fit left an invalid model (" + invalid + ")";
  } else if (const int c = implausibleFocal(at.model); c >= 0) {
    const Camera& k = at.model.cameras[c];
    const double f = std::max(k.fx, k.fy);
    std::snprintf(buf, sizeof buf,
                  "camera %s's focal length went to %.0f px, %.0fx its image width (a field of view of %.1f degrees): "
                  "the fit lost the perspective of the views",
                  d.cameras[c].name.c_str(), f, f / k.width, radToDeg(2 * std::atan(0.5 * k.width / f)));
    at.verdict = buf;
  } else if (at.train_mean_px > 5.0) {
    std::snprintf(buf, sizeof buf, "the best fit explains its own training detections only to %.3f px (mean)",
                  at.train_mean_px);
    at.verdict = buf;
  } else if (noise_px > 0 && o.method == LearnMethod::Dvs) {  // the ablations are worse by design
    const double expect = forecastMeanPx(noise_px, 1.0);  // mean error radius of Gaussian pixels
    const double far = farAboveNoisePx(noise_px);
    const std::size_t allowed = std::max<std::size_t>(3, ob.off.back() / 200);
    if (at.train_mean_px > far) {
      std::snprintf(buf, sizeof buf,
                    "training error %.3f px (mean) is far above the noise level of the detections (%.3f px, from "
                    "stage A)",
                    at.train_mean_px, expect);
      at.verdict = buf;
    } else if (const int c = poorCamera(at, far); c >= 0) {
      std::snprintf(buf, sizeof buf,
                    "camera %s's training error %.3f px (mean, %zu detections) is far above the noise level of the "
                    "detections (%.3f px, from stage A)",
                    d.cameras[c].name.c_str(), at.camera_mean_px[c], at.camera_kept[c], expect);
      at.verdict = buf;
    } else if (at.clean_rejected > allowed) {
      std::snprintf(buf, sizeof buf,
                    "%zu observations that the free poses of stage A explain were set aside as outliers",
                    at.clean_rejected);
      at.verdict = buf;
    } else if (const int c = unlikeACamera(at.model, o); c >= 0) {  // a fit that explains the data otherwise
      const Camera& k = at.model.cameras[c];
      std::snprintf(buf, sizeof buf,
                    "camera %s is not a camera: fy / fx = %.2f, principal point (%.0f, %.0f) px for a %dx%d image",
                    d.cameras[c].name.c_str(), k.fy / k.fx, k.cx, k.cy, k.width, k.height);
      at.verdict = buf;
    } else if (at.clean_rejected > 0 && at.train_mean_px > 1.1 * expect) {
      std::snprintf(buf, sizeof buf,
                    "%zu observation(s) that stage A explains set aside, and a training error %.2fx the noise level's",
                    at.clean_rejected, at.train_mean_px / expect);
      at.doubt = buf;
    } else if (untold_rejected > allowed) {
      // Views of fewer than 6 detections (one tag's 4 corners) cannot tell stage A a false
      // detection from a clean one, so the rule above never sees them; a start that sets many
      // of them aside may have fitted them poorly. UR5, one tag, one camera, 1 px, seed 14 (dvs
      // sweep seeds 9-16): the first start set 11 clean corners aside at 20 px (6 of them two in
      // a view) and passed at 1.079x; the planar start, tried now, sets none aside and is kept:
      // 1.062x.
      std::snprintf(buf, sizeof buf,
                    "%zu observation(s) set aside two or more in a view, in views too small for stage A to tell a "
                    "false detection",
                    untold_rejected);
      at.doubt = buf;
    }
  }
}

// Arms are built with consecutive joint axes parallel or perpendicular, and perpendicular ones
// often meeting (the UR family: 2-3-4 parallel, the others perpendicular and meeting), to a
// manufacturing tolerance (a tenth or two of a degree, a millimetre or two: the robots'
// `deviation` in scenarios/robots). The pairs of axes that the fit places within
// kAxisGate tolerances of such a geometry are drawn toward it by a Gaussian prior of that
// tolerance (LearnOptions::axis_tolerance_rad, axis_tolerance_length), and the fit is made
// again: the directions the data determine poorly (an axis' tilt seen by one tag) keep to the
// design, the others to the data. An axis farther off than the gate is the data's alone (a
// prior there would pull a real offset toward the design). Lengths are in units of the marker's
// motion (the RMS distance of the features' centroid from its mean over the samples that
// detected anything).
constexpr double kAxisGate = 3.0;
std::vector<ChainProblem::Free::AxisPrior> axesNearDesign(const Attempt& at, const LearnOptions& o) {
  std::vector<ChainProblem::Free::AxisPrior> priors;
  if (!at.free.kinematics || !(o.axis_tolerance_rad > 0)) return priors;
  const Dataset& d = at.ob.d;
  Workspace ws(at.model);
  Eigen::Matrix3Xd centres(3, d.samples.size());
  int seen = 0;
  for (const Sample& smp : d.samples) {
    if (smp.obs.empty()) continue;  // the motion the detections saw
    forward(at.model, smp.q, ws);
    centres.col(seen++) = ws.p_w.rowwise().mean();
  }
  if (seen == 0) return priors;
  const double length = o.axis_tolerance_length * std::sqrt(featureMs(centres.leftCols(seen)));
  if (!(length > 0)) return priors;
  for (const chain::AxisGeometry& g :
       chain::nearCanonicalAxes(chain::fromDh(at.model), kAxisGate * o.axis_tolerance_rad, kAxisGate * length))
    priors.push_back({g, at.noise_px / o.axis_tolerance_rad, at.noise_px / length});
  return priors;
}

// The fit made again with the arm's axes drawn to its design (above) and every camera drawn to
// how cameras are made (LearnOptions::camera_aspect_tolerance and the two after it). Each start
// that passes the judge is drawn so, and judged again (learn()'s attempt).
void drawToDesign(Attempt& at, const LearnOptions& o, const Reporter& rep) {
  if (!at.fitted_c || !(at.noise_px > 0)) return;
  const auto t0 = Clock::now();
  ChainProblem::Free free = at.free;
  const std::vector<ChainProblem::Free::AxisPrior> axes = axesNearDesign(at, o);
  free.axis_priors.insert(free.axis_priors.end(), axes.begin(), axes.end());
  if (free.cameras)
    free.camera_prior = {o.camera_aspect_tolerance, o.camera_principal_tolerance, o.lens_tangential_tolerance,
                         at.noise_px};
  const bool lens = std::any_of(free.distortion.begin(), free.distortion.end(), [](char c) { return c != 0; });
  const ChainProblem::Free::CameraPrior& p = free.camera_prior;
  const bool cameras = p.noise_px > 0 && (p.aspect > 0 || p.principal > 0 || (p.tangential > 0 && lens));
  if (axes.empty() && !cameras) return;
  const ChainProblem C(at.ob.d, at.ob.active, at.ob.off, at.model, free, at.g, true);
  Eigen::VectorXd x = C.start();
  MinimizeOptions mo;
  mo.huber_delta = at.delta;
  mo.max_iterations = 40;
  mo.ftol_rel = 1e-10;  // as the stages' polish: a smaller relative decrease changes no pixel
  const MinimizeResult r = minimizeLm(C, x, mo);
  at.model = C.modelAt(x);
  at.free = free;
  std::vector<std::string> lines;
  if (!axes.empty()) {
    const std::string list =
        joined(axes, "; ", [](const ChainProblem::Free::AxisPrior& a) { return chain::toString(a.geometry); });
    char buf[600];
    std::snprintf(buf, sizeof buf, "axes     drawn to the arm's design (%.2g deg): %s", radToDeg(o.axis_tolerance_rad),
                  list.c_str());
    lines.push_back(buf);
  }
  if (cameras) {
    auto text = [](const char* format, double v) {
      char buf[96];
      std::snprintf(buf, sizeof buf, format, v);
      return std::string(buf);
    };
    std::vector<std::string> what;
    if (p.aspect > 0) what.push_back(text("square pixels (%.2g%%)", 100 * p.aspect));
    if (p.principal > 0) what.push_back(text("the principal point at the centre (%.2g%% of the width)", 100 * p.principal));
    if (p.tangential > 0 && lens) what.push_back(text("no tangential distortion (%.2g)", p.tangential));
    std::string list;
    for (const std::string& w : what) list += (list.empty() ? "" : ", ") + w;
    lines.push_back("cameras  drawn to how cameras are made: " + list);
  }
  const std::size_t nobs = std::max<std::size_t>(1, at.ob.numActive());
  char buf[120];
  std::snprintf(buf, sizeof buf, "; cost %.4g -> %.4g, %d iterations, %.2f s", r.cost_before / nobs,
                r.cost_after / nobs, r.iterations, secondsSince(t0));
  lines.back() += buf;
  for (const std::string& l : lines) rep.line(l);
  at.measureTraining();
}

// The start of the full fit from camera c's data alone: a model learned from them (one camera,
// every other detection left out), the other cameras to be placed from it. False when camera
// c's data alone do not determine a model.
bool startFromCameraAlone(const Dataset& d, int c, const LearnOptions& o, Start& st) {
  Dataset one;
  one.dof = d.dof;
  one.features = d.features;
  one.squares = d.squares;
  one.cameras = {d.cameras[c]};
  one.samples.reserve(d.samples.size());
  for (const Sample& s : d.samples) {
    Sample t;
    t.q = s.q;
    t.t = s.t;
    for (const Observation& ob : s.obs)
      if (ob.camera == c) t.obs.push_back({0, ob.feature, ob.u, ob.v});
    one.samples.push_back(std::move(t));
  }
  LearnOptions alone = o;
  alone.progress = nullptr;
  Model m;
  try {
    m = learn(one, alone);
  } catch (const std::invalid_argument&) {
    return false;
  }
  st.model = m;
  st.model.cameras.clear();
  for (int k = 0; k < d.numCameras(); ++k)
    st.model.cameras.push_back(k == c ? m.cameras[0] : guessCamera(d.cameras[k], defaultFocal(d.cameras[k], o)));
  st.model.cameras[c].name = d.cameras[c].name;
  // A lens the camera's data alone took is not the joint fit's to keep unfreed: held at that
  // value, it would stand in the joint fit's place of a pinhole or of a lens of its own (the
  // joint fit's own test decides; xArm 6, marker cube, 1 px, seed 6: a tangential distortion of
  // 0.06 held, for a principal point 70 px off, 1.15x the floor). With --lens on it is free.
  if (o.lens != LearnOptions::Lens::On) st.model.cameras[c].distortion.setZero();
  st.g = startGauge(st.model, c, d.numObservations());
  st.line = "init: camera " + d.cameras[c].name + " alone: a model learned from its own detections";
  return true;
}

}  // namespace

namespace {

// learn() (from == nullptr) and learnFrom(): the starts differ, the rest is one.
Model learnImpl(const Dataset& d, const LearnOptions& o, LearnSummary* summary, const Model* from) {
  const auto t0 = Clock::now();
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument(e);
  if (const std::string e = checkSquares(d.squares, d.features); !e.empty())  // as readDataset checks a file's
    throw std::invalid_argument("the dataset's " + e);
  LearnSummary sum;
  Reporter rep(o);
  Observations ob(d);
  checkIdentifiable(ob, sum);
  // ---- starts: from the camera with most detections first, every reflection / plane branch
  std::vector<int> order(d.numCameras());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return ob.per_camera[a] > ob.per_camera[b]; });
  std::string why;
  // ---- the full fit from each start in turn (made camera by camera, as needed), until one
  // explains the data to its noise level
  std::optional<Attempt> best;
  double noise_px = 0;  // the lowest noise level stage A reached in any start (0: none yet)
  int tried = 0;
  auto attempt = [&](const Start& st) {
    ++tried;
    rep.line(st.line);
    Attempt at(ob);
    fitFromStart(at, st, o, rep);
    if (at.noise_px > 0 && (noise_px == 0 || at.noise_px < noise_px)) {
      noise_px = at.noise_px;
      if (best) judge(*best, o, noise_px);  // a lower noise level may show the best so far is poor
    }
    judge(at, o, noise_px);
    // A fit that passes is drawn to the design (drawToDesign), and judged again as drawn: the
    // judge looks at the data's own fit first, since the draw can make a start that is not a
    // camera look like one. When the drawn fit fails, the data contradict the design's
    // tolerances, and the data's own fit is kept.
    std::optional<Attempt> drawn;
    if (at.verdict.empty()) {
      drawn.emplace(at);
      drawToDesign(*drawn, o, rep);
      judge(*drawn, o, noise_px);
      if (drawn->verdict.empty()) {
        if (drawn->doubt.empty()) drawn->doubt = at.doubt;
      } else {
        at.warnings.push_back("drawn to the arm's design and to how cameras are made, the fit failed (" +
                              drawn->verdict + "): the data's own fit is kept");
        rep.line("the data's own fit is kept: drawn to the design, " + drawn->verdict);
        drawn.reset();
      }
    }
    Attempt& kept = drawn ? *drawn : at;
    if (!kept.verdict.empty()) rep.line("start " + std::to_string(tried) + " failed: " + kept.verdict);
    // a passing start before a failed one; of two failed ones, one that left a model tells why
    // the data do not fit (the refusal's reason) better than one that left none; then the score
    const auto rank = [](const Attempt& a) { return std::make_tuple(!a.verdict.empty(), a.invalid_model, a.score); };
    const bool better = !best || rank(kept) < rank(*best);
    if (kept.verdict.empty() && !kept.doubt.empty())
      rep.line("start " + std::to_string(tried) + " passed, in doubt: " + kept.doubt + "; the other starts are tried too");
    if (better) best.emplace(std::move(kept));
    return best->verdict.empty() && best->doubt.empty();
  };
  // each camera's starts, made once (the retries below take them again)
  struct CameraStarts {
    bool ok = false, planar = false;
    std::vector<Start> starts, others;  // initialiseFromCamera's `out` and `others`
    std::size_t tried = 0;              // of `starts`, tried in the first round
  };
  std::vector<std::optional<CameraStarts>> inits(static_cast<std::size_t>(d.numCameras()));
  auto startsOf = [&](int c) -> CameraStarts& {
    std::optional<CameraStarts>& cs = inits[static_cast<std::size_t>(c)];
    if (!cs) {
      cs.emplace();
      cs->ok = initialiseFromCamera(ob, c, o, o.huber_px, cs->starts, why, &cs->others, false, &cs->planar);
    }
    return *cs;
  };
  bool done = false;
  if (from) {
    Start st;
    st.model = *from;
    for (int c = 0; c < d.numCameras(); ++c) st.model.cameras[c].name = d.cameras[c].name;
    st.g = startGauge(st.model, 0, ob.numActive());
    st.line = "init: the given model (stage A reads the noise; stage C starts from the model)";
    st.whole = true;
    attempt(st);
    done = true;  // no other start
  }
  for (int c : order) {
    if (done || ob.per_camera[c] < 12 || tried >= o.max_starts) break;
    CameraStarts& cs = startsOf(c);
    if (!cs.ok) continue;
    for (const Start& st : cs.starts) {
      if (tried >= o.max_starts) break;
      ++cs.tried;
      if ((done = attempt(st))) break;
    }
    if (done) break;
  }
  // With several cameras, a start from one camera's views places the others from that start,
  // and a poor start misplaces them all (one tag seen by two cameras). Last, each camera's own
  // data learn a model alone, and that model is the start of the full fit.
  if (!done && d.numCameras() > 1 && o.method == LearnMethod::Dvs)
    for (int c : order) {
      if (ob.per_camera[c] < 12) break;
      Start st;
      if (!startFromCameraAlone(d, c, o, st)) continue;
      if ((done = attempt(st))) break;
    }
  // Last, the first camera's starts again with stage B weighing each view's target errors as its
  // pixels tell them (pixelWeights): one tag at 1 px, whose views' depths are noisy enough that
  // the unweighted stage B starts stage C some 40 px off.
  if (!done && o.method == LearnMethod::Dvs && !order.empty() && ob.per_camera[order[0]] >= 12) {
    const CameraStarts& cs = startsOf(order[0]);
    if (cs.ok)
      for (Start st : cs.starts) {
        st.pixel_weighted_b = true;
        st.line += "; stage B weighed by the pixels";
        if ((done = attempt(st))) break;
      }
  }
  // Last, when every start above failed, each camera's other candidates whose focal length after
  // the short refinement stayed that of a real lens (0.3-10 image widths), cheapest first: those
  // the starts above left (the cheapest of each branch, up to max_starts), and for a single tag
  // its planar starts. One tag at 1 px noise can look 3D to the factorisation (a mean affine
  // residual of 1750 px, UR5 seed 6), whose cheapest candidates then took a 110-150 px focal
  // length for a 640 px image, and every start failed; its planar start learns it.
  if (!done && o.method == LearnMethod::Dvs)
    for (int c : order) {
      if (done || ob.per_camera[c] < 12) break;
      const CameraStarts& cs = startsOf(c);
      std::vector<Start> others;
      if (cs.ok) {
        others = cs.others;
        for (std::size_t k = cs.tried; k < cs.starts.size(); ++k)
          if (realLens(cs.starts[k].model.cameras[c])) others.push_back(cs.starts[k]);
      }
      for (Start& st : others) st.line += "; another focal length";
      if (d.squares.size() == 1 && !cs.planar) {  // one tag the factorisation took for 3D: its planar starts
        std::vector<Start> flat;
        std::string unused;
        if (initialiseFromCamera(ob, c, o, o.huber_px, flat, unused, nullptr, true))
          for (Start& st : flat)
            if (realLens(st.model.cameras[c])) {
              st.line += "; the tag's planar start";
              others.push_back(std::move(st));
            }
      }
      std::stable_sort(others.begin(), others.end(), [](const Start& a, const Start& b) { return a.cost < b.cost; });
      for (const Start& st : others)
        if ((done = attempt(st))) break;
    }
  // Last, for tags (Dataset::squares), each camera's starts with every focal length held
  // through the short refinement and stage A (Start::hold_focal), the cheapest of each branch
  // over the grid of focal lengths, and the planar starts too. A tag's views hardly tell a
  // focal length: UR5, one tag, two cameras, 1 px, seed 10 (dvs sweep scenarios/learner.yaml),
  // whose camera 1 sees the tag in 45 samples and camera 0 in 6, ended every start above with
  // a focal length of 220-4200 px for a 954 px lens, or negative, and was refused. With these
  // starts camera 1's data alone learn it (startFromCameraAlone), and the fit is 1.065x the
  // floor. Baxter, the marker cube, 0.3 px, seed 22, refused as camera 1's focal length went
  // negative after every start, is learned to 1.034x (1.035x from the true model).
  if (!done && o.method == LearnMethod::Dvs && !d.squares.empty())
    for (int c : order) {
      if (done || ob.per_camera[c] < 12) break;
      std::vector<Start> held;
      std::string unused;
      initialiseFromCamera(ob, c, o, o.huber_px, held, unused, nullptr, false, nullptr, true);
      initialiseFromCamera(ob, c, o, o.huber_px, held, unused, nullptr, true, nullptr, true);
      std::stable_sort(held.begin(), held.end(), [](const Start& a, const Start& b) { return a.cost < b.cost; });
      for (Start& st : held) {
        st.line += "; the focal length held through stage A";
        if ((done = attempt(st))) break;
      }
    }
  if (!best) throw std::invalid_argument("could not initialise the model from the data: " + why);
  Attempt& at = *best;
  if (!at.verdict.empty() && from)
    throw std::invalid_argument("the fit from the given model failed: " + at.verdict);
  if (!at.verdict.empty())
    throw std::invalid_argument("the data did not determine the model: " + at.verdict + " after " +
                                std::to_string(tried) +
                                " start(s); collect more samples, or features seen together from more directions "
                                "(a marker with tags on several faces)");
  for (const ChainProblem::Free::AxisPrior& p : at.free.axis_priors) sum.axes.push_back(chain::toString(p.geometry));
  // A feature seen less than twice has no position of its own. A corner whose three tag-mates
  // have one is placed by its square: the parallelogram where stage C's square terms drew it.
  std::vector<char> placed(d.features, 0);
  for (int j = 0; j < d.features; ++j) placed[j] = ob.per_feature[j] >= 2;
  completeSquares(d.squares, at.model.features, placed);
  for (int j = 0; j < d.features; ++j)
    if (placed[j] && ob.per_feature[j] < 2)
      at.warnings.push_back("feature " + std::to_string(j) + " is placed by its tag's other three corners");
  // ---- summary
  sum.stages = at.stages;
  sum.warnings.insert(sum.warnings.end(), at.warnings.begin(), at.warnings.end());
  summarizeTraining(at.ob, at.model, sum);
  sum.train_mean_px = at.train_mean_px;  // as the starts were judged (behind a camera: 1000 px)
  for (int j = 0; j < d.features; ++j)
    if (!placed[j]) sum.unplaced_features.push_back(j);
  for (int c = 0; c < at.model.numCameras(); ++c)
    if (at.model.cameras[c].distorted()) sum.distorted_cameras.push_back(c);
  sum.noise_px = noise_px;
  if (at.fitted_c) {
    const HeldOutForecast::Result f = HeldOutForecast(at.ob, at.model, at.g, at.free, at.delta).run();
    sum.expected_ratio = f.ratio;
    sum.unpredictable = f.unpredictable;
    sum.samples_for_105 = f.samples_for_105;
    if (std::isfinite(f.ratio)) {
      const int n0 = static_cast<int>(d.samples.size());
      // repeated views (an arm held still) are counted as such: more frames of them tell little
      const int views = f.views;
      const std::string repeated =
          views < n0 ? " (" + std::to_string(views) + " distinct views: the others repeat one, an arm held still)" : "";
      std::string more;
      if (f.samples_for_105 > n0 && views < n0)
        more = "; about " + std::to_string((f.samples_for_105 * views + n0 - 1) / n0) + " distinct views would give 1.05x";
      else if (f.samples_for_105 > n0)
        more = "; about " + std::to_string(f.samples_for_105) + " samples would give 1.05x";
      char buf[640];
      std::snprintf(buf, sizeof buf, "forecast on new samples: %.3fx the noise floor, from the information in these %d samples%s%s",
                    f.ratio, n0, repeated.c_str(), more.c_str());
      rep.line(buf);
      sum.camera_expected_ratio = f.camera_ratio;
      std::vector<int> seen(d.numCameras(), 0);  // samples in which each camera detected the marker
      for (const Sample& smp : d.samples)
        for (int c = 0; c < d.numCameras(); ++c)
          seen[c] += std::any_of(smp.obs.begin(), smp.obs.end(), [&](const Observation& ob) { return ob.camera == c; });
      if (d.numCameras() > 1 && f.camera_ratio.size() == seen.size()) {
        std::string line = "forecast per camera:";
        for (std::size_t c = 0; c < seen.size(); ++c) {
          std::snprintf(buf, sizeof buf, "%s %s %.3fx (marker in %d of %d samples)", c ? "," : "",
                        d.cameras[c].name.c_str(), f.camera_ratio[c], seen[c], n0);
          line += buf;
        }
        rep.line(line);
      }
      for (std::size_t c = 0; c < f.camera_ratio.size() && d.numCameras() > 1; ++c) {
        // one camera's own forecast, when the whole is not warned about already
        if (!(f.camera_ratio[c] > kPoorCameraForecast) || f.ratio > kPoorForecast) continue;
        const std::string more = f.camera_seen_for_105[c] > seen[c]
                                     ? "; about " + std::to_string(f.camera_seen_for_105[c]) +
                                           " samples in which it detects the marker would give 1.05x"
                                     : "; collect samples it sees";
        std::snprintf(buf, sizeof buf,
                      "the training data determine camera %s poorly: its forecast error on new samples is %.2fx the "
                      "noise floor (it detected the marker in %d of %zu samples)%s",
                      d.cameras[c].name.c_str(), f.camera_ratio[c], seen[c], d.samples.size(), more.c_str());
        sum.warnings.push_back(buf);
      }
      if (f.ratio > kPoorForecast) {
        std::snprintf(buf, sizeof buf,
                      "the training data determine the model poorly: its forecast error on new samples is %.2fx the "
                      "noise floor; about %d samples would give 1.05x",
                      f.ratio, f.samples_for_105);
        sum.warnings.push_back(buf);
      }
    }
  }
  sum.starts_tried = tried;
  sum.seconds = secondsSince(t0);
  for (const std::string& w : sum.warnings) rep.line("warning: " + w);
  if (summary) *summary = sum;
  return at.model;
}

}  // namespace

Model learn(const Dataset& d, const LearnOptions& o, LearnSummary* summary) {
  return learnImpl(d, o, summary, nullptr);
}

Model learnFrom(const Model& start, const Dataset& d, const LearnOptions& o, LearnSummary* summary) {
  if (o.method == LearnMethod::NoFull)
    throw std::invalid_argument("a fit from a given model is stage C's, and the method nofull has none");
  start.validate();
  if (start.dof() != d.dof || start.numCameras() != d.numCameras() || start.numFeatures() != d.features)
    throw std::invalid_argument("the start model has " + std::to_string(start.dof()) + " joints, " +
                                std::to_string(start.numCameras()) + " camera(s) and " +
                                std::to_string(start.numFeatures()) + " features; the dataset " +
                                std::to_string(d.dof) + ", " + std::to_string(d.numCameras()) + " and " +
                                std::to_string(d.features));
  for (int c = 0; c < d.numCameras(); ++c)
    if (start.cameras[c].width != d.cameras[c].width || start.cameras[c].height != d.cameras[c].height)
      throw std::invalid_argument("the start model's camera " + std::to_string(c) + " is " +
                                  std::to_string(start.cameras[c].width) + "x" +
                                  std::to_string(start.cameras[c].height) + " px, the dataset's " +
                                  d.cameras[c].name + " " + std::to_string(d.cameras[c].width) + "x" +
                                  std::to_string(d.cameras[c].height));
  return learnImpl(d, o, summary, &start);
}

}  // namespace dvs
