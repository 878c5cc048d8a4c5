#include "dvs/plan.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include <Eigen/Cholesky>

#include "dvs/fit.hpp"

namespace dvs {
using namespace detail;
namespace {

// Greedy I-optimal order: each step adds the candidate that most reduces tr(I^-1 M), I the
// information of the chosen candidates (plus a small ridge relative to M's diagonal, which
// makes a module that one sample cannot determine comparable), M the mean information.
std::vector<int> iOptimalOrder(const std::vector<Eigen::MatrixXd>& info, const Eigen::MatrixXd& taken, int count) {
  const int K = static_cast<int>(info.size());
  const int p = static_cast<int>(info[0].rows());
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(p, p);
  for (const Eigen::MatrixXd& I : info) M += I;
  M /= K;
  Eigen::MatrixXd acc = Eigen::MatrixXd::Zero(p, p);
  for (int i = 0; i < p; ++i) acc(i, i) = 1e-3 * std::max(M(i, i), 1e-12);
  acc += taken;
  std::vector<int> order;
  std::vector<char> used(K, 0);
  for (int k = 0; k < K; ++k)
    if (info[k].diagonal().sum() == 0) used[k] = 1;  // sees nothing of the module: last
  auto cost = [&](const Eigen::MatrixXd& I) { return Eigen::LDLT<Eigen::MatrixXd>(I).solve(M).trace(); };
  // the first two together (every pair) when nothing is taken yet: one greedy step at a time
  // picks a first sample that is best alone, rarely one of the best pair
  if (count >= 2 && taken.isZero()) {
    int a0 = -1, b0 = -1;
    double best_f = std::numeric_limits<double>::infinity();
    for (int a = 0; a < K; ++a)
      for (int b = a + 1; b < K; ++b) {
        if (used[a] || used[b]) continue;
        const double v = cost(acc + info[a] + info[b]);
        if (v < best_f) best_f = v, a0 = a, b0 = b;
      }
    if (a0 >= 0) {
      if (cost(acc + info[b0]) < cost(acc + info[a0])) std::swap(a0, b0);
      for (int k : {a0, b0}) {
        used[k] = 1;
        acc += info[k];
        order.push_back(k);
      }
    }
  }
  while (static_cast<int>(order.size()) < count) {
    int best = -1;
    double best_f = std::numeric_limits<double>::infinity();
    for (int k = 0; k < K; ++k) {
      if (used[k]) continue;
      const double v = cost(acc + info[k]);
      if (v < best_f) best_f = v, best = k;
    }
    if (best < 0) break;
    used[best] = 1;
    acc += info[best];
    order.push_back(best);
  }
  return order;
}

}  // namespace

std::vector<int> planSamples(const Model& m, const std::vector<Eigen::VectorXd>& candidates, const PlanTarget& target,
                             int count, const std::vector<Eigen::VectorXd>& taken) {
  RefitModules w = target.modules;  // with the stand-ins of modules the model lacks
  if (target.new_camera) {
    for (int c = 0; c < m.numCameras(); ++c)
      if (std::find(w.cameras.begin(), w.cameras.end(), c) == w.cameras.end()) w.cameras.push_back(c);
    w.intrinsics = true;
  }
  if (target.new_features) w.structure = true;
  auto check = [&](const std::vector<Eigen::VectorXd>& qs, const char* what) {
    for (std::size_t k = 0; k < qs.size(); ++k)
      if (qs[k].size() != m.dof())
        throw std::invalid_argument("planSamples: " + std::string(what) + " " + std::to_string(k) + " has " +
                                    std::to_string(qs[k].size()) + " joints, the model " + std::to_string(m.dof()));
  };
  check(candidates, "candidate");
  check(taken, "taken configuration");
  for (int c : w.cameras)
    if (c < 0 || c >= m.numCameras())
      throw std::invalid_argument("planSamples: no camera " + std::to_string(c) + " in the model");
  std::vector<char> seen(m.numFeatures(), target.features.empty());
  for (int j : target.features) {
    if (j < 0 || j >= m.numFeatures())
      throw std::invalid_argument("planSamples: no feature " + std::to_string(j) + " in the model");
    seen[j] = 1;
  }
  if (w.cameras.empty() && !w.structure && !w.kinematics)
    throw std::invalid_argument("planSamples: nothing to plan for (no camera, structure or kinematics)");
  const int K = static_cast<int>(candidates.size());
  count = count < 0 ? K : std::min(count, K);
  std::vector<int> order;
  if (K == 0 || count == 0) return order;
  {
    ParamMap pm;
    pm.index.assign(m.numParams(), -1);
    if (w.kinematics) pm.freeKinematics(m);
    if (w.structure)
      for (int j = 0; j < m.numFeatures(); ++j)
        if (seen[j]) pm.freeFeature(m, j);
    for (int c : w.cameras) pm.freeCamera(m, c, w.intrinsics, true);
    // the cameras whose pixels inform the module: all of them for the structure and the
    // kinematics, the chosen ones otherwise
    std::vector<char> rows_of(m.numCameras(), 0);
    for (int c = 0; c < m.numCameras(); ++c)
      rows_of[c] = w.structure || w.kinematics ||
                   std::find(w.cameras.begin(), w.cameras.end(), c) != w.cameras.end();
    Workspace ws(m);
    std::vector<Eigen::MatrixXd> info(K);
    for (int k = 0; k < K; ++k) {
      const Eigen::MatrixXd J = pixelRows(m, ws, candidates[k], pm, rows_of, seen);
      info[k] = J.transpose() * J;
    }
    Eigen::MatrixXd before = Eigen::MatrixXd::Zero(pm.free, pm.free);
    for (const Eigen::VectorXd& q : taken) {
      const Eigen::MatrixXd J = pixelRows(m, ws, q, pm, rows_of, seen);
      before += J.transpose() * J;
    }
    order = iOptimalOrder(info, before, count);
  }
  // candidates that see nothing of the module, in their given order
  std::vector<char> in(K, 0);
  for (int k : order) in[k] = 1;
  for (int k = 0; k < K && static_cast<int>(order.size()) < count; ++k)
    if (!in[k]) order.push_back(k);
  return order;
}

}  // namespace dvs
