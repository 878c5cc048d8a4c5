#include "dvs/adaptation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "dvs/evaluate.hpp"
#include "dvs/plan.hpp"
#include "dvs/scenario.hpp"
#include "dvs/yaml_util.hpp"
#include "util.hpp"

namespace dvs {
using detail::firstSamples;
using detail::kNaN;
namespace {

// The samples of d at the first n indices of `order`.
Dataset orderedSamples(const Dataset& d, const std::vector<int>& order, int n) {
  Dataset out = d;
  out.samples.clear();
  for (int i = 0; i < n && i < static_cast<int>(order.size()); ++i) out.samples.push_back(d.samples[order[i]]);
  return out;
}

// The planned order of the candidates' samples, from the old model alone (plan.hpp): a new
// marker's features are stood in for by the old ones, a new camera by the known ones. (Planning
// each next sample with the model refitted on those before it did worse over 20 seeds: 1.16-1.20x
// where this gives 1.05-1.12x from 5 samples.)
std::vector<int> plannedOrder(const Model& old, const Dataset& cand, const RefitModules& which, ChangeKind k,
                              int count) {
  PlanTarget t;
  t.modules = which;
  t.new_camera = k == ChangeKind::camera_added;
  t.new_features = k == ChangeKind::marker_swapped;
  std::vector<Eigen::VectorXd> qs;
  for (const Sample& smp : cand.samples) qs.push_back(smp.q);
  return planSamples(old, qs, t, count);
}

// the range validate() and the file's reader both hold a moved camera's bump_scale to
bool bumpScaleOk(double k) { return k > 0 && k <= 100; }

}  // namespace

std::string toString(SampleChoice c) { return c == SampleChoice::Planned ? "planned" : "random"; }

bool AdaptationOptions::plans() const {
  return std::find(sampling.begin(), sampling.end(), SampleChoice::Planned) != sampling.end();
}

std::string AdaptationOptions::validate() const {
  if (robots.empty()) return "no robot";
  if (changes.empty()) return "no change";
  if (new_samples.empty()) return "no sample count";
  for (int n : new_samples)
    if (n < 0) return "new_samples must be >= 0";
  if (seeds < 1) return "seeds must be at least 1";
  if (train_samples < 1 || test_samples < 1) return "train_samples and test_samples must be at least 1";
  if (const std::string e = learn.validate(); !e.empty()) return "learn: " + e;
  if (const std::string e = prior.validate(); !e.empty()) return e;
  if (sampling.empty()) return "no sampling";
  if (candidates < 1) return "candidates must be at least 1";
  if (!bumpScaleOk(bump_scale)) return "bump_scale must be above 0 and at most 100";
  for (SampleChoice c : sampling)
    if (c == SampleChoice::Planned)
      for (int n : new_samples)
        if (n > candidates) return "new_samples must not exceed candidates when planned";
  return "";
}

std::string AdaptationResult::csv(SampleChoice sampling) const {
  std::ostringstream s;
  s.precision(6);
  s << "robot,change,seed,new_samples,test_mean_px,floor_px\n";
  for (const AdaptationRow& r : rows) {
    if (r.sampling != sampling) continue;
    s << r.robot << ',' << toString(r.change) << ',' << r.seed << ',' << r.new_samples << ',';
    if (std::isfinite(r.test_mean_px)) s << r.test_mean_px;
    else s << "nan";
    s << ',' << r.floor_px << '\n';
  }
  return s.str();
}

double AdaptationResult::meanRatio(const std::string& robot, ChangeKind change, int new_samples,
                                   SampleChoice sampling) const {
  double sum = 0;
  int n = 0, matched = 0;
  for (const AdaptationRow& r : rows) {
    if (r.robot != robot || r.change != change || r.new_samples != new_samples || r.sampling != sampling) continue;
    ++matched;
    if (!std::isfinite(r.ratio())) continue;
    sum += r.ratio();
    ++n;
  }
  if (matched == 0)
    throw std::invalid_argument("meanRatio: no row for " + robot + ", " + toString(change) + ", " +
                                std::to_string(new_samples) + " " + toString(sampling) + " samples");
  return n ? sum / n : kNaN;
}

AdaptationOptions loadAdaptationSpec(const std::string& path) {
  using yaml::Ctx;
  const yaml::Experiment e =
      yaml::loadExperiment(path, "adaptation",
                           {"robots", "changes", "new_samples", "seeds", "train_samples", "test_samples", "world",
                            "sampling", "candidates", "bump_scale", "from_true_model"});
  const Ctx& c = e.ctx;
  const YAML::Node& n = e.section;
  AdaptationOptions o;
  o.seed = e.seed;
  auto strings = [&](const char* key, std::vector<std::string>& out) {
    const YAML::Node v = yaml::optList(c, n, key);
    if (!v.IsDefined()) return;
    out.clear();
    for (std::size_t i = 0; i < v.size(); ++i) out.push_back(yaml::asString(c.key(key).index(i), v[i]));
  };
  strings("robots", o.robots);
  std::vector<std::string> kinds;
  strings("changes", kinds);
  if (!kinds.empty()) {
    o.changes.clear();
    for (std::size_t i = 0; i < kinds.size(); ++i) {
      try {
        o.changes.push_back(changeKindFromString(kinds[i]));
      } catch (const std::invalid_argument& e) {
        yaml::fail(c.key("changes").index(i), n["changes"][i], e.what());
      }
    }
  }
  std::vector<std::string> sampling;
  strings("sampling", sampling);
  if (!sampling.empty()) {
    o.sampling.clear();
    for (std::size_t i = 0; i < sampling.size(); ++i) {
      if (sampling[i] != "random" && sampling[i] != "planned")
        yaml::fail(c.key("sampling").index(i), n["sampling"][i],
                   "unknown sampling '" + sampling[i] + "' (known: random, planned)");
      o.sampling.push_back(sampling[i] == "planned" ? SampleChoice::Planned : SampleChoice::Random);
    }
  }
  o.candidates = yaml::optInt(c, n, "candidates", o.candidates, 1, kMaxRunSamples);
  o.from_true_model = yaml::optBool(c, n, "from_true_model", o.from_true_model);
  o.bump_scale = yaml::optDouble(c, n, "bump_scale", o.bump_scale);
  if (!bumpScaleOk(o.bump_scale))
    yaml::fail(c.key("bump_scale"), n["bump_scale"], "'adaptation.bump_scale' must be above 0 and at most 100");
  if (n["new_samples"].IsDefined()) {
    const Eigen::VectorXd v = yaml::asVector(c.key("new_samples"), n["new_samples"], -1);
    o.new_samples.clear();
    for (int i = 0; i < v.size(); ++i) o.new_samples.push_back(static_cast<int>(v[i]));
  }
  o.seeds = yaml::optInt(c, n, "seeds", o.seeds, 1, 1000);
  o.train_samples = yaml::optInt(c, n, "train_samples", o.train_samples, 1, kMaxRunSamples);
  o.test_samples = yaml::optInt(c, n, "test_samples", o.test_samples, 0, kMaxRunSamples);
  if (const YAML::Node w = n["world"]; w.IsDefined()) {
    const Ctx cw = c.key("world");
    yaml::requireMap(cw, w, {"cameras", "features", "noise_px", "drop_rate", "babble_rad", "marker"});
    o.synth.cameras = yaml::optInt(cw, w, "cameras", o.synth.cameras, 1, 4);
    o.synth.features = yaml::optInt(cw, w, "features", o.synth.features, 1, 64);
    o.synth.noise_px = yaml::optDouble(cw, w, "noise_px", o.synth.noise_px);
    o.synth.drop_rate = yaml::optDouble(cw, w, "drop_rate", o.synth.drop_rate);
    o.synth.babble_rad = yaml::optDouble(cw, w, "babble_rad", o.synth.babble_rad);
    if (const YAML::Node mk = w["marker"]; mk.IsDefined()) {
      const std::string kind = yaml::asString(cw.key("marker"), mk);
      if (kind != "cloud" && kind != "cube")
        yaml::fail(cw.key("marker"), mk, "unknown marker '" + kind + "' (known: cloud, cube)");
      o.synth.marker_cube = kind == "cube";
      if (o.synth.marker_cube && o.synth.features != 12)
        yaml::fail(cw.key("marker"), mk, "a marker cube has 12 features (its 3 tags' corners); 'features' says " +
                                             std::to_string(o.synth.features));
    }
  }
  if (const std::string e = o.validate(); !e.empty()) yaml::fail(c, n, "adaptation: " + e);
  return o;
}

RefitModules modulesFor(const WorldChange& c) {
  RefitModules r;
  switch (c.kind) {
    case ChangeKind::camera_moved: r.cameras = {c.camera}; break;
    case ChangeKind::camera_refocused:
      r.cameras = {c.camera};
      r.intrinsics = true;
      break;
    case ChangeKind::kinematics_changed:
      r.kinematics = true;
      r.structure = true;
      break;
    case ChangeKind::camera_added:
    case ChangeKind::marker_swapped: break;  // the new camera or features are implied by the data
  }
  return r;
}

AdaptationResult runAdaptation(const AdaptationOptions& o, const std::function<void(const std::string&)>& progress) {
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument("adaptation: " + e);
  int max_new = 0;
  for (int n : o.new_samples) max_new = std::max(max_new, n);
  AdaptationResult res;
  for (const std::string& robot : o.robots)
    for (int s = 0; s < o.seeds; ++s) {
      SynthOptions so = o.synth;
      so.robot = robot;
      so.seed = o.seed + static_cast<std::uint64_t>(s);
      std::mt19937_64 rng(so.seed);
      const Model truth = synthModel(so, rng);
      const Eigen::VectorXd home = synthHome(truth, so);
      const Dataset train = synthDataset(truth, home, so, o.train_samples, rng);
      LearnOptions lo = o.learn;
      lo.seed = so.seed;
      const auto t0 = std::chrono::steady_clock::now();
      LearnSummary first;
      const Model learned = o.from_true_model ? truth : learn(train, lo, &first);
      const double learned_ratio = o.from_true_model ? 1.0 : first.expected_ratio;
      if (progress) {
        std::ostringstream line;
        line.precision(3);
        line << robot << " seed " << so.seed << ": learned from " << o.train_samples << " samples in "
             << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s";
        progress(line.str());
      }
      for (ChangeKind k : o.changes) {
        // every change draws from its own stream: adding a kind does not change the others
        std::mt19937_64 crng(changeSeed(so.seed, k));
        WorldChange change = randomChange(k, truth, home, crng);
        change.translation_m *= o.bump_scale;
        change.rotation_rad *= o.bump_scale;
        std::vector<char> present;
        const Model changed = applyChange(truth, change, present);
        const Dataset fresh = synthDataset(changed, home, so, std::max(1, max_new), crng, present);
        const Dataset test = synthDataset(changed, home, so, o.test_samples, crng, present);
        const double floor = evaluate(changed, test).overall.mean;
        const bool new_modules = k == ChangeKind::camera_added || k == ChangeKind::marker_swapped;
        RefitModules which = modulesFor(change);
        which.prior = o.prior;
        // the candidates, drawn after the others (the random curve and the held-out samples stay
        // the same): planned samples come from them, and every refit's forecast is made at
        // their configurations (where the task goes)
        const Dataset candidates = synthDataset(changed, home, so, o.candidates, crng, present);
        std::vector<int> order;
        if (o.plans()) order = plannedOrder(learned, candidates, which, k, max_new);
        RefitForecast where;
        where.model_ratio = learned_ratio;
        for (const Sample& c : candidates.samples) where.at.push_back(c.q);
        for (SampleChoice choice : o.sampling)
          for (int n : o.new_samples) {
            AdaptationRow row;
            row.robot = robot;
            row.change = k;
            row.seed = so.seed;
            row.new_samples = n;
            row.sampling = choice;
            row.floor_px = floor;
            row.test_mean_px = kNaN;
            if (n == 0) {
              if (new_modules) row.note = "the old model cannot predict the new " +
                                          std::string(k == ChangeKind::camera_added ? "camera" : "marker");
              else row.test_mean_px = evaluate(learned, test).overall.mean;
            } else {
              try {
                LearnSummary sum;
                const Dataset d = choice == SampleChoice::Planned ? orderedSamples(candidates, order, n)
                                                                  : firstSamples(fresh, n);
                const Model m = refit(learned, d, which, lo, &sum, where);
                row.refit_seconds = sum.seconds;
                row.forecast_ratio = sum.expected_ratio;
                row.prior_scale = sum.prior_scale;
                row.unplaced = static_cast<int>(sum.unplaced_features.size());
                if (row.unplaced == 0) {
                  row.test_mean_px = evaluate(m, test).overall.mean;
                } else {
                  // as dvs eval does: features the samples did not place are judged apart,
                  // the floor on the same detections
                  const Dataset placed = withoutFeatures(test, sum.unplaced_features);
                  row.test_mean_px = evaluate(m, placed).overall.mean;
                  row.floor_px = evaluate(changed, placed).overall.mean;
                  row.note = std::to_string(row.unplaced) + " new feature(s) seen once, judged apart";
                }
              } catch (const std::invalid_argument& e) {
                row.note = e.what();
              }
            }
            res.rows.push_back(row);
          }
      }
    }
  return res;
}

}  // namespace dvs
