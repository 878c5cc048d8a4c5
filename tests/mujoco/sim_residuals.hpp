// What a simulated world detects against what a model predicts: shared by the MuJoCo world
// tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "dvs/model.hpp"
#include "dvs/world.hpp"

namespace dvs::sim::test {

using Recording = std::vector<std::pair<Eigen::VectorXd, std::vector<Observation>>>;

struct Residuals {
  int count = 0;
  double mean = 0, median = 0, signed_u = 0, signed_v = 0;
  /// the mean error outward from the predicted centre of the corner's tag (features 4k..4k+3
  /// are tag k's corners), over the corners whose tag's 4 corners m projects: a tag drawn
  /// larger or smaller than the model's reads here, and not in signed_u / signed_v
  double outward = 0;
  int outward_count = 0;
};

/// Pixel distances between each observation and m's prediction (1000 px when m cannot
/// project it); `camera` >= 0 keeps that camera's observations only.
inline Residuals residuals(const Model& m, const Recording& data, int camera = -1) {
  Workspace ws(m);
  std::vector<double> e;
  Residuals r;
  for (const auto& [q, obs] : data) {
    forward(m, q, ws);
    for (const Observation& o : obs) {
      if (o.camera < m.numCameras() && 4 * (o.feature / 4) + 3 < m.numFeatures()) {
        Vec2 centre = Vec2::Zero(), uv, corner;
        bool all = project(m, ws, o.camera, o.feature, corner);
        for (int k = 4 * (o.feature / 4); all && k < 4 * (o.feature / 4) + 4; ++k)
          if ((all = project(m, ws, o.camera, k, uv))) centre += uv / 4;
        if (all && (corner - centre).norm() > 0) {
          r.outward += (Vec2(o.u, o.v) - corner).dot((corner - centre).normalized());
          ++r.outward_count;
        }
      }
      if (camera >= 0 && o.camera != camera) continue;
      Vec2 uv;
      if (o.feature >= m.numFeatures() || o.camera >= m.numCameras() || !project(m, ws, o.camera, o.feature, uv)) {
        e.push_back(1e3);
        continue;
      }
      r.signed_u += o.u - uv.x();
      r.signed_v += o.v - uv.y();
      e.push_back(std::hypot(o.u - uv.x(), o.v - uv.y()));
    }
  }
  r.count = static_cast<int>(e.size());
  if (e.empty()) return r;
  std::sort(e.begin(), e.end());
  for (double x : e) r.mean += x;
  r.mean /= r.count;
  r.median = e[e.size() / 2];
  r.signed_u /= r.count;
  r.signed_v /= r.count;
  if (r.outward_count > 0) r.outward /= r.outward_count;
  return r;
}

/// Babbles like `dvs collect` (Gaussian around home, collisions rejected) and records what
/// the world detects.
inline Recording babble(World& w, int n, unsigned seed, double sigma = 0.3) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, sigma);
  Recording out;
  for (int k = 0; k < 10 * n && static_cast<int>(out.size()) < n; ++k) {
    Eigen::VectorXd q = w.home();
    for (int i = 0; i < q.size(); ++i) q[i] += g(rng);
    if (!w.setJoints(q)) continue;
    out.emplace_back(w.joints(), w.observe());
  }
  return out;
}

}  // namespace dvs::sim::test
