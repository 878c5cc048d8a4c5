#include "dvs/live_servo.hpp"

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
  std::string r = s.str();
  if (!r.empty()) r.resize(r.size() - 2);
  return r;
}

LiveServo::LiveServo(const Model& model, const std::vector<Observation>& target, const LiveServoOptions& options)
    : model_(model), o_(options), ws_(model), detector_(model, options.change) {
  model_.validate();
  const int n = model_.dof(), nc = model_.numCameras(), m = model_.numFeatures();
  if (const std::string err = o_.validate(n); !err.empty()) throw std::invalid_argument("servo options: " + err);
  if (o_.max_speed.size() == 0) o_.max_speed = Eigen::VectorXd::Constant(n, 0.5);
  if (o_.max_accel.size() == 0) o_.max_accel = Eigen::VectorXd::Constant(n, 2.0);
  target_.resize(nc, m);
  current_.resize(nc, m);
  target_.fill(target);
  if (target_.count() < o_.min_features)
    throw std::invalid_argument("servo target: " + std::to_string(target_.count()) +
                                " valid detections, at least " + std::to_string(o_.min_features) + " needed");
  const int rows = 2 * nc * m;
  J_.setZero(rows, n);
  e_.setZero(rows);
  JtJ_.setZero(n, n);
  Jte_.setZero(n);
  ldlt_.compute(Eigen::MatrixXd::Identity(n, n));
  Jpix_.setZero(2, n);
  prev_qdot_.setZero(n);
  cmd_.qdot.setZero(n);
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
  const int n = model_.dof(), nc = model_.numCameras(), m = model_.numFeatures();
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

  cmd_.change_event = false;
  if (o_.watch_changes) {
    const bool changed = detector_.add(f.q, f.obs);
    cmd_.change_event = changed && !was_changed_;
    was_changed_ = changed;
  }

  current_.fill(f.obs);
  cmd_.error_px = meanFeatureError(current_, target_, &cmd_.matched);
  if (cmd_.matched < o_.min_features) return refuse("features_lost");

  forward(model_, f.q, ws_);
  int rows = 0;
  Vec2 uv;
  for (int c = 0; c < nc; ++c)
    for (int j = 0; j < m; ++j) {
      if (!current_.valid(c, j) || !target_.valid(c, j)) continue;
      if (!projectWithJointJacobian(model_, ws_, c, j, uv, Jpix_)) continue;  // behind the camera in the model
      J_.middleRows(rows, 2) = Jpix_;
      e_.segment<2>(rows) = current_.at(c, j) - target_.at(c, j);
      rows += 2;
    }
  if (rows < 2 * o_.min_features) return refuse("features_lost");
  const auto J = J_.topRows(rows);
  JtJ_.noalias() = J.transpose() * J;
  JtJ_.diagonal().array() += o_.damping * o_.damping;
  Jte_.noalias() = J.transpose() * e_.head(rows);
  ldlt_.compute(JtJ_);
  cmd_.qdot.noalias() = ldlt_.solve(Jte_);
  cmd_.qdot *= -o_.gain;
  if (!cmd_.qdot.allFinite()) return refuse("nan_command");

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
