#include "dvs/synth.hpp"

#include <fstream>

#include "dvs/robot.hpp"
#include "dvs/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dvs {
namespace {

Vec3 randomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v(n(rng), n(rng), n(rng));
  return v.normalized();
}

}  // namespace

Vec6 lookAtExtrinsics(const Vec3& eye, const Vec3& target, const Vec3& up_hint) {
  const Vec3 z = (target - eye).normalized();
  Vec3 x = z.cross(up_hint);
  if (x.norm() < 1e-6) x = z.cross(Vec3::UnitX());
  x.normalize();
  const Vec3 y = z.cross(x);  // points "down" when up_hint is up
  Mat3 wRc;
  wRc.col(0) = x;
  wRc.col(1) = y;
  wRc.col(2) = z;
  Iso3 wTc = Iso3::Identity();
  wTc.linear() = wRc;
  wTc.translation() = eye;
  return isoToPose(wTc.inverse());
}

DhTable namedRobotDh(const std::string& name) {
  // the published tables live once, as data, in scenarios/robots/NAME.yaml
  if (name.empty() || name.find('/') != std::string::npos || name.rfind("random", 0) == 0)
    throw std::invalid_argument("unknown robot '" + name + "' (known: ur5, xarm6, baxter, random, random7)");
  const std::string path = dataDir() + "/robots/" + name + ".yaml";
  if (!std::ifstream(path))
    throw std::invalid_argument("unknown robot '" + name + "' (known: ur5, xarm6, baxter, random, random7; no " + path +
                                ")");
  return loadRobot(path).dh_nominal;
}

Eigen::VectorXd synthHome(const Model& truth, const SynthOptions& o) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(truth.dof());
  if (o.robot == "ur5") q << 0, -1.9, 1.9, -1.6, -1.57, 0;
  else if (o.robot == "xarm6") q << 0, 0.2, -0.6, 0, 1.0, 0;
  else if (o.robot == "baxter") q << 0, -0.55, 0, 1.3, 0, 0.8, 0;
  else {
    // random robots: a fixed, generic configuration away from the zero singularities
    for (int i = 0; i < q.size(); ++i) q[i] = 0.4 * std::sin(1.7 * i + 0.3);
  }
  return q;
}

