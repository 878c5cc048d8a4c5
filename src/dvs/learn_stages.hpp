// The learner's stages as least-squares problems (internal; learn.cpp runs them):
//  - PoseProblem: one sample's end-effector pose, everything else fixed (re-posing);
//  - StageA: cameras, structure and a free pose per sample (the poses independent blocks);
//  - ChainProblem: stages B and C over the chain parametrisation of the kinematics;
//  - runStage: L-BFGS, then the Levenberg-Marquardt polish, with a summary per stage.
// The parameter map of the model (ParamMap) and the gauge (Gauge) are in fit.hpp.
#pragma once

#include <string>
#include <vector>

#include "dvs/chain.hpp"
#include "dvs/fit.hpp"
#include "dvs/learn.hpp"
#include "dvs/lsq.hpp"

namespace dvs {
namespace detail {
// ---------------------------------------------------------------------------------------
// One sample's end-effector pose [t, r] fitted to its pixels, cameras and structure fixed:
// started from the kinematics' prediction, it picks the view's pose solution (of the two a
// planar marker allows) that the kinematics agree with.
class PoseProblem : public LsqProblem {
 public:
  PoseProblem(const std::vector<Observation>& obs, const std::vector<char>& active, std::size_t off, const Model& m,
              const std::vector<Iso3>& cTw)
      : obs_(obs), active_(active), off_(off), m_(m), cTw_(cTw) {}
  int numParams() const override { return 6; }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override;

 private:
  const std::vector<Observation>& obs_;
  const std::vector<char>& active_;
  std::size_t off_;
  const Model& m_;
  const std::vector<Iso3>& cTw_;
};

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
  /// Holds every camera's focal lengths (fx, fy) at the shape's, by a stiff prior: the rest of
  /// the cameras, the structure and the poses fit to them. One tag's views hardly tell a focal
  /// length (their perspective is slight), and a free one wanders off with the noise.
  void holdFocalLengths() { hold_focal_ = true; }
  /// The parameters the pixels fit: numParams() less the held focal lengths.
  int fittedParams() const { return numParams() - (hold_focal_ ? 2 * nc_ : 0); }
  /// Index of the first pose parameter (the poses are independent blocks of 6 from there).
  int posesOffset() const { return offP_; }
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
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override;

 private:
  const Dataset& d_;
  const std::vector<char>& active_;
  const std::vector<std::size_t>& off_;
  std::vector<int> samples_;
  Gauge g_;
  const Model& shape_;
  int nc_, m_, offF_, offP_;
  bool hold_focal_ = false;
  mutable std::vector<double> jbuf_;
  mutable std::vector<int> ibuf_;
};

// Stages B and C over the chain parametrisation of the kinematics (chain.hpp), well conditioned
// for parallel and nearly parallel axes. Free vector: kinematics (4n) | structure (3m, in the
// chain's end-effector frame) | per camera [fx fy cx cy t r] (the reference camera's pose fixed)
// and, when chosen, its lens distortion [k1 k2 p1 p2]; each part only when chosen. Residuals: pixels of the active observations (stage C), or, with
// targets, the stage-A feature positions of the given samples (stage B).
class ChainProblem : public LsqProblem {
 public:
  struct Free {
    bool kinematics = true, structure = true, cameras = true;
    std::vector<char> distortion;  ///< with cameras: per camera, its lens distortion too (empty: none)
    /// With kinematics: pairs of consecutive axes drawn toward a geometry by a Gaussian prior,
    /// of spreads 1 / w_angle (radians) and 1 / w_length (the model's length unit) in units of
    /// the pixel noise: the arm's design, within its manufacturing tolerance.
    struct AxisPrior {
      chain::AxisGeometry geometry;
      double w_angle = 0, w_length = 0;
    };
    std::vector<AxisPrior> axis_priors;
    /// With cameras: every camera drawn toward how cameras are made, by Gaussian priors of these
    /// spreads (0: none), weighed by the pixel noise `noise_px`: square pixels (fy / fx - 1), the
    /// principal point at the image centre (a fraction of the width), no tangential lens
    /// distortion (p1, p2, for a camera with its lens).
    struct CameraPrior {
      double aspect = 0, principal = 0, tangential = 0, noise_px = 0;
      bool any() const { return noise_px > 0 && (aspect > 0 || principal > 0 || tangential > 0); }
    } camera_prior;
  };
  ChainProblem(const Dataset& d, const std::vector<char>& active, const std::vector<std::size_t>& obs_offset,
               const Model& start, Free free, const Gauge& g, bool gauge_scale)
      : d_(d), active_(&active), off_(&obs_offset), free_(free), g_(g), gauge_scale_(gauge_scale) {
    setStart(start);
  }
  /// With `weights` (per sample, a 3x3 matrix W: the residual of a target is W r), the targets'
  /// errors are weighed so (e.g. in pixels: what each view's detections tell of each direction).
  ChainProblem(const Dataset& d, const std::vector<int>& samples, const std::vector<Eigen::Matrix3Xd>& targets,
               const Model& start, const std::vector<Mat3>* weights = nullptr)
      : d_(d), samples_(samples), targets_(&targets), weights_(weights) {
    free_.cameras = false;
    setStart(start);
  }
  int numParams() const override { return camOff_.empty() ? offC_ : camOff_.back(); }
  Eigen::VectorXd start() const {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(numParams());
    if (free_.structure)
      for (int j = 0; j < F_.cols(); ++j) x.segment<3>(offF_ + 3 * j) = F_.col(j);
    if (free_.cameras)
      for (std::size_t c = 0; c < cams_.size(); ++c) {
        const Camera& k = cams_[c];
        x.segment<4>(camOff_[c]) << k.fx, k.fy, k.cx, k.cy;
        x.segment<6>(camOff_[c] + 4) = k.extrinsics;
        if (lens(static_cast<int>(c))) x.segment<4>(camOff_[c] + 10) = k.distortion;
      }
    return x;
  }
  Model modelAt(const Eigen::VectorXd& x) const {
    const Eigen::VectorXd kin = free_.kinematics ? Eigen::VectorXd(x.head(4 * n_)) : Eigen::VectorXd::Zero(4 * n_);
    return chain::toDh(chain::fold(chain_, kin.data()), features(x), cameras(x));
  }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override;

