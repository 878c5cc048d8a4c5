#include "dvs/adapt.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "util.hpp"

namespace dvs {

ChangeDetector::ChangeDetector(const Model& m, const ChangeDetectorOptions& o)
    : model_(m), o_(o), ws_(m) {
  if (o.window < 1) throw std::invalid_argument("ChangeDetector: window must be at least 1");
  const auto cams = static_cast<std::size_t>(m.numCameras());
  history_.assign(cams, Ring<double>(o.window));
  median_.assign(cams, std::numeric_limits<double>::quiet_NaN());
  new_camera_ = Ring<char>(o.window);
  new_features_ = Ring<char>(o.window);
  frame_.resize(cams);
  for (auto& f : frame_) f.reserve(static_cast<std::size_t>(m.numFeatures()));
  sorted_.reserve(static_cast<std::size_t>(o.window));
  last_.resize(cams);
}

bool ChangeDetector::add(const Eigen::VectorXd& q, const std::vector<Observation>& obs) {
  forward(model_, q, ws_);
  for (auto& f : frame_) f.clear();
  bool unknown_camera = false, unknown_feature = false;
  for (const Observation& ob : obs) {
    if (ob.camera < 0 || ob.feature < 0) continue;
    if (ob.camera >= model_.numCameras()) {
      unknown_camera = true;
      continue;
    }
    if (ob.feature >= model_.numFeatures()) {
      unknown_feature = true;
      continue;
    }
    Vec2 uv;
    frame_[ob.camera].push_back(project(model_, ws_, ob.camera, ob.feature, uv)
                                    ? std::hypot(uv.x() - ob.u, uv.y() - ob.v)
                                    : 1e3);  // behind the camera: certainly wrong
  }
  std::fill(last_.begin(), last_.end(), std::numeric_limits<double>::quiet_NaN());
  for (int c = 0; c < model_.numCameras(); ++c) {
    std::vector<double>& e = frame_[c];
    if (e.size() < 3) continue;  // a camera that (nearly) saw nothing keeps its history
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    last_[c] = e[e.size() / 2];
    Ring<double>& h = history_[c];
    h.pushBack() = last_[c];
    sorted_.assign(h.begin(), h.end());
    std::nth_element(sorted_.begin(), sorted_.begin() + h.size() / 2, sorted_.end());
    median_[c] = sorted_[static_cast<std::size_t>(h.size() / 2)];
  }
  new_camera_.pushBack() = unknown_camera;
  new_features_.pushBack() = unknown_feature;
  return std::any_of(median_.begin(), median_.end(), [&](double e) { return above(e); }) || newCamera() ||
         newFeatures();
}

bool ChangeDetector::frameSuspect() const {
  return frameNewCamera() || frameNewFeatures() ||
         std::any_of(last_.begin(), last_.end(), [&](double e) { return above(e); });
}

bool ChangeDetector::everySeeingCameraChanged() const {  // no camera sees and stayed right
  return std::none_of(median_.begin(), median_.end(), [&](double e) { return std::isfinite(e) && !above(e); });
}

bool ChangeDetector::most(const Ring<char>& w) const {
  return 2 * std::count(w.begin(), w.end(), 1) > o_.window;
}

bool ChangeDetector::newCamera() const { return most(new_camera_); }

bool ChangeDetector::newFeatures() const { return most(new_features_); }

double ChangeDetector::threshold() const { return std::max(o_.min_px, o_.factor * o_.noise_px); }

std::vector<int> ChangeDetector::changedCameras() const {
  std::vector<int> out;
  for (int c = 0; c < static_cast<int>(median_.size()); ++c)
    if (above(median_[c])) out.push_back(c);
  return out;
}

RefitModules ChangeDetector::suggestion() const {
  RefitModules r;
  const std::vector<int> changed = changedCameras();
  if (changed.empty() || newFeatures()) return r;  // new features: refit() learns them from the data
  if (everySeeingCameraChanged()) r.structure = true;
  else r.cameras = changed;
  return r;
}

std::string ChangeDetector::describe() const {
  std::ostringstream s;
  s.precision(3);
  const std::vector<int> changed = changedCameras();
  std::vector<std::string> parts;
  if (!changed.empty()) {
    s << "changed:";
    for (int c : changed) s << " " << model_.cameras[c].name << " (" << median_[c] << " px)";
    parts.push_back(s.str());
  }
  const RefitModules r = suggestion();
  // what the frames tell so far; which of the candidates it is, the refit's fits tell
  if (!r.cameras.empty()) parts.push_back("re-learn those cameras (their pose, or pose and intrinsics)");
  if (r.structure) parts.push_back("every camera disagrees: re-learn the structure or the kinematics");
  if (newCamera()) parts.push_back("a new camera: learn it");
  if (newFeatures()) parts.push_back("new features (a new marker): learn them");
  if (parts.empty()) return "no change";
  return detail::joined(parts, "; ");
}

}  // namespace dvs
