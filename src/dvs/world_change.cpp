#include "dvs/world_change.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "dvs/model_world.hpp"
#include "dvs/synth.hpp"

namespace dvs {
namespace {

Vec3 randomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> N(0.0, 1.0);
  Vec3 v(N(rng), N(rng), N(rng));
  return v.normalized();
}

double uniform(std::mt19937_64& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

double randomSign(std::mt19937_64& rng) { return std::uniform_int_distribution<int>(0, 1)(rng) ? 1.0 : -1.0; }

}  // namespace

const std::vector<ChangeKind>& allChangeKinds() {
  static const std::vector<ChangeKind> k{ChangeKind::camera_moved, ChangeKind::camera_added,
                                         ChangeKind::camera_refocused, ChangeKind::marker_swapped,
                                         ChangeKind::kinematics_changed};
  return k;
}

std::string toString(ChangeKind k) {
  switch (k) {
    case ChangeKind::camera_moved: return "camera_moved";
    case ChangeKind::camera_added: return "camera_added";
    case ChangeKind::camera_refocused: return "camera_refocused";
    case ChangeKind::marker_swapped: return "marker_swapped";
    case ChangeKind::kinematics_changed: return "kinematics_changed";
  }
  return "?";
}

std::uint64_t changeSeed(std::uint64_t seed, ChangeKind k) {
  return seed * 1000003 + static_cast<std::uint64_t>(k) * 7919 + 11;
}

ChangeKind changeKindFromString(const std::string& s) {
  for (ChangeKind k : allChangeKinds())
    if (s == toString(k)) return k;
  if (s == "bump_camera") return ChangeKind::camera_moved;
  if (s == "add_camera") return ChangeKind::camera_added;
  if (s == "refocus_camera") return ChangeKind::camera_refocused;
  if (s == "swap_marker") return ChangeKind::marker_swapped;
  if (s == "change_kinematics") return ChangeKind::kinematics_changed;
  throw std::invalid_argument("unknown change '" + s +
                              "' (known: camera_moved, camera_added, camera_refocused, marker_swapped, "
                              "kinematics_changed, or bump_camera, add_camera, refocus_camera, swap_marker, "
                              "change_kinematics)");
}

std::string WorldChange::describe() const {
  std::ostringstream s;
  s.precision(3);
  s << toString(kind);
  switch (kind) {
    case ChangeKind::camera_moved:
      s << ": camera " << camera << " by " << 1000 * translation_m.norm() << " mm, "
        << radToDeg(rotation_rad.norm()) << " deg";
      break;
    case ChangeKind::camera_added: s << ": " << new_camera.name; break;
    case ChangeKind::camera_refocused:
      s << ": camera " << camera << " focal x" << focal_scale << ", principal point +(" << principal_shift_px.x()
        << ", " << principal_shift_px.y() << ") px";
      break;
    case ChangeKind::marker_swapped: s << ": " << new_features.cols() << " new features"; break;
    case ChangeKind::kinematics_changed:
      s << ": DH lengths changed by up to " << 1000 * dh_delta.middleCols<2>(1).cwiseAbs().maxCoeff() << " mm";
      break;
  }
  return s.str();
}

Model applyChange(const Model& truth, const WorldChange& c, std::vector<char>& present) {
  if (present.empty()) present.assign(truth.numFeatures(), 1);
  if (static_cast<int>(present.size()) != truth.numFeatures())
    throw std::invalid_argument("applyChange: the presence mask has " + std::to_string(present.size()) +
                                " entries, the model " + std::to_string(truth.numFeatures()) + " features");
  Model m = truth;
  auto checkCamera = [&]() {
    if (c.camera < 0 || c.camera >= m.numCameras())
      throw std::invalid_argument("applyChange: " + toString(c.kind) + ": no camera " + std::to_string(c.camera));
  };
  switch (c.kind) {
    case ChangeKind::camera_moved:
      checkCamera();
      m.cameras[c.camera].extrinsics = bumpedExtrinsics(m.cameras[c.camera].extrinsics, c.translation_m, c.rotation_rad);
      break;
    case ChangeKind::camera_added:
      if (!(c.new_camera.fx > 0 && c.new_camera.fy > 0 && c.new_camera.width > 0 && c.new_camera.height > 0))
        throw std::invalid_argument("applyChange: camera_added: the new camera has no intrinsics or size");
      m.cameras.push_back(c.new_camera);
      break;
    case ChangeKind::camera_refocused:
      checkCamera();
      if (!(c.focal_scale > 0)) throw std::invalid_argument("applyChange: camera_refocused: focal_scale must be > 0");
      m.cameras[c.camera].fx *= c.focal_scale;
      m.cameras[c.camera].fy *= c.focal_scale;
      m.cameras[c.camera].cx += c.principal_shift_px.x();
      m.cameras[c.camera].cy += c.principal_shift_px.y();
      break;
    case ChangeKind::marker_swapped: {
      if (c.new_features.cols() == 0) throw std::invalid_argument("applyChange: marker_swapped: no new features");
      const int old = m.numFeatures();
      m.features.conservativeResize(3, old + c.new_features.cols());
      m.features.rightCols(c.new_features.cols()) = c.new_features;
      std::fill(present.begin(), present.end(), 0);
      present.resize(m.numFeatures(), 1);
      break;
    }
    case ChangeKind::kinematics_changed:
      if (c.dh_delta.rows() != m.dof())
        throw std::invalid_argument("applyChange: kinematics_changed: " + std::to_string(c.dh_delta.rows()) +
                                    " DH rows for " + std::to_string(m.dof()) + " joints");
      m.dh += c.dh_delta;
      m.base += c.base_delta;
      break;
  }
  m.validate();
  return m;
}

WorldChange randomChange(ChangeKind k, const Model& truth, const Eigen::VectorXd& home, std::mt19937_64& rng) {
  WorldChange c;
  c.kind = k;
  Workspace ws(truth);
  forward(truth, home, ws);
  const Vec3 target = ws.p_w.rowwise().mean();
  switch (k) {
    case ChangeKind::camera_moved:
      c.camera = std::uniform_int_distribution<int>(0, truth.numCameras() - 1)(rng);
      c.translation_m = uniform(rng, 0.01, 0.03) * randomDirection(rng);
      c.rotation_rad = degToRad(uniform(rng, 1.0, 3.0)) * randomDirection(rng);
      break;
    case ChangeKind::camera_added: {
      const Camera& c0 = truth.cameras[0];
      Camera n = c0;
      n.name = "cam" + std::to_string(truth.numCameras());
      const double f = uniform(rng, 0.8, 1.2);
      n.fx = c0.fx * f;
      n.fy = c0.fy * f;
      n.cx = 0.5 * n.width + uniform(rng, -0.02, 0.02) * n.width;
      n.cy = 0.5 * n.height + uniform(rng, -0.02, 0.02) * n.height;
      const Vec3 eye0 = poseToIso(c0.extrinsics).inverse().translation();
      const double turn = randomSign(rng) * degToRad(uniform(rng, 40, 80));
      const Vec3 eye = target + rotationFromVector(turn * Vec3::UnitZ()) * (eye0 - target) * f;
      n.extrinsics = lookAtExtrinsics(eye, target, -Vec3::UnitZ());
      c.new_camera = n;
      break;
    }
    case ChangeKind::camera_refocused:
      c.camera = std::uniform_int_distribution<int>(0, truth.numCameras() - 1)(rng);
      c.focal_scale = 1.0 + randomSign(rng) * uniform(rng, 0.03, 0.08);
      {
        const double a = uniform(rng, 0, 2 * M_PI);
        c.principal_shift_px = uniform(rng, 2, 8) * Vec2(std::cos(a), std::sin(a));
      }
      break;
    case ChangeKind::marker_swapped: {
      const Eigen::Matrix3Xd& F = truth.features;
      const Vec3 centroid = F.rowwise().mean();
      const Mat3 R = rotationFromVector(uniform(rng, 0.5, M_PI) * randomDirection(rng));
      const double s = uniform(rng, 0.8, 1.2);
      const Vec3 shift = uniform(rng, 0.01, 0.02) * randomDirection(rng);
      c.new_features.resize(3, F.cols());
      for (int j = 0; j < F.cols(); ++j) c.new_features.col(j) = centroid + shift + s * R * (F.col(j) - centroid);
      break;
    }
    case ChangeKind::kinematics_changed:
      c.dh_delta = Eigen::Matrix<double, Eigen::Dynamic, 4>::Zero(truth.dof(), 4);
      for (int i = 0; i < truth.dof(); ++i)
        for (int a : {1, 2}) c.dh_delta(i, a) = randomSign(rng) * uniform(rng, 0.001, 0.003);
      c.dh_delta(truth.dof() - 1, 1) += uniform(rng, 0.02, 0.04);  // a tool adapter plate
      break;
  }
  return c;
}

}  // namespace dvs
