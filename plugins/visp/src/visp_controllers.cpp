#include "dvs_visp/visp_controllers.hpp"

#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpColVector.h>
#include <visp3/core/vpMatrix.h>
#include <visp3/core/vpPixelMeterConversion.h>
#include <visp3/core/vpVelocityTwistMatrix.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/visual_features/vpGenericFeature.h>
#include <visp3/vs/vpServo.h>

#include "dvs/durable.hpp"
#include "dvs/synth.hpp"

namespace dvs::visp {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Twist transform cVf = [R, [t]x R; 0, R] of cTf.
Mat6 twistFromPose(const Iso3& cTf) {
  Mat6 V;
  const Mat3 R = cTf.linear();
  V.topLeftCorner<3, 3>() = R;
  V.topRightCorner<3, 3>() = skew(cTf.translation()) * R;
  V.bottomLeftCorner<3, 3>().setZero();
  V.bottomRightCorner<3, 3>() = R;
  return V;
}

/// Shared vpServo set-up: one generic feature (2M) per camera, cVf = I, CURRENT interaction.
/// Subclasses fill L_ (per camera, 2M x 6 = L_i c_iVf), s_ and sstar_ (per camera, 2M) and
/// fJe_ at each step; the base hands them to vpServo.
class VispStackedController : public Controller {
 public:
  VispStackedController(const Model& m, double gain) : model_(m), ws_(m) {
    model_.validate();
    const int C = model_.numCameras(), M = model_.numFeatures(), n = model_.dof();
    if (C < 1 || M < 1) throw std::invalid_argument("ViSP controller: the model needs a camera and a feature");
    updateCameras(model_, ws_);  // the cameras are fixed: c_iVf once
    for (int c = 0; c < C; ++c) {
      L_.emplace_back(2 * M, 6, 0.0);
      sv_.emplace_back(2 * M, 0.0);
      sstarv_.emplace_back(2 * M, 0.0);
      cVf_.push_back(twistFromPose(ws_.cTw[static_cast<std::size_t>(c)]));
      // vpBasicFeature::FEATURE_ALL is 0xffff: only the first 16 components of a feature are
      // ever selected, so a camera's 2M rows are split into blocks of at most 16.
      for (int first = 0; first < 2 * M; first += kBlockRows) {
        Block b;
        b.camera = c;
        b.first_row = first;
        b.rows = std::min(kBlockRows, 2 * M - first);
        b.s = std::make_unique<vpGenericFeature>(static_cast<unsigned>(b.rows));
        b.sstar = std::make_unique<vpGenericFeature>(static_cast<unsigned>(b.rows));
        b.L.resize(static_cast<unsigned>(b.rows), 6, true);
        b.sv.resize(static_cast<unsigned>(b.rows), true);
        b.sstarv.resize(static_cast<unsigned>(b.rows), true);
        blocks_.push_back(std::move(b));
      }
    }
    fJe_.resize(6, n);
    fJe_eig_.resize(6, n);
    task_ = std::make_unique<vpServo>();
    task_->setServo(vpServo::EYETOHAND_L_cVf_fJe);
    task_->setInteractionMatrixType(vpServo::CURRENT);
    vpVelocityTwistMatrix I;
    I.eye();
    task_->set_cVf(I);
    task_->setLambda(gain);
    for (Block& b : blocks_) {
      // Generic features start with s = 0; give both a value before the first law.
      b.s->set_s(b.sv);
      b.sstar->set_s(b.sstarv);
      task_->addFeature(*b.s, *b.sstar);
    }
  }
  ~VispStackedController() override { task_.reset(); }  // the task goes before its features

  std::string step(const ControlInput& in, Eigen::VectorXd& qdot) override {
    if (in.q->size() != model_.dof()) return "wrong_joint_count";
    forward(model_, *in.q, ws_);
    spatialJacobian(model_, ws_, fJe_eig_);
    for (int r = 0; r < 6; ++r)
      for (int k = 0; k < model_.dof(); ++k) fJe_[r][k] = fJe_eig_(r, k);
    int used = 0;
    for (int c = 0; c < model_.numCameras(); ++c) used += fillCamera(c, *in.current, *in.target);
    if (used == 0) return "no_modelled_feature";
    for (Block& b : blocks_) {
      const std::size_t c = static_cast<std::size_t>(b.camera);
      for (int i = 0; i < b.rows; ++i) {
        const unsigned r = static_cast<unsigned>(b.first_row + i), bi = static_cast<unsigned>(i);
        b.sv[bi] = sv_[c][r];
        b.sstarv[bi] = sstarv_[c][r];
        for (unsigned k = 0; k < 6; ++k) b.L[bi][k] = L_[c][r][k];
      }
      b.s->set_s(b.sv);
      b.sstar->set_s(b.sstarv);
      b.s->setInteractionMatrix(b.L);
    }
    task_->set_fJe(fJe_);
    const vpColVector v = task_->computeControlLaw();
    if (static_cast<int>(v.size()) != model_.dof()) return "visp_bad_output";
    qdot.resize(model_.dof());
    for (int k = 0; k < model_.dof(); ++k) qdot[k] = v[static_cast<unsigned>(k)];
    return {};
  }

