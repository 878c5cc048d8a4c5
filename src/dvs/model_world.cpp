#include "dvs/model_world.hpp"

#include <stdexcept>

namespace dvs {

ModelWorld::ModelWorld(Model truth, JointLimits limits, Eigen::VectorXd home, const ModelWorldOptions& o)
    : truth_(std::move(truth)), limits_(std::move(limits)), home_(std::move(home)), opt_(o), rng_(o.seed) {
  truth_.validate();
  const int n = truth_.dof();
  if (home_.size() != n) throw std::invalid_argument("ModelWorld: home has " + std::to_string(home_.size()) +
                                                     " joints, the model " + std::to_string(n));
  if (limits_.lower.size() == 0) limits_.lower = Eigen::VectorXd::Constant(n, -2 * M_PI);
  if (limits_.upper.size() == 0) limits_.upper = Eigen::VectorXd::Constant(n, 2 * M_PI);
  if (limits_.max_velocity.size() == 0) limits_.max_velocity = Eigen::VectorXd::Constant(n, 1.0);
  if (limits_.lower.size() != n || limits_.upper.size() != n || limits_.max_velocity.size() != n)
    throw std::invalid_argument("ModelWorld: joint limits must have " + std::to_string(n) + " entries");
  if (!(opt_.noise_px >= 0) || !(opt_.drop_rate >= 0 && opt_.drop_rate < 1))
    throw std::invalid_argument("ModelWorld: noise_px must be >= 0 and drop_rate in [0, 1)");
  ws_.resize(truth_);
  present_.assign(truth_.numFeatures(), 1);
  q_ = home_.cwiseMax(limits_.lower).cwiseMin(limits_.upper);
}

std::vector<CameraInfo> ModelWorld::cameras() const {
  std::vector<CameraInfo> out;
  for (const Camera& c : truth_.cameras) out.push_back({c.name, c.width, c.height});
  return out;
}

bool ModelWorld::setJoints(const Eigen::VectorXd& q) {
  if (q.size() != dof()) throw std::invalid_argument("ModelWorld::setJoints: wrong joint count");
  q_ = q.cwiseMax(limits_.lower).cwiseMin(limits_.upper);
  return true;
}

void ModelWorld::setTruth(const Model& m) {
  m.validate();
  if (m.dof() != truth_.dof() || m.numFeatures() != truth_.numFeatures() || m.numCameras() != truth_.numCameras())
    throw std::invalid_argument("ModelWorld::setTruth: the model's shape changed");
  truth_ = m;
  ws_.resize(truth_);
}

void ModelWorld::change(const WorldChange& c) {
  truth_ = applyChange(truth_, c, present_);
  ws_.resize(truth_);
}

std::vector<Observation> ModelWorld::observe() {
  forward(truth_, q_, ws_);
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<Observation> out;
  for (int c = 0; c < truth_.numCameras(); ++c) {
    const Camera& cam = truth_.cameras[static_cast<std::size_t>(c)];
    for (int j = 0; j < truth_.numFeatures(); ++j) {
      Vec2 uv;
      // Draw the random numbers for every feature so that visibility does not shift the stream.
      const double nu = N(rng_), nv = N(rng_), drop = U(rng_);
      if (!present_[j] || !project(truth_, ws_, c, j, uv)) continue;
      uv += opt_.noise_px * Vec2(nu, nv);
      const double b = opt_.border_px;
      if (uv.x() < b - 0.5 || uv.y() < b - 0.5 || uv.x() > cam.width - 0.5 - b || uv.y() > cam.height - 0.5 - b)
        continue;
      if (drop < opt_.drop_rate) continue;
      out.push_back({c, j, uv.x(), uv.y()});
    }
  }
  return out;
}

bool ModelWorld::image(int camera, Image& out) {
  if (camera < 0 || camera >= truth_.numCameras()) return false;
  const Camera& cam = truth_.cameras[static_cast<std::size_t>(camera)];
  out.width = cam.width;
  out.height = cam.height;
  out.rgb.assign(static_cast<std::size_t>(cam.width * cam.height * 3), 40);
  forward(truth_, q_, ws_);
  for (int j = 0; j < truth_.numFeatures(); ++j) {
    Vec2 uv;
    if (!present_[j] || !project(truth_, ws_, camera, j, uv)) continue;
    const int u0 = static_cast<int>(std::lround(uv.x())), v0 = static_cast<int>(std::lround(uv.y()));
    for (int dv = -2; dv <= 2; ++dv)
      for (int du = -2; du <= 2; ++du) {
        const int u = u0 + du, v = v0 + dv;
        if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) continue;
        std::uint8_t* p = &out.rgb[static_cast<std::size_t>((v * cam.width + u) * 3)];
        p[0] = 230;
        p[1] = 230;
        p[2] = 230;
      }
  }
  return true;
}

Vec6 bumpedExtrinsics(const Vec6& cTw, const Vec3& t_c, const Vec3& r_c) {
  Iso3 delta = Iso3::Identity();
  delta.linear() = rotationFromVector(r_c);
  delta.translation() = t_c;
  return isoToPose(delta.inverse() * poseToIso(cTw));
}

}  // namespace dvs
