#include "dvs/live_servo.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace dvs {
namespace {

/// The largest s in [0, 1] with |s * v_i| <= limit_i for every i.
double scaleFor(const Eigen::VectorXd& v, const Eigen::VectorXd& limit, double factor) {
  double s = 1.0;
  for (int i = 0; i < v.size(); ++i) {
    const double a = std::abs(v[i]), l = limit[i] * factor;
    if (a > l) s = std::min(s, l / a);
  }
  return s;
}

}  // namespace

std::string LiveServoOptions::validate(int dof) const {
  std::ostringstream s;
  if (!(gain > 0) || !std::isfinite(gain)) s << "gain must be > 0; ";
  if (!(damping >= 0) || !std::isfinite(damping)) s << "damping must be >= 0; ";
  if (max_speed.size() != 0 && max_speed.size() != dof) s << "max_speed needs " << dof << " entries; ";
  if (max_accel.size() != 0 && max_accel.size() != dof) s << "max_accel needs " << dof << " entries; ";
  if (max_speed.size() && !(max_speed.array() > 0).all()) s << "max_speed must be > 0; ";
  if (max_accel.size() && !(max_accel.array() > 0).all()) s << "max_accel must be > 0; ";
  if (!(period > 0)) s << "period must be > 0; ";
  if (!(max_age >= 0)) s << "max_age must be >= 0; ";
  if (min_features < 1) s << "min_features must be >= 1; ";
  if (!(tolerance_px > 0)) s << "tolerance_px must be > 0; ";
  if (new_features < 0) s << "new_features must be >= 0; ";
  for (const CameraInfo& c : new_cameras)
    if (c.name.empty() || c.width <= 0 || c.height <= 0) s << "a new camera needs a name and an image size; ";
  std::string r = s.str();
  if (!r.empty()) r.resize(r.size() - 2);
  return r;
}

LiveServo::LiveServo(const Model& model, const std::vector<Observation>& target, const LiveServoOptions& options,
                     std::unique_ptr<Controller> law, const Eigen::VectorXd& target_q)
    : model_(model), o_(options), law_(std::move(law)), target_obs_(target), target_q_(target_q),
      detector_(model, options.change) {
  model_.validate();
  const int n = model_.dof(), nc = model_.numCameras(), m = model_.numFeatures();
  if (const std::string err = o_.validate(n); !err.empty()) throw std::invalid_argument("servo options: " + err);
  if (o_.max_speed.size() == 0) o_.max_speed = Eigen::VectorXd::Constant(n, 0.5);
  if (o_.max_accel.size() == 0) o_.max_accel = Eigen::VectorXd::Constant(n, 2.0);
  if (!law_) law_ = makeDlsController(model_, o_.gain, o_.damping, o_.min_features);
  learns_ = law_->model() != nullptr;
  if ((!o_.new_cameras.empty() || o_.new_features > 0) && !learns_)
    throw std::invalid_argument("servo options: cameras or features the model lacks need a re-learning controller (" +
                                law_->name() + " is not one)");
  if (target_q_.size() != 0 && target_q_.size() != n)
    throw std::invalid_argument("servo target: " + std::to_string(target_q_.size()) + " joints, the model has " +
                                std::to_string(n));
  target_.resize(nc, m);
  current_.resize(nc, m);
  target_.fill(target_obs_);
  if (target_.count() < o_.min_features)
    throw std::invalid_argument("servo target: " + std::to_string(target_.count()) +
                                " valid detections, at least " + std::to_string(o_.min_features) + " needed");
  for (const Camera& c : model_.cameras) cameras_.push_back({c.name, c.width, c.height});
  prev_qdot_.setZero(n);
  cmd_.qdot.setZero(n);
  in_.current = &current_;
  in_.target = &target_;
  in_.target_obs = &target_obs_;
  in_.target_q = target_q_.size() ? &target_q_ : nullptr;
  in_.cameras = &cameras_;
}

void LiveServo::grow(const std::vector<Observation>& obs) {
  const int nc = model_.numCameras() + static_cast<int>(o_.new_cameras.size());
  const int m = model_.numFeatures() + o_.new_features;
  int C = current_.cameras, M = current_.features;
  for (const Observation& o : obs) {  // (step() refuses a frame beyond nc and m before)
    C = std::max(C, std::min(o.camera + 1, nc));
    M = std::max(M, std::min(o.feature + 1, m));
  }
  if (C == current_.cameras && M == current_.features) return;
  current_.resize(C, M);
  target_.resize(C, M);
  target_.fill(target_obs_);
  for (int c = static_cast<int>(cameras_.size()); c < C; ++c)
    cameras_.push_back(o_.new_cameras[static_cast<std::size_t>(c - model_.numCameras())]);
}