Model synthModel(const SynthOptions& o, std::mt19937_64& rng) {
  if (o.cameras < 1 || o.cameras > 4) throw std::invalid_argument("cameras must be 1..4");
  if (o.features < 1 || o.features > 64) throw std::invalid_argument("features must be 1..64");
  if (o.marker_cube && o.features != 12) throw std::invalid_argument("a marker cube has 12 features");
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Model m;
  if (o.robot == "random" || o.robot == "random6" || o.robot == "random7") {
    const int n = o.robot == "random7" ? 7 : 6;
    m.dh.resize(n, 4);
    for (int i = 0; i < n; ++i) {
      const double alpha = (std::uniform_int_distribution<int>(0, 3)(rng) - 1.5) > 0 ? M_PI / 2 : -M_PI / 2;
      m.dh(i, 0) = 0.3 * U(rng);
      m.dh(i, 1) = i == 0 ? 0.2 + 0.1 * U(rng) : 0.15 * U(rng);
      m.dh(i, 2) = (i == 1 || i == 2) ? 0.3 + 0.1 * U(rng) : 0.1 * U(rng);
      m.dh(i, 3) = alpha + 0.3 * U(rng);
    }
  } else {
    m.dh = namedRobotDh(o.robot);
  }
  m.base = Vec6::Zero();
  // features
  m.features.resize(3, o.features);
  if (o.marker_cube) {
    // three faces (+x, +y, +z) of a cube of side 2*spread centred `spread` in front of the flange
    const double s = o.feature_spread, t = 0.8 * s;
    const Vec3 centre(0, 0, s + 0.01);
    const Vec3 n[3] = {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ()};
    for (int f = 0; f < 3; ++f) {
      const Vec3 a = n[(f + 1) % 3], b = n[(f + 2) % 3];
      const double cu[4] = {-1, 1, 1, -1}, cv[4] = {-1, -1, 1, 1};
      for (int k = 0; k < 4; ++k) m.features.col(4 * f + k) = centre + s * n[f] + t * (cu[k] * a + cv[k] * b);
    }
  } else if (o.planar) {
    // a square grid of points (the corners of a tag when 4) in a plane tilted from the flange
    const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(o.features))));
    const Mat3 tilt = rotationFromVector(Vec3(0.5, 0.3, 0));
    for (int j = 0; j < o.features; ++j) {
      const double x = side > 1 ? 2.0 * (j % side) / (side - 1) - 1 : 0, y = side > 1 ? 2.0 * (j / side) / (side - 1) - 1 : 0;
      m.features.col(j) = Vec3(0, 0, 0.05) + tilt * Vec3(o.feature_spread * x, o.feature_spread * y, 0);
    }
  } else {
    for (int j = 0; j < o.features; ++j)
      m.features.col(j) = Vec3(o.feature_spread * U(rng), o.feature_spread * U(rng),
                               0.05 + o.feature_spread * U(rng));
  }
  // cameras: look at the centre of the babbled feature cloud from around the workspace
  SynthOptions tmp = o;
  const Eigen::VectorXd home = synthHome(m, tmp);
  Workspace ws(m);
  std::normal_distribution<double> N(0.0, 1.0);
  Eigen::Matrix3Xd pts(3, 200);
  for (int k = 0; k < pts.cols(); ++k) {
    Eigen::VectorXd q = home;
    for (int i = 0; i < q.size(); ++i) q[i] += o.babble_rad * N(rng);
    forward(m, q, ws);
    pts.col(k) = ws.p_w.rowwise().mean();
  }
  const Vec3 centre = pts.rowwise().mean();
  const double radius = std::sqrt((pts.colwise() - centre).colwise().squaredNorm().mean());
  for (int c = 0; c < o.cameras; ++c) {
    Camera cam;
    cam.name = "cam" + std::to_string(c);
    cam.width = o.width;
    cam.height = o.height;
    double fs = o.focal_scale;
    if (o.random_focal) fs = std::uniform_real_distribution<double>(0.8, 3.0)(rng);
    cam.fx = fs * o.width * (1.0 + 0.01 * U(rng));
    cam.fy = cam.fx * (1.0 + 0.005 * U(rng));
    cam.cx = 0.5 * o.width + 0.02 * o.width * U(rng);
    cam.cy = 0.5 * o.height + 0.02 * o.height * U(rng);
    cam.distortion = o.distortion;
    // distance so that ~2.5 radii of motion fill ~70% of the smaller image side
    const double dist = 2.5 * radius * cam.fx / (0.7 * std::min(o.width, o.height)) + 0.2;
    const double az = 2.0 * M_PI * c / o.cameras + 0.6 * U(rng) + 0.5;
    const double el = 0.35 + 0.25 * U(rng);
    const Vec3 dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const Vec3 target = centre + 0.05 * radius * Vec3(U(rng), U(rng), U(rng));
    cam.extrinsics = lookAtExtrinsics(centre + dist * dir, target, -Vec3::UnitZ());
    m.cameras.push_back(cam);
  }
  return m;
}

Dataset synthHeldOut(const Model& truth, const Eigen::VectorXd& home, const SynthOptions& o, int samples,
                     std::mt19937_64& rng, const std::vector<char>& present) {
  SynthOptions clean = o;
  clean.outlier_rate = 0;
  return synthDataset(truth, home, clean, samples, rng, present);
}

