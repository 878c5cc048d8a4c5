#include "dvs/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "dvs/model.hpp"

namespace dvs {

ErrorStats summarize(std::vector<double> e) {
  ErrorStats s;
  s.count = e.size();
  if (e.empty()) return s;
  double sum = 0, sq = 0;
  for (double x : e) {
    sum += x;
    sq += x * x;
    s.max = std::max(s.max, x);
  }
  s.mean = sum / e.size();
  s.rms = std::sqrt(sq / e.size());
  s.median = median(std::move(e));
  return s;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  const double upper = v[mid];
  return v.size() % 2 ? upper : 0.5 * (upper + *std::max_element(v.begin(), v.begin() + mid));
}

std::vector<double> observationErrors(const Model& m, const Dataset& d) {
  Workspace ws(m);
  std::vector<double> err;
  err.reserve(d.numObservations());
  for (const Sample& s : d.samples) {
    if (!s.obs.empty()) forward(m, s.q, ws);
    for (const Observation& o : s.obs) {
      Vec2 uv;
      err.push_back(project(m, ws, o.camera, o.feature, uv) ? std::hypot(uv.x() - o.u, uv.y() - o.v) : HUGE_VAL);
    }
  }
  return err;
}

ErrorStats evaluateKnown(const Model& m, const Dataset& d, const std::vector<int>& cameras) {
  Workspace ws(m);
  std::vector<double> err;
  for (const Sample& s : d.samples) {
    if (s.obs.empty() || s.q.size() != m.dof()) continue;
    forward(m, s.q, ws);
    for (const Observation& o : s.obs) {
      if (o.camera < 0 || o.camera >= m.numCameras() || o.feature < 0 || o.feature >= m.numFeatures()) continue;
      if (!cameras.empty() && std::find(cameras.begin(), cameras.end(), o.camera) == cameras.end()) continue;
      Vec2 uv;
      if (project(m, ws, o.camera, o.feature, uv)) err.push_back(std::hypot(uv.x() - o.u, uv.y() - o.v));
    }
  }
  return summarize(std::move(err));
}

Evaluation evaluate(const Model& m, const Dataset& d) { return evaluateErrors(observationErrors(m, d), d); }

Evaluation evaluateErrors(const std::vector<double>& err, const Dataset& d) {
  if (err.size() != d.numObservations())
    throw std::invalid_argument("evaluateErrors: " + std::to_string(err.size()) + " errors for " +
                                std::to_string(d.numObservations()) + " observations");
  std::vector<double> all;
  std::vector<std::vector<double>> per(d.numCameras());
  std::vector<std::vector<double>> perf(d.features);
  std::vector<std::size_t> behind(d.numCameras(), 0);
  std::size_t i = 0;
  for (const Sample& s : d.samples)
    for (const Observation& o : s.obs) {
      const double e = err[i++];
      if (!std::isfinite(e)) {
        ++behind[o.camera];
        continue;
      }
      all.push_back(e);
      per[o.camera].push_back(e);
      perf[o.feature].push_back(e);
    }
  Evaluation ev;
  ev.overall = summarize(all);
  for (int c = 0; c < d.numCameras(); ++c) {
    ev.per_camera.push_back(summarize(per[c]));
    ev.per_camera.back().behind = behind[c];
    ev.overall.behind += behind[c];
  }
  for (auto& f : perf) ev.per_feature.push_back(summarize(std::move(f)));
  return ev;
}

Dataset withoutFeatures(const Dataset& d, const std::vector<int>& features, Dataset* apart) {
  Dataset kept = d;
  if (apart) *apart = d;
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    auto& in = kept.samples[k].obs;
    in.clear();
    if (apart) apart->samples[k].obs.clear();
    for (const Observation& o : d.samples[k].obs) {
      if (std::find(features.begin(), features.end(), o.feature) == features.end()) in.push_back(o);
      else if (apart) apart->samples[k].obs.push_back(o);
    }
  }
  return kept;
}

std::vector<RadialProfile> radialProfiles(const Model& m, const Dataset& d, int bins) {
  if (bins < 2) throw std::invalid_argument("radialProfiles: at least 2 bins");
  const int nc = std::min(m.numCameras(), d.numCameras());
  std::vector<RadialProfile> out(d.numCameras());
  std::vector<std::vector<std::pair<double, double>>> res(nc);  // (distance px, outward residual px)
  Workspace ws(m);
  for (const Sample& s : d.samples) {
    bool moved = false;
    for (const Observation& o : s.obs) {
      if (o.camera >= nc || o.feature >= m.numFeatures()) continue;
      if (!moved) forward(m, s.q, ws);
      moved = true;
      Vec2 uv;
      if (!project(m, ws, o.camera, o.feature, uv)) continue;
      const Camera& k = m.cameras[o.camera];
      const Vec2 out_dir = uv - Vec2(k.cx, k.cy);
      const double r = out_dir.norm();
      if (!(r > 1e-9)) continue;
      res[o.camera].emplace_back(r, (Vec2(o.u, o.v) - uv).dot(out_dir / r));
    }
  }
  for (int c = 0; c < nc; ++c) {
    auto& v = res[c];
    std::sort(v.begin(), v.end());
    RadialProfile& p = out[c];
    for (int b = 0; b < bins; ++b) {
      const std::size_t lo = v.size() * b / bins, hi = v.size() * (b + 1) / bins;
      RadialProfile::Bin bin;
      bin.count = hi - lo;
      if (bin.count > 0) {
        bin.from_px = v[lo].first;
        bin.to_px = v[hi - 1].first;
        double sum = 0, sq = 0;
        for (std::size_t i = lo; i < hi; ++i) sum += v[i].second, sq += v[i].second * v[i].second;
        bin.radial_px = sum / bin.count;
        const double var = std::max(0.0, sq / bin.count - bin.radial_px * bin.radial_px);
        bin.sem_px = bin.count > 1 ? std::sqrt(var / (bin.count - 1)) : HUGE_VAL;
        if (bin.count >= 10 && std::abs(bin.radial_px) > std::max(0.05, 4 * bin.sem_px)) p.lens_like = true;
      }
      p.bins.push_back(bin);
    }
  }
  return out;
}

}  // namespace dvs