const LiveCommand& LiveServo::refuse(const char* reason) {
  cmd_.qdot.setZero();
  cmd_.stop = true;
  cmd_.reason = reason;
  cmd_.converged = false;
  cmd_.limited = false;
  cmd_.change_event = false;
  prev_qdot_.setZero();
  return cmd_;
}

const LiveCommand& LiveServo::stop(double t, const char* reason) {
  cmd_.frame = next_frame_++;
  cmd_.t = t;
  cmd_.error_px = std::numeric_limits<double>::quiet_NaN();
  cmd_.matched = 0;
  return refuse(reason);  // the time base stays: the next frame must still come after the last one
}

const LiveCommand& LiveServo::step(const LiveFrame& f, double now) {
  cmd_.frame = next_frame_++;
  cmd_.t = f.t;
  cmd_.error_px = std::numeric_limits<double>::quiet_NaN();
  cmd_.matched = 0;
  const int n = model_.dof();
  const int nc = model_.numCameras() + static_cast<int>(o_.new_cameras.size());
  const int m = model_.numFeatures() + o_.new_features;
  if (f.q.size() != n) return refuse("bad_frame");
  if (!std::isfinite(f.t) || !f.q.allFinite()) return refuse("nan_input");
  for (const Observation& o : f.obs) {
    if (!std::isfinite(o.u) || !std::isfinite(o.v)) return refuse("nan_input");
    if (o.camera < 0 || o.camera >= nc || o.feature < 0 || o.feature >= m) return refuse("bad_frame");
  }
  if (have_prev_ && !(f.t > prev_t_)) return refuse("out_of_order");
  if (o_.max_age > 0 && now - f.t > o_.max_age) return refuse("stale");
  const double dt = have_prev_ ? f.t - prev_t_ : o_.period;
  have_prev_ = true;
  prev_t_ = f.t;
  if (!halted_.empty()) return refuse(halted_.c_str());

  cmd_.change_event = false;
  if (o_.watch_changes && !learns_) {  // a re-learning controller watches with its own detector
    const bool changed = detector_.add(f.q, f.obs);
    cmd_.change_event = changed && !was_changed_;
    was_changed_ = changed;
  }

  if (learns_) grow(f.obs);
  current_.fill(f.obs);
  cmd_.error_px = meanFeatureError(current_, target_, &cmd_.matched);
  // a re-learning controller sees every frame (its detector needs them), and holds still itself
  if (!learns_ && cmd_.matched < o_.min_features) return refuse("features_lost");

  in_.q = &f.q;
  in_.current_obs = &f.obs;
  in_.dt = dt;
  if (!started_) {
    law_->reset(in_);
    started_ = true;
  }
  const std::string why = law_->step(in_, cmd_.qdot);
  if (learns_) {
    if (const std::vector<Observation>* re = law_->retarget()) {  // the target predicted by a new model
      target_obs_ = *re;
      grow(target_obs_);
      target_.fill(target_obs_);
      cmd_.error_px = meanFeatureError(current_, target_, &cmd_.matched);
    }
  }
  if (!why.empty()) {
    // the fixed reasons of the default law as literals (no allocation); others kept
    const char* r = why == "features_lost" ? "features_lost" : why == "nan_command" ? "nan_command" : nullptr;
    if (!r) {
      // a re-learning controller's own stop (a change it cannot explain, the marker gone)
      // holds; the law's stops of one frame do not
      std::string& keep = learns_ ? halted_ : reason_;
      keep = why;
      r = keep.c_str();
    }
    return refuse(r);
  }
  if (learns_ && cmd_.matched < o_.min_features && !law_->adapting()) return refuse("features_lost");
  if (cmd_.qdot.size() != n || !cmd_.qdot.allFinite()) return refuse("nan_command");
  // speed, then acceleration, each scaling its whole vector
  cmd_.limited = false;
  const double s = scaleFor(cmd_.qdot, o_.max_speed, 1.0);
  if (s < 1) {
    cmd_.qdot *= s;
    cmd_.limited = true;
  }
  cmd_.qdot -= prev_qdot_;  // now the change
  const double a = scaleFor(cmd_.qdot, o_.max_accel, dt);
  if (a < 1) {
    cmd_.qdot *= a;
    cmd_.limited = true;
  }
  cmd_.qdot += prev_qdot_;
  prev_qdot_ = cmd_.qdot;
  cmd_.stop = false;
  cmd_.reason = "";
  cmd_.converged = cmd_.error_px < o_.tolerance_px;
  return cmd_;
}

}  // namespace dvs