  /// After step(): vpServo's task Jacobian (-L cVf fJe).
  Eigen::MatrixXd taskJacobian() const {
    const vpMatrix J = task_->getTaskJacobian();
    Eigen::MatrixXd out(J.getRows(), J.getCols());
    for (unsigned r = 0; r < J.getRows(); ++r)
      for (unsigned k = 0; k < J.getCols(); ++k) out(r, k) = J[r][k];
    return out;
  }

 protected:
  /// Fills L_[c] (= L_i c_iVf), sv_[c], sstarv_[c] for camera c; returns the features used.
  virtual int fillCamera(int c, const FeatureTable& cur, const FeatureTable& tgt) = 0;

  /// Writes L_i * c_iVf of one point (2 x 6, rows r and r + 1 of L_[c]) from the pixel-scaled
  /// interaction rows Lu, Lv (each 1 x 6).
  void putRows(int c, int row, const Eigen::Matrix<double, 2, 6>& Lpt) {
    const Eigen::Matrix<double, 2, 6> LV = Lpt * cVf_[static_cast<std::size_t>(c)];
    vpMatrix& L = L_[static_cast<std::size_t>(c)];
    for (int i = 0; i < 2; ++i)
      for (int k = 0; k < 6; ++k) L[static_cast<unsigned>(row + i)][static_cast<unsigned>(k)] = LV(i, k);
  }
  void zeroRows(int c, int row) {
    vpMatrix& L = L_[static_cast<std::size_t>(c)];
    for (int i = 0; i < 2; ++i)
      for (int k = 0; k < 6; ++k) L[static_cast<unsigned>(row + i)][static_cast<unsigned>(k)] = 0.0;
    sv_[static_cast<std::size_t>(c)][static_cast<unsigned>(row)] = 0;
    sv_[static_cast<std::size_t>(c)][static_cast<unsigned>(row + 1)] = 0;
    sstarv_[static_cast<std::size_t>(c)][static_cast<unsigned>(row)] = 0;
    sstarv_[static_cast<std::size_t>(c)][static_cast<unsigned>(row + 1)] = 0;
  }

  Model model_;
  Workspace ws_;
  std::vector<Mat6> cVf_;
  std::vector<vpMatrix> L_;
  std::vector<vpColVector> sv_, sstarv_;

 private:
  static constexpr int kBlockRows = 16;
  struct Block {
    int camera = 0, first_row = 0, rows = 0;
    std::unique_ptr<vpGenericFeature> s, sstar;
    vpMatrix L;
    vpColVector sv, sstarv;
  };
  // Declared before task_: the features must outlive the task.
  std::vector<Block> blocks_;
  vpMatrix fJe_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> fJe_eig_;
  std::unique_ptr<vpServo> task_;
};

/// Interaction matrix of a normalised image point (x, y) at depth Z (ViSP's vpFeaturePoint).
inline Eigen::Matrix<double, 2, 6> pointInteraction(double x, double y, double Z) {
  Eigen::Matrix<double, 2, 6> L;
  L << -1 / Z, 0, x / Z, x * y, -(1 + x * x), y,  //
      0, -1 / Z, y / Z, 1 + y * y, -x * y, -x;
  return L;
}

class LearnedJacobianController final : public VispStackedController {
 public:
  using VispStackedController::VispStackedController;
  std::string name() const override { return "learned-jacobian"; }
  /// With `all`, every feature is used regardless of the detections (for the Jacobian test).
  bool use_all = false;

