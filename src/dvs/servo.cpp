#include "dvs/servo.hpp"
#include "util.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/SVD>


namespace dvs {
using detail::Clock;
using detail::secondsSince;

void FeatureTable::resize(int c, int m) {
  cameras = c;
  features = m;
  seen.assign(static_cast<std::size_t>(c * m), 0);
  uv.assign(static_cast<std::size_t>(c * m), Vec2::Zero());
}

void FeatureTable::fill(const std::vector<Observation>& obs) {
  std::fill(seen.begin(), seen.end(), 0);
  for (const Observation& o : obs) {
    if (o.camera < 0 || o.camera >= cameras || o.feature < 0 || o.feature >= features) continue;
    if (!std::isfinite(o.u) || !std::isfinite(o.v)) continue;
    const std::size_t k = static_cast<std::size_t>(o.camera * features + o.feature);
    seen[k] = 1;
    uv[k] = Vec2(o.u, o.v);
  }
}

int FeatureTable::count() const {
  int n = 0;
  for (char s : seen) n += s != 0;
  return n;
}

double meanFeatureError(const FeatureTable& current, const FeatureTable& target, int* matched) {
  double sum = 0;
  int n = 0;
  const std::size_t N = std::min(current.seen.size(), target.seen.size());
  for (std::size_t k = 0; k < N; ++k) {
    if (!current.seen[k] || !target.seen[k]) continue;
    sum += (current.uv[k] - target.uv[k]).norm();
    ++n;
  }
  if (matched) *matched = n;
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

std::string ServoOptions::validate() const {
  if (!(dt > 0) || !std::isfinite(dt)) return "dt must be > 0";
  if (max_steps < 1) return "max_steps must be >= 1";
  if (!(tolerance_px > 0)) return "tolerance_px must be > 0";
  if (settle_steps < 1) return "settle_steps must be >= 1";
  if (min_features < 1) return "min_features must be >= 1";
  if (stall_steps < 0) return "stall_steps must be >= 0";
  if (!(velocity_scale > 0) || velocity_scale > 1) return "velocity_scale must be in (0, 1]";
  return {};
}

void scaleToVelocityLimits(Eigen::VectorXd& qdot, const Eigen::VectorXd& vmax) {
  if (vmax.size() != qdot.size()) return;
  double s = 1.0;
  for (int i = 0; i < qdot.size(); ++i) {
    const double a = std::abs(qdot[i]);
    if (a > vmax[i] && a > 0) s = std::min(s, vmax[i] / a);
  }
  qdot *= s;
}

std::string toString(StopReason r, const std::string& detail) {
  switch (r) {
    case StopReason::Converged: return "converged";
    case StopReason::StepLimit: return "step_limit";
    case StopReason::FeaturesLost: return "features_lost";
    case StopReason::TargetNotVisible: return "target_not_visible";
    case StopReason::StartNotVisible: return "start_not_visible";
    case StopReason::NanCommand: return "nan_command";
    case StopReason::Controller: return "controller:" + detail;
    case StopReason::Stalled: return "stalled";
    case StopReason::SettledOffTarget: return "settled_off_target";
    case StopReason::UnknownController: return "unknown_controller";
    case StopReason::NoLearnedModel: return "no_learned_model";
    case StopReason::Error: return "error:" + detail;
  }
  return "?";
}

struct ServoTrial::State {
  State(World& w, Controller& c, const ServoOptions& opt) : world(w), controller(c), o(opt) {}
  World& world;
  Controller& controller;
  ServoOptions o;
  Clock::time_point t0 = Clock::now();
  TrialResult r;
  bool done = false;
  int n = 0;
  JointLimits lim;
  Eigen::VectorXd vmax, q, qdot;
  std::vector<CameraInfo> cameras;
  FeatureTable cur, tgt, cmd;
  std::vector<Observation> obs, target, cmd_now;
  bool own_target = false;  ///< the controller servos to pixels other than `target` (a model's prediction)
  int matched = 0, under = 0, since_best = 0, step = 0;
  double err = 0, best = 0, control_seconds = 0;
  ControlInput in;

  /// The stop test looks at what the controller was asked to reach (it cannot see more).
  double settledError() const { return own_target ? meanFeatureError(cur, cmd) : err; }
  void record() {
    r.error_px.push_back(err);
    r.matched.push_back(matched);
    if (o.record_joints) r.q_path.push_back(q);
  }
  void finish(StopReason reason, std::string detail = {}) {
    bool converged = reason == StopReason::Converged;
    if (converged && own_target && !(err < o.tolerance_px)) {
      converged = false;
      reason = StopReason::SettledOffTarget;
    }
    r.converged = converged;
    r.stop_reason = reason;
    r.stop_detail = std::move(detail);
    r.q_final = q;
    r.final_px = err;
    r.seconds = secondsSince(t0);
    done = true;
  }
  void takeRetarget() {
    if (const std::vector<Observation>* re = controller.retarget()) {
      cmd_now = *re;
      cmd.fill(cmd_now);
      own_target = true;
    }
  }
  /// Sizes the tables to the world's cameras and features and fills the targets.
  void sizeTables() {
    cameras = world.cameras();
    const int C = static_cast<int>(cameras.size()), M = world.numFeatures();
    cur.resize(C, M);
    tgt.resize(C, M);
    tgt.fill(target);
    cmd.resize(C, M);
    cmd.fill(cmd_now);
  }
  void observe() {
    obs = world.observe();
    cur.fill(obs);
    err = meanFeatureError(cur, tgt, &matched);
  }
  /// One control step: command, move, observe, record, and the stop tests.
  void stepOnce() {
    qdot.setZero();
    const auto tc = Clock::now();
    const std::string why = controller.step(in, qdot);
    control_seconds += secondsSince(tc);
    r.steps = ++step;
    r.control_us_mean = 1e6 * control_seconds / r.steps;
    if (!why.empty()) return finish(StopReason::Controller, why);
    if (qdot.size() != n || !qdot.allFinite()) return finish(StopReason::NanCommand);
    takeRetarget();
    if (vmax.size() == n) scaleToVelocityLimits(qdot, vmax);
    q += o.dt * qdot;
    if (lim.lower.size() == n && lim.upper.size() == n) q = q.cwiseMax(lim.lower).cwiseMin(lim.upper);
    world.setJoints(q);
    observe();
    record();
    const bool adapting = controller.adapting();
    if (matched < o.min_features && !adapting) return finish(StopReason::FeaturesLost);
    const double e_cmd = settledError();
    under = !adapting && e_cmd < o.tolerance_px ? under + 1 : 0;
    if (adapting) {
      best = e_cmd;
      since_best = 0;
    } else if (!std::isfinite(best) || e_cmd < 0.99 * best) {
      best = e_cmd;
      since_best = 0;
    } else if (o.stall_steps > 0 && ++since_best >= o.stall_steps && under == 0) {
      return finish(StopReason::Stalled);
    }
  }
};

ServoTrial::ServoTrial(World& world, Controller& controller, const Eigen::VectorXd& q_start,
                       const Eigen::VectorXd& q_target, const std::vector<Observation>& target,
                       const ServoOptions& o, const std::vector<Observation>* commanded) {
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument("servo options: " + e);
  s_ = std::make_unique<State>(world, controller, o);
  State& s = *s_;
  s.r.controller = controller.name();
  s.r.q_start = q_start;
  s.r.q_target = q_target;
  s.n = world.dof();
  s.lim = world.limits();
  if (s.lim.max_velocity.size() == s.n) s.vmax = o.velocity_scale * s.lim.max_velocity;
  s.target = target;
  s.own_target = commanded != nullptr;
  s.cmd_now = commanded ? *commanded : target;
  s.sizeTables();

  s.q = q_start;
  world.setJoints(s.q);
  s.observe();
  s.record();
  if (s.tgt.count() < o.min_features) {
    s.finish(StopReason::TargetNotVisible);
    return;
  }
  if (s.matched < o.min_features) {
    s.finish(StopReason::StartNotVisible);
    return;
  }

  ControlInput& in = s.in;
  in.q = &s.q;
  in.current = &s.cur;
  in.target = &s.cmd;
  in.current_obs = &s.obs;
  in.target_obs = &s.cmd_now;
  in.dt = o.dt;
  in.target_q = commanded ? &s.r.q_target : nullptr;
  in.cameras = &s.cameras;
  in.limits = &s.lim;
  controller.reset(in);
  s.takeRetarget();
  // A controller that is re-learning may start without a target it can predict yet.
  if (s.cmd.count() < o.min_features && !controller.adapting()) {
    s.finish(StopReason::TargetNotVisible);
    return;
  }

  s.qdot = Eigen::VectorXd::Zero(s.n);
  s.under = s.settledError() < o.tolerance_px ? 1 : 0;
  s.best = s.settledError();
  if (s.under >= o.settle_steps) s.finish(StopReason::Converged);
}

ServoTrial::~ServoTrial() = default;
ServoTrial::ServoTrial(ServoTrial&&) noexcept = default;
ServoTrial& ServoTrial::operator=(ServoTrial&&) noexcept = default;

void ServoTrial::runUntil(int steps) {
  State& s = *s_;
  while (!s.done && s.step < s.o.max_steps && s.step < steps) {
    s.stepOnce();
    if (!s.done && s.under >= s.o.settle_steps) s.finish(StopReason::Converged);
  }
  if (!s.done && s.step >= s.o.max_steps) s.finish(StopReason::StepLimit);
}

bool ServoTrial::finished() const { return s_->done; }
int ServoTrial::steps() const { return s_->step; }
const TrialResult& ServoTrial::result() const { return s_->r; }

void ServoTrial::worldChanged(const std::vector<Observation>& target) {
  State& s = *s_;
  if (s.done) return;
  s.target = target;
  const bool pixels = !s.own_target;  // a target given as pixels: commanded as the new ones
  if (pixels) s.cmd_now = target;
  s.sizeTables();
  s.world.setJoints(s.q);
  s.observe();
  if (pixels) s.controller.targetChanged(s.in);
  s.r.error_px.back() = s.err;
  s.r.matched.back() = s.matched;
  const bool adapting = s.controller.adapting();
  if (s.matched < s.o.min_features && !adapting) return s.finish(StopReason::FeaturesLost);
  const double e_cmd = s.settledError();
  s.under = !adapting && e_cmd < s.o.tolerance_px ? s.under : 0;
  s.best = e_cmd;
  s.since_best = 0;
}

TrialResult runServoTrial(World& world, Controller& controller, const Eigen::VectorXd& q_start,
                          const Eigen::VectorXd& q_target, const std::vector<Observation>& target,
                          const ServoOptions& o, const std::vector<Observation>* commanded) {
  ServoTrial t(world, controller, q_start, q_target, target, o, commanded);
  t.runUntil(o.max_steps);
  return t.result();
}

std::vector<Observation> predictedObservations(const Model& m, const Eigen::VectorXd& q,
                                               const std::vector<Observation>& like) {
  Workspace ws(m);
  forward(m, q, ws);
  std::vector<Observation> out;
  for (const Observation& o : like) {
    if (o.camera < 0 || o.camera >= m.numCameras() || o.feature < 0 || o.feature >= m.numFeatures()) continue;
    Vec2 uv;
    if (project(m, ws, o.camera, o.feature, uv)) out.push_back({o.camera, o.feature, uv.x(), uv.y()});
  }
  return out;
}

std::vector<Observation> predictedInImage(const Model& m, const Eigen::VectorXd& q, const std::vector<Observation>& like) {
  std::vector<Observation> out = predictedObservations(m, q, like);
  out.erase(std::remove_if(out.begin(), out.end(),
                           [&](const Observation& o) { return !insideImage(m.cameras[static_cast<std::size_t>(o.camera)], o.u, o.v); }),
            out.end());
  return out;
}

bool sampleVisibleConfiguration(World& world, const Eigen::VectorXd& center, double sigma_rad, int min_visible,
                                std::mt19937_64& rng, Eigen::VectorXd& q, std::vector<Observation>& obs,
                                int attempts) {
  const JointLimits lim = world.limits();
  const int n = world.dof();
  const int C = static_cast<int>(world.cameras().size());
  std::normal_distribution<double> N(0.0, sigma_rad);
  std::vector<int> per_camera(static_cast<std::size_t>(C));
  for (int a = 0; a < attempts; ++a) {
    q = center;
    for (int i = 0; i < n; ++i) q[i] += N(rng);
    if (lim.lower.size() == n && lim.upper.size() == n) {
      const Eigen::VectorXd margin = 0.05 * (lim.upper - lim.lower);
      q = q.cwiseMax(lim.lower + margin).cwiseMin(lim.upper - margin);
    }
    const bool free = world.setJoints(q);
    if (!free) continue;
    obs = world.observe();
    std::fill(per_camera.begin(), per_camera.end(), 0);
    for (const Observation& o : obs)
      if (o.camera >= 0 && o.camera < C) ++per_camera[static_cast<std::size_t>(o.camera)];
    bool ok = true;
    for (int c : per_camera) ok = ok && c >= min_visible;
    if (ok) return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------
namespace {

class BroydenController final : public Controller {
 public:
  BroydenController(int dof, double gain, double probe) : n_(dof), gain_(gain), probe_(probe) {}
  std::string name() const override { return "broyden"; }
  /// A new target image: start again from probing, as for a new trial.
  void targetChanged(const ControlInput& in) override { reset(in); }
  void reset(const ControlInput& in) override {
    const FeatureTable& t = *in.target;
    rows_.clear();
    for (int c = 0; c < t.cameras; ++c)
      for (int j = 0; j < t.features; ++j)
        if (t.valid(c, j)) rows_.push_back(c * t.features + j);
    const int k = 2 * static_cast<int>(rows_.size());
    J_.setZero(k, n_);
    s_.resize(k);
    s_prev_.resize(k);
    sstar_.resize(k);
    mask_.resize(k);
    mask_prev_.resize(k);
    for (std::size_t r = 0; r < rows_.size(); ++r) sstar_.segment<2>(2 * r) = t.uv[static_cast<std::size_t>(rows_[r])];
    probe_index_ = 0;
    best_err_ = std::numeric_limits<double>::infinity();
    stall_ = 0;
  }
  std::string step(const ControlInput& in, Eigen::VectorXd& qdot) override {
    const FeatureTable& cur = *in.current;
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      const std::size_t k = static_cast<std::size_t>(rows_[r]);
      const bool v = cur.seen[k] != 0;
      mask_.segment<2>(2 * r).setConstant(v ? 1.0 : 0.0);
      s_.segment<2>(2 * r) = v ? cur.uv[k] : Vec2::Zero();
    }
    const Eigen::VectorXd& q = *in.q;
    qdot.setZero(n_);
    if (probe_index_ > 0) {
      const Eigen::VectorXd dq = q - q_prev_;
      const Eigen::VectorXd both = mask_.cwiseProduct(mask_prev_);
      const Eigen::VectorXd ds = (s_ - s_prev_).cwiseProduct(both);
      if (probe_index_ <= n_) {
        const int i = probe_index_ - 1;
        if (std::abs(dq[i]) < 1e-9) return "probe_blocked";
        J_.col(i) = ds / dq[i];
      } else if (dq.norm() > kMinUpdateStep) {
        // Near the goal the moves shrink to the size of the pixel noise's effect: updating then
        // would fit the noise and spoil J, so small moves leave J as it is.
        const Eigen::VectorXd resid = (ds - J_ * dq).cwiseProduct(both);
        J_ += resid * dq.transpose() / dq.squaredNorm();
      }
    }
    s_prev_ = s_;
    mask_prev_ = mask_;
    q_prev_ = q;
    if (probe_index_ < n_) {
      qdot[probe_index_] = (probe_index_ % 2 ? -probe_ : probe_) / in.dt;
      ++probe_index_;
      return {};
    }
    probe_index_ = n_ + 1;
    const Eigen::MatrixXd Jm = mask_.asDiagonal() * J_;
    const Eigen::VectorXd e = (s_ - sstar_).cwiseProduct(mask_);
    // A rank-one-updated J can settle on a wrong estimate and stall: when the error has not
    // dropped by 2% in kStallSteps steps, probe again (re-initialise J).
    const double err = e.norm();
    if (err < 0.98 * best_err_) {
      best_err_ = err;
      stall_ = 0;
    } else if (++stall_ >= kStallSteps) {
      stall_ = 0;
      best_err_ = err;
      probe_index_ = 1;
      qdot[0] = probe_ / in.dt;
      return {};
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(Jm, Eigen::ComputeThinU | Eigen::ComputeThinV);
    if (svd.singularValues().size() == 0 || svd.singularValues()[0] < 1e-9) return "singular_jacobian";
    svd.setThreshold(1e-6);
    qdot = -gain_ * svd.solve(e);
    return {};
  }

 private:
  int n_;
  double gain_, probe_;
  std::vector<int> rows_;
  Eigen::MatrixXd J_;
  Eigen::VectorXd s_, s_prev_, sstar_, mask_, mask_prev_, q_prev_;
  int probe_index_ = 0;
  static constexpr double kMinUpdateStep = 2e-3;  ///< radians
  static constexpr int kStallSteps = 10;
  double best_err_ = std::numeric_limits<double>::infinity();
  int stall_ = 0;
};

}  // namespace

std::unique_ptr<Controller> makeBroydenController(int dof, double gain, double probe_rad) {
  return std::make_unique<BroydenController>(dof, gain, probe_rad);
}

}  // namespace dvs
