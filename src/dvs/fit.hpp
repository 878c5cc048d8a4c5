// The pieces learn() and refit() share (internal to the core): the learned model's gauge,
// the map from free parameters to a model's parameter vector, the joints -> pixels problem,
// the flat view of a dataset's observations, outlier rejection and the training summary.
#pragma once

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "dvs/evaluate.hpp"
#include "dvs/learn.hpp"
#include "dvs/lsq.hpp"
#include "dvs/model.hpp"

namespace dvs {
namespace detail {

// Gauge of the learned model (the pixels do not change under a similarity of the world):
//  - the world frame is the frame of the reference camera (its extrinsics stay identity);
//  - the scale: mean squared radius of the features about their centroid is fixed;
//  - theta_offset and d of joint 1 are absorbed by the base, the last DH link by the structure.
struct Gauge {
  int ref_camera = 0;
  double feature_ms = 1.0;  // mean squared radius of F about its centroid
  double weight = 1.0;      // of the scale residual
};

/// True when entry `entry` (0 theta_offset, 1 d, 2 a, 3 alpha) of DH link `link` of a
/// `dof`-joint model is held by the gauge (joint 1's theta_offset and d, the whole last link).
bool dhFixedByGauge(int link, int entry, int dof);

/// Mean squared radius of the columns of F about their centroid.
double featureMs(const Eigen::Matrix3Xd& F);

/// The gauge of a start: camera `ref` holds the world frame, the features of `m` their scale,
/// weighted for `observations` residuals.
Gauge startGauge(const Model& m, int ref, std::size_t observations);

/// A pinhole camera for a camera nobody has placed yet: focal length `focal` (px), principal
/// point at the image centre, no lens, identity extrinsics.
Camera guessCamera(const CameraInfo& ci, double focal);

/// The residual of a detection behind the camera: a large constant (no gradient) that keeps the
/// optimiser away.
inline constexpr double kBehindCameraPx = 1e3;

/// The cost alone of detection `ob` (Accumulator::want_gradient false, a trial step's): its
/// pixel residual from uv, or kBehindCameraPx on both axes when it was not `seen`.
inline void addPixelCost(Accumulator& acc, bool seen, const Vec2& uv, const Observation& ob) {
  const double r[2] = {seen ? uv.x() - ob.u : kBehindCameraPx, seen ? uv.y() - ob.v : kBehindCameraPx};
  acc.add(r, 2, nullptr, nullptr, 0);
}

/// Adds the scale gauge residual w (ms(F) / ms0 - 1), F at x[off + 3j] (off < 0: F is fixed):
/// as firm in any units.
void addScaleGauge(const Eigen::Matrix3Xd& F, int off, const Gauge& g, Accumulator& acc, std::vector<double>& Jbuf,
                   std::vector<int>& idx);

// Which entries of the full model parameter vector are free (index into x) or fixed (-1).
struct ParamMap {
  std::vector<int> index;  // size Model::numParams()
  int free = 0;
  /// The free parameters of learn()'s stages: kinematics (under the gauge, see dhFixedByGauge),
  /// structure, cameras (the reference camera's extrinsics fixed).
  static ParamMap make(const Model& m, const Gauge& g, bool kin, bool feat, bool cams);
  /// Frees the base and the DH entries the gauge leaves free (see dhFixedByGauge).
  void freeKinematics(const Model& m);
  /// Frees feature j's position.
  void freeFeature(const Model& m, int j);
  /// Frees camera c's intrinsics (fx, fy, cx, cy) and/or extrinsics.
  void freeCamera(const Model& m, int c, bool intrinsics, bool extrinsics);
  Eigen::VectorXd gather(const Eigen::VectorXd& full) const {
    Eigen::VectorXd x(free);
    for (std::size_t i = 0; i < index.size(); ++i)
      if (index[i] >= 0) x[index[i]] = full[i];
    return x;
  }
  void scatter(const Eigen::VectorXd& x, Eigen::VectorXd& full) const {
    for (std::size_t i = 0; i < index.size(); ++i)
      if (index[i] >= 0) full[i] = x[index[i]];
  }
};

// The rows (two per pixel the model predicts inside an image) of d(pixels)/d(free parameters)
// at joints q, for the cameras with rows_of[c] and the features with seen[j]; `cameras`, when
// given, gets each pixel's camera (one entry per two rows). What the planner weighs a
// candidate configuration by, and what a refit's forecast predicts the error of.
Eigen::MatrixXd pixelRows(const Model& m, Workspace& ws, const Eigen::VectorXd& q, const ParamMap& pm,
                          const std::vector<char>& rows_of, const std::vector<char>& seen,
                          std::vector<int>* cameras = nullptr);

// A problem over the free entries (ParamMap) of a model's parameter vector.
class ModelProblem : public LsqProblem {
 public:
  ModelProblem(const Model& start, const ParamMap& map) : model_(start), map_(map), full_(start.toParams()) {}
  int numParams() const override { return map_.free; }
  Model modelAt(const Eigen::VectorXd& x) const {
    Eigen::VectorXd full = full_;
    map_.scatter(x, full);
    Model m = model_;
    m.fromParams(full);
    return m;
  }