 protected:
  int fillCamera(int c, const FeatureTable& cur, const FeatureTable& tgt) override {
    const Camera& cam = model_.cameras[static_cast<std::size_t>(c)];
    const Iso3& cTw = ws_.cTw[static_cast<std::size_t>(c)];
    int used = 0;
    for (int j = 0; j < model_.numFeatures(); ++j) {
      const int row = 2 * j;
      const bool seen = use_all || (cur.valid(c, j) && tgt.valid(c, j));
      const Vec3 X = cTw * ws_.p_w.col(j);
      if (!seen || !(X.z() > 1e-9)) {
        zeroRows(c, row);
        continue;
      }
      const double x = X.x() / X.z(), y = X.y() / X.z();
      Eigen::Matrix<double, 2, 6> Lpt = pointInteraction(x, y, X.z());
      Lpt.row(0) *= cam.fx;
      Lpt.row(1) *= cam.fy;
      putRows(c, row, Lpt);
      vpColVector& s = sv_[static_cast<std::size_t>(c)];
      vpColVector& ss = sstarv_[static_cast<std::size_t>(c)];
      if (use_all) {
        s[static_cast<unsigned>(row)] = s[static_cast<unsigned>(row + 1)] = 0;
        ss[static_cast<unsigned>(row)] = ss[static_cast<unsigned>(row + 1)] = 0;
      } else {
        s[static_cast<unsigned>(row)] = cur.at(c, j).x();
        s[static_cast<unsigned>(row + 1)] = cur.at(c, j).y();
        ss[static_cast<unsigned>(row)] = tgt.at(c, j).x();
        ss[static_cast<unsigned>(row + 1)] = tgt.at(c, j).y();
      }
      ++used;
    }
    return used;
  }
};

class CalibratedVispController final : public VispStackedController {
 public:
  CalibratedVispController(const Model& m, double gain) : VispStackedController(m, gain) {
    for (const Camera& c : model_.cameras) cams_.emplace_back(c.fx, c.fy, c.cx, c.cy);
  }
  std::string name() const override { return "calibrated-visp"; }

 protected:
  int fillCamera(int c, const FeatureTable& cur, const FeatureTable& tgt) override {
    const vpCameraParameters& cam = cams_[static_cast<std::size_t>(c)];
    const Iso3& cTw = ws_.cTw[static_cast<std::size_t>(c)];
    int used = 0;
    for (int j = 0; j < model_.numFeatures(); ++j) {
      const int row = 2 * j;
      const Vec3 X = cTw * ws_.p_w.col(j);  // depth from the calibrated model
      if (!(cur.valid(c, j) && tgt.valid(c, j)) || !(X.z() > 1e-9)) {
        zeroRows(c, row);
        continue;
      }
      double x = 0, y = 0, xd = 0, yd = 0;
      const Camera& calibrated = model_.cameras[static_cast<std::size_t>(c)];
      if (calibrated.distorted()) {
        // a calibrated lens: the detections undistorted with it (ViSP's own conversion knows
        // only its one-coefficient radial model)
        const Vec2 n = normalizedFromPixel(calibrated, cur.at(c, j).x(), cur.at(c, j).y());
        const Vec2 nd = normalizedFromPixel(calibrated, tgt.at(c, j).x(), tgt.at(c, j).y());
        x = n.x(), y = n.y(), xd = nd.x(), yd = nd.y();
      } else {
        vpPixelMeterConversion::convertPoint(cam, cur.at(c, j).x(), cur.at(c, j).y(), x, y);
        vpPixelMeterConversion::convertPoint(cam, tgt.at(c, j).x(), tgt.at(c, j).y(), xd, yd);
      }
      point_.buildFrom(x, y, X.z());
      const vpMatrix Lv = point_.interaction();  // 2 x 6, ViSP's own point interaction matrix
      Eigen::Matrix<double, 2, 6> Lpt;
      for (int i = 0; i < 2; ++i)
        for (int k = 0; k < 6; ++k) Lpt(i, k) = Lv[static_cast<unsigned>(i)][static_cast<unsigned>(k)];
      putRows(c, row, Lpt);
      vpColVector& s = sv_[static_cast<std::size_t>(c)];
      vpColVector& ss = sstarv_[static_cast<std::size_t>(c)];
      s[static_cast<unsigned>(row)] = point_.get_x();
      s[static_cast<unsigned>(row + 1)] = point_.get_y();
      ss[static_cast<unsigned>(row)] = xd;
      ss[static_cast<unsigned>(row + 1)] = yd;
      ++used;
    }
    return used;
  }

