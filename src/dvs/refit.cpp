#include "dvs/refit.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "dvs/fit.hpp"

namespace dvs {
using namespace detail;
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

Model refit(const Model& m0, const Dataset& d, const RefitModules& which, const LearnOptions& o,
            LearnSummary* summary) {
  const auto t0 = Clock::now();
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument(e);
  if (d.dof != m0.dof() || d.features != m0.numFeatures() || d.numCameras() != m0.numCameras())
    throw std::invalid_argument("refit: the dataset's shape (dof, features, cameras) does not match the model's");
  const bool all_cameras = static_cast<int>(which.cameras.size()) >= m0.numCameras();
  if (which.cameras.empty() && !which.structure && !which.kinematics)
    throw std::invalid_argument("refit: choose at least one module (a camera, the structure or the kinematics)");
  if (which.kinematics && which.structure && all_cameras)
    throw std::invalid_argument("refit: every module chosen; learn the model anew instead");
  // free parameters: the chosen modules (joint 1's theta/d and the last link stay absorbed)
  ParamMap pm;
  pm.index.assign(m0.numParams(), -1);
  if (which.kinematics) pm.freeKinematics(m0);
  if (which.structure)
    for (int j = 0; j < m0.numFeatures(); ++j) pm.freeFeature(m0, j);
  for (int c : which.cameras) {
    if (c < 0 || c >= m0.numCameras()) throw std::invalid_argument("refit: no camera " + std::to_string(c));
    pm.freeCamera(m0, c, which.intrinsics, true);
  }
  Observations ob(d);
  // observations that inform the free parameters: every one for structure or kinematics,
  // those of the chosen cameras otherwise
  std::size_t useful = 0;
  for (const Sample& s : d.samples)
    for (const Observation& x : s.obs)
      useful += which.structure || which.kinematics ||
                std::find(which.cameras.begin(), which.cameras.end(), x.camera) != which.cameras.end();
  const std::size_t need = static_cast<std::size_t>(pm.free);  // two residuals each: twice determined
  if (useful < need)
    throw std::invalid_argument("refit: " + std::to_string(useful) + " useful detections for " +
                                std::to_string(pm.free) + " parameters; at least " + std::to_string(need) +
                                " are needed");
  Reporter rep(o);
  LearnSummary sum;
  Gauge g;  // no scale residual: the fixed modules hold the gauge
  Model model = m0;
  StageSummary st;
  st.name = "refit";
  for (int round = 0; round < 3; ++round) {
    StageC C(d, ob.active, ob.off, model, pm, g, false);
    Eigen::VectorXd x = pm.gather(model.toParams());
    MinimizeOptions mo;
    mo.huber_delta = o.huber_px;
    mo.max_iterations = 60;
    const MinimizeResult r = minimizeLm(C, x, mo);
    model = C.modelAt(x);
    if (round == 0) st.cost_before = r.cost_before / std::max<std::size_t>(1, ob.numActive());
    st.cost_after = r.cost_after / std::max<std::size_t>(1, ob.numActive());
    st.iterations += r.iterations;
    double thr, sigma;
    if (rejectOutliers(ob, model, o, &thr, &sigma) == 0) break;
  }
  st.seconds = secondsSince(t0);
  rep.line(st.brief());
  sum.stages.push_back(st);
  summarizeTraining(ob, model, sum);
  sum.seconds = secondsSince(t0);
  if (summary) *summary = sum;
  return model;
}

}  // namespace dvs