 protected:
  Model model_;
  ParamMap map_;
  Eigen::VectorXd full_;
};

// Stage C (and camera-only refinements): joints -> pixels over a subset of the parameters.
class StageC : public ModelProblem {
 public:
  StageC(const Dataset& d, const std::vector<char>& active, const std::vector<std::size_t>& obs_offset,
         const Model& start, const ParamMap& map, const Gauge& g, bool gauge_scale)
      : ModelProblem(start, map), d_(d), active_(active), off_(obs_offset), g_(g), gauge_scale_(gauge_scale) {
    ws_.resize(start);
    J_.resize(start.dof());
  }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override;

 private:
  const Dataset& d_;
  const std::vector<char>& active_;
  const std::vector<std::size_t>& off_;
  Gauge g_;
  bool gauge_scale_;
  mutable Model work_;
  mutable Workspace ws_;
  mutable PixelJacobians J_;
  mutable std::vector<double> jb_, gj_;
  mutable std::vector<int> ib_, gi_;
};

/// The shape of a square tag's corners p[0..3] (in order around it), dimensionless and zero
/// exactly for a square of any size: the parallelogram p0 - p1 + p2 - p3 (3 entries), the
/// difference of the diagonals' squared lengths and their dot product (one each), each over
/// the mean squared diagonal (the parallelogram over its root).
Eigen::Matrix<double, 5, 1> squareShape(const Vec3 p[4]);

/// Adds, for every square of `squares` with a free corner, the residual w * squareShape of its
/// corners (columns of F), not robust, with its Jacobian by central differences. Feature j's
/// coordinates are x[first[j] .. first[j] + 2], or fixed when first[j] < 0.
void addSquareTerms(const std::vector<Square>& squares, const Eigen::Matrix3Xd& F, const std::vector<int>& first,
                    double w, Accumulator& acc);

/// Places each corner of a square that is not placed (placed[j] == 0) while its three
/// tag-mates are: at their parallelogram, the one point that keeps the square square. Marks it
/// placed.
void completeSquares(const std::vector<Square>& squares, Eigen::Matrix3Xd& F, std::vector<char>& placed);

// Progress and stage summaries, handed to LearnOptions::progress (nothing when it is empty).
class Reporter {
 public:
  explicit Reporter(const LearnOptions& o) : o_(o) {}
  void progress(const std::string& stage, int it, double cost) const {
    if (o_.progress) o_.progress(LearnProgress{stage, it, cost, ""});
  }
  void line(const std::string& s) const {
    if (o_.progress) o_.progress(LearnProgress{"", 0, 0, s});
  }

 private:
  const LearnOptions& o_;
};

// The dataset as the stages see it: observation k of sample s is entry off[s] + k of the
// flat arrays; `active` says which observations the fit uses.
struct Observations {
  const Dataset& d;
  std::vector<std::size_t> off;
  std::vector<char> active;
  std::vector<int> per_feature;
  std::vector<std::size_t> per_camera;
  explicit Observations(const Dataset& data)
      : d(data), off(data.samples.size() + 1, 0), per_feature(data.features, 0), per_camera(data.numCameras(), 0) {
    for (std::size_t k = 0; k < d.samples.size(); ++k) off[k + 1] = off[k] + d.samples[k].obs.size();
    active.assign(off.back(), 1);
    for (const Sample& s : d.samples)
      for (const Observation& ob : s.obs) {
        ++per_feature[ob.feature];
        ++per_camera[ob.camera];
      }
  }
  std::size_t numActive() const { return static_cast<std::size_t>(std::count(active.begin(), active.end(), 1)); }
  /// Pixel distance of every observation under m (HUGE_VAL behind a camera), flat order.
  std::vector<double> errors(const Model& m) const { return observationErrors(m, d); }
};

// Sets aside the observations beyond 4.5 median residuals (at least o.outlier_px): for
// Gaussian pixel noise a radius that large has probability ~1e-6. A feature most of whose
// detections look wrong is misplaced, not mistaken: its detections stay in and the refit
// moves it. A feature the fit holds (held[j], a refit's known structure) cannot move: each of
// its detections is judged alone, even when it has only one or two. Returns how many
// observations changed side; *threshold and *sigma (the robust noise estimate) are set.
std::size_t rejectOutliers(Observations& ob, const Model& model, const LearnOptions& o, double* threshold,
                           double* sigma, const std::vector<char>& held = {});

/// Places camera c of `model` by DLT resection (init::resectCamera) on the world points the
/// model predicts for c's active observations of the features with placed[j] (all when empty),
/// with fx = fy; false (model unchanged) when fewer than 6 points or they are degenerate.
bool resectFromModel(const Observations& ob, int c, Model& model, const std::vector<char>& placed = {});

/// Fills sum's observations, rejected, rejected_samples and train_mean_px (mean error of the
/// active observations of ob under m; HUGE_VAL when none is in front of its camera).
void summarizeTraining(const Observations& ob, const Model& m, LearnSummary& sum);

}  // namespace detail
}  // namespace dvs