 private:
  void addAxisPrior(const Free::AxisPrior& p, Accumulator& acc) const;
  void addCameraPrior(int c, const Camera& k, Accumulator& acc) const;
  void setStart(const Model& m) {
    chain_ = chain::fromDh(m);
    n_ = m.dof();
    F_ = m.features;
    cams_ = m.cameras;
    offF_ = free_.kinematics ? 4 * n_ : 0;
    offC_ = offF_ + (free_.structure ? 3 * static_cast<int>(F_.cols()) : 0);
    camOff_.assign(1, offC_);
    if (free_.cameras)
      for (std::size_t c = 0; c < cams_.size(); ++c) camOff_.push_back(camOff_.back() + (lens(static_cast<int>(c)) ? 14 : 10));
  }
  bool lens(int c) const {
    return free_.cameras && c < static_cast<int>(free_.distortion.size()) && free_.distortion[c];
  }
  Eigen::Matrix3Xd features(const Eigen::VectorXd& x) const {
    if (!free_.structure) return F_;
    Eigen::Matrix3Xd F(3, F_.cols());
    for (int j = 0; j < F.cols(); ++j) F.col(j) = x.segment<3>(offF_ + 3 * j);
    return F;
  }
  std::vector<Camera> cameras(const Eigen::VectorXd& x) const {
    std::vector<Camera> cams = cams_;
    if (!free_.cameras) return cams;
    for (std::size_t c = 0; c < cams.size(); ++c) {
      const int o = camOff_[c];
      cams[c].fx = x[o];
      cams[c].fy = x[o + 1];
      cams[c].cx = x[o + 2];
      cams[c].cy = x[o + 3];
      if (static_cast<int>(c) != g_.ref_camera) cams[c].extrinsics = x.segment<6>(o + 4);
      if (lens(static_cast<int>(c))) cams[c].distortion = x.segment<4>(o + 10);
    }
    return cams;
  }
  // idx_ for one residual block: kinematics, feature j, camera c (c < 0: none)
  void columnIndices(int j, int c) const {
    int col = 0;
    for (int a = 0; a < 4 * n_; ++a) idx_[col++] = free_.kinematics ? a : -1;
    for (int a = 0; a < 3; ++a) idx_[col++] = free_.structure ? offF_ + 3 * j + a : -1;
    if (c < 0) return;
    for (int a = 0; a < (lens(c) ? 14 : 10); ++a)
      idx_[col++] = free_.cameras && !(c == g_.ref_camera && a >= 4 && a < 10) ? camOff_[c] + a : -1;
  }

  const Dataset& d_;
  const std::vector<char>* active_ = nullptr;
  const std::vector<std::size_t>* off_ = nullptr;
  std::vector<int> samples_;
  const std::vector<Eigen::Matrix3Xd>* targets_ = nullptr;
  const std::vector<Mat3>* weights_ = nullptr;  // with targets: per sample (null: none)
  Free free_;
  Gauge g_;
  bool gauge_scale_ = false;
  chain::Chain chain_;
  int n_ = 0, offF_ = 0, offC_ = 0;
  std::vector<int> camOff_;  // start of each camera's entries (10, or 14 with its distortion), then the end
  Eigen::Matrix3Xd F_;
  std::vector<Camera> cams_;
  mutable chain::Frames fr_;
  mutable Eigen::VectorXd kin_;
  mutable Eigen::Matrix<double, 3, Eigen::Dynamic> Jp_;
  mutable std::vector<double> J_, gj_;
  mutable std::vector<int> idx_, gi_, square_first_;
};

// How a stage minimises: L-BFGS for some evaluations (far from the minimum), then a
// Levenberg-Marquardt polish (with the per-sample poses eliminated when schur_start >= 0).
struct StagePlan {
  int lbfgs_evaluations = 0;
  int lm_iterations = 100;
  int schur_start = -1;
};

/// Runs one stage on p from x (updated in place); the summary's costs are per observation.
StageSummary runStage(const std::string& name, const LsqProblem& p, Eigen::VectorXd& x, const LearnOptions& o,
                      double delta, std::size_t nobs, const Reporter& rep, const StagePlan& plan);

}  // namespace detail
}  // namespace dvs