 private:
  std::vector<vpCameraParameters> cams_;
  vpFeaturePoint point_;
};

}  // namespace

std::unique_ptr<Controller> makeLearnedJacobianController(const Model& learned, double gain) {
  return std::make_unique<LearnedJacobianController>(learned, gain);
}

std::unique_ptr<Controller> makeCalibratedVispController(const Model& calibrated, double gain) {
  return std::make_unique<CalibratedVispController>(calibrated, gain);
}

Eigen::MatrixXd learnedTaskJacobianFromVisp(const Model& learned, const Eigen::VectorXd& q) {
  LearnedJacobianController ctl(learned, 1.0);
  ctl.use_all = true;
  FeatureTable t;
  t.resize(learned.numCameras(), learned.numFeatures());
  ControlInput in;
  in.q = &q;
  in.current = &t;
  in.target = &t;
  Eigen::VectorXd qdot;
  const std::string why = ctl.step(in, qdot);
  if (!why.empty()) throw std::runtime_error("learnedTaskJacobianFromVisp: " + why);
  return ctl.taskJacobian();
}

double benchControlStepSeconds(const Model& m, const Eigen::VectorXd& q0, int iterations) {
  auto ctl = makeLearnedJacobianController(m, 0.5);
  Workspace ws(m);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0.0, 0.05);
  // Current and target detections: the model's own pixels at two nearby configurations.
  auto pixels = [&](const Eigen::VectorXd& q, FeatureTable& t) {
    t.resize(m.numCameras(), m.numFeatures());
    forward(m, q, ws);
    std::vector<Observation> obs;
    for (int c = 0; c < m.numCameras(); ++c)
      for (int j = 0; j < m.numFeatures(); ++j) {
        Vec2 uv;
        if (project(m, ws, c, j, uv)) obs.push_back({c, j, uv.x(), uv.y()});
      }
    t.fill(obs);
  };
  std::vector<Eigen::VectorXd> qs;
  for (int k = 0; k < 16; ++k) {
    Eigen::VectorXd q = q0;
    for (int i = 0; i < q.size(); ++i) q[i] += N(rng);
    qs.push_back(q);
  }
  FeatureTable cur, tgt;
  pixels(qs[0], cur);
  pixels(q0, tgt);
  ControlInput in;
  in.current = &cur;
  in.target = &tgt;
  Eigen::VectorXd qdot(m.dof());
  in.q = &qs[0];
  ctl->reset(in);
  ctl->step(in, qdot);  // warm up
  const auto t0 = std::chrono::steady_clock::now();
  for (int it = 0; it < iterations; ++it) {
    in.q = &qs[static_cast<std::size_t>(it % 16)];
    ctl->step(in, qdot);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s / std::max(1, iterations);
}

double benchControlStepSeconds(int iterations) {
  SynthOptions o;
  o.robot = "ur5";
  o.cameras = 2;
  o.features = 12;
  o.seed = 5;
  std::mt19937_64 rng(o.seed);
  const Model m = synthModel(o, rng);
  return benchControlStepSeconds(m, synthHome(m, o), iterations);
}

void addVispControllers(ControllerRegistry& r) {
  r.add({"learned-jacobian", "the learned model's feature Jacobian inside ViSP's vpServo", ControllerModel::Learned,
         [](const ControllerContext& c) { return makeLearnedJacobianController(*c.learned, c.gain); }, ""});
  r.add({"calibrated-visp", "classical ViSP IBVS with a calibration (intrinsics, hand-eye, datasheet kinematics)",
         ControllerModel::Calibrated,
         [](const ControllerContext& c) { return makeCalibratedVispController(*c.calibrated, c.gain); }, ""});
  r.add({"durable",
         "learned-jacobian with a change detector: holds, re-learns the changed module online, verifies, resumes",
         ControllerModel::Learned,
         [](const ControllerContext& c) -> std::unique_ptr<Controller> {
           DurableOptions o;
           o.detector.noise_px = std::isfinite(c.noise_px) && c.noise_px > 0 ? c.noise_px : 0.3;
           o.learn.seed = c.seed;
           o.tag_corners = c.tag_corners;
           if (c.learned_ratio >= 1) o.model_ratio = c.learned_ratio;
           const double gain = c.gain;
           return makeDurableController(
               *c.learned, [gain](const Model& m) { return makeLearnedJacobianController(m, gain); }, o);
         },
         ""});
}

}  // namespace dvs::visp