Dataset synthDataset(const Model& truth, const Eigen::VectorXd& home, const SynthOptions& o, int samples,
                     std::mt19937_64& rng, const std::vector<char>& present) {
  if (!present.empty() && static_cast<int>(present.size()) != truth.numFeatures())
    throw std::invalid_argument("synthDataset: the presence mask has " + std::to_string(present.size()) +
                                " entries, the model " + std::to_string(truth.numFeatures()) + " features");
  Dataset d;
  d.dof = truth.dof();
  d.features = truth.numFeatures();
  for (const Camera& c : truth.cameras) d.cameras.push_back({c.name, c.width, c.height});
  // the corners of the tags: each face of a marker cube (a swapped marker's after the old
  // one's), a single planar tag (its grid numbers the corners row by row)
  if (o.marker_cube)
    d.squares = tagCornerSquares(truth.numFeatures());
  else if (o.planar && truth.numFeatures() == 4)
    d.squares.push_back({0, 1, 3, 2});
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  // feature normals: cube faces for a marker, random directions otherwise (self-occlusion)
  std::vector<Vec3> normals(truth.numFeatures());
  std::mt19937_64 nrng(o.seed * 7919 + 17);
  for (int j = 0; j < truth.numFeatures(); ++j)
    normals[j] = o.marker_cube ? Vec3::Unit((j / 4) % 3) : o.planar ? Vec3(rotationFromVector(Vec3(0.5, 0.3, 0)) * Vec3::UnitZ()) : randomUnit(nrng);
  const double visible_cos = o.marker_cube ? 0.15 : -0.5;
  const int wanted = present.empty() ? truth.numFeatures() : static_cast<int>(std::count(present.begin(), present.end(), 1));
  Workspace ws(truth);
  long long attempts = 0;  // 100 * samples overflows an int beyond 21 million samples
  while (static_cast<int>(d.samples.size()) < samples) {
    if (++attempts > 100LL * samples + 1000)
      throw std::runtime_error(o.seen_only ? "synth: too few babbled samples see enough of the features (seen_only)"
                                           : "synth: could not place the features in front of the cameras");
    Sample s;
    s.q = home;
    for (int i = 0; i < s.q.size(); ++i) s.q[i] += o.babble_rad * N(rng);
    forward(truth, s.q, ws);
    const Mat3 wRe = endEffector(ws).linear();
    bool in_front = true;
    for (int c = 0; c < truth.numCameras() && in_front; ++c)
      for (int j = 0; j < truth.numFeatures(); ++j) {
        Vec2 uv;
        if (!present.empty() && !present[j]) continue;
        if (!project(truth, ws, c, j, uv)) { in_front = false; break; }
      }
    if (!in_front) continue;
    const bool empty = U01(rng) < o.empty_rate;
    for (int c = 0; c < truth.numCameras(); ++c) {
      const Camera& cam = truth.cameras[c];
      const Vec3 eye = ws.cTw[c].inverse().translation();
      for (int j = 0; j < truth.numFeatures(); ++j) {
        Vec2 uv;
        project(truth, ws, c, j, uv);
        const Vec3 to_cam = (eye - ws.p_w.col(j)).normalized();
        const bool facing = (wRe * normals[j]).dot(to_cam) > visible_cos;
        const double nu = o.noise_px * N(rng), nv = o.noise_px * N(rng);
        const double drop = U01(rng), outl = U01(rng);
        if (empty || !facing || drop < o.drop_rate || (!present.empty() && !present[j])) continue;
        Observation ob{c, j, uv.x() + nu, uv.y() + nv};
        if (outl < o.outlier_rate) {
          // a wrong detection: somewhere else on the marker's neighbourhood or the image
          ob.u = uv.x() + (U01(rng) < 0.5 ? 1 : -1) * (8 + 60 * U01(rng));
          ob.v = uv.y() + (U01(rng) < 0.5 ? 1 : -1) * (8 + 60 * U01(rng));
        }
        if (o.round_px > 0) {
          ob.u = std::round(ob.u / o.round_px) * o.round_px;
          ob.v = std::round(ob.v / o.round_px) * o.round_px;
        }
        if (ob.u < -0.5 || ob.v < -0.5 || ob.u > cam.width - 0.5 || ob.v > cam.height - 0.5) continue;
        s.obs.push_back(ob);
      }
    }
    if (o.seen_only && !empty && !enoughDetections(s, wanted)) continue;
    d.samples.push_back(std::move(s));
  }
  return d;
}

}  // namespace dvs
