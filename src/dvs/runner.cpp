#include "dvs/runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include "dvs/evaluate.hpp"
#include "dvs/model_world.hpp"
#include "dvs/yaml_util.hpp"

namespace dvs {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// A seeded start/target pair, the same for every controller.
struct TrialSetup {
  Eigen::VectorXd q0, qt;
  std::vector<Observation> target;
  std::string failure;  ///< set when no start/target could be drawn
};

std::vector<TrialSetup> drawTrials(World& world, const TargetSpec& t, int n, std::mt19937_64& rng) {
  std::vector<TrialSetup> trials(static_cast<std::size_t>(n));
  for (TrialSetup& s : trials) {
    std::vector<Observation> start;
    if (!sampleVisibleConfiguration(world, world.home(), t.sigma_rad, t.min_visible, rng, s.qt, s.target))
      s.failure = "target_not_visible";
    else if (!sampleVisibleConfiguration(world, world.home(), t.sigma_rad, t.min_visible, rng, s.q0, start))
      s.failure = "start_not_visible";
  }
  return trials;
}

TrialResult failedTrial(const std::string& controller, const std::string& reason) {
  TrialResult r;
  r.controller = controller;
  r.stop_reason = reason;
  r.final_px = std::nan("");
  return r;
}

/// One trial of one controller; never throws (a controller that throws ends its trial only).
TrialResult runTrial(World& world, Controller& ctl, const ControllerInfo& info, const TrialSetup& t,
                     const ServoSpec& servo, const ServoOptions& so, const Model* learned, const Model& calibrated) {
  try {
    if (servo.targets.given_as == TargetSpace::Joints && info.model != ControllerModel::None) {
      // The controller's own model turns the target configuration into pixels.
      const Model& own = info.model == ControllerModel::Calibrated ? calibrated : *learned;
      const std::vector<Observation> cmd = predictedObservations(own, t.qt, t.target);
      return runServoTrial(world, ctl, t.q0, t.qt, t.target, so, &cmd);
    }
    return runServoTrial(world, ctl, t.q0, t.qt, t.target, so);
  } catch (const std::exception& e) {
    return failedTrial(info.name, std::string("error:") + e.what());
  }
}

/// Camera-0 views of one trial of the first controller (its first converged one, else its
/// first that moved): start, goal, end and an animation of about 40 frames.
void captureViews(World& world, const std::vector<TrialSetup>& setups, const std::string& first_controller,
                  VariantResult& vr) {
  const TrialResult* shown = nullptr;
  for (const TrialResult& t : vr.trials) {
    if (t.controller != first_controller || t.q_path.size() < 2) continue;
    if (!shown) shown = &t;
    if (t.converged) {
      shown = &t;
      break;
    }
  }
  Image probe;
  if (!shown || !world.setJoints(shown->q_path.front()) || !world.image(0, probe)) return;
  const TrialSetup& tr = setups[static_cast<std::size_t>(shown->trial)];
  auto view = [&](const Eigen::VectorXd& q, const std::string& caption) {
    ViewFrame f;
    world.setJoints(q);
    f.detections = world.observe();
    world.image(0, f.image);
    f.caption = caption;
    return f;
  };
  auto px = [](double x, int digits) {
    std::ostringstream os;
    os.precision(digits);
    os << x;
    return os.str();
  };
  vr.view_camera = 0;
  vr.view_target = tr.target;
  vr.view_caption = "Camera '" + world.cameras()[0].name + "', controller " + shown->controller + ", trial " +
                    std::to_string(shown->trial) + " (" + shown->stop_reason + ").";
  vr.view_start = view(shown->q_path.front(), "start");
  vr.view_goal = view(tr.qt, "target");
  vr.view_end = view(shown->q_path.back(), "end: " + px(shown->final_px, 3) + " px");
  const std::size_t n = shown->q_path.size(), stride = std::max<std::size_t>(1, n / 40);
  for (std::size_t i = 0; i < n; i += stride)
    vr.animation.push_back(view(shown->q_path[i], shown->controller + " step " + std::to_string(i) + ": " +
                                                      px(shown->error_px[i], 4) + " px"));
}

void report(const RunOptions& o, RunProgress::Phase phase, const std::string& variant, int done, int total,
            const std::string& message) {
  if (!o.progress) return;
  RunProgress p;
  p.phase = phase;
  p.variant = variant;
  p.done = done;
  p.total = total;
  p.message = message;
  o.progress(p);
}

/// The scenario's world map with a variant's keys replacing its own.
YAML::Node mergedWorld(const std::string& path, const YAML::Node& over) {
  const YAML::Node root = yaml::loadFile(path);
  return overrideKeys(root["world"], over);
}

}  // namespace

SimWorld makeModelSimWorld(const WorldSpec& spec, std::uint64_t seed) {
  JointLimits lim;
  lim.lower = spec.robot.lower;
  lim.upper = spec.robot.upper;
  lim.max_velocity = spec.robot.max_velocity;
  ModelWorldOptions mo;
  mo.noise_px = 0.15;  // about AprilTag's corner noise (DESIGN.md: median 0.1, mean 0.2 px)
  mo.seed = seed;
  auto w = std::make_unique<ModelWorld>(modelFromWorldSpec(spec, ModelSource::True), lim, spec.robot.home, mo);
  ModelWorld* p = w.get();
  const Model nominal = modelFromWorldSpec(spec, ModelSource::Nominal);
  SimWorld sw;
  sw.truth = [p] { return p->truth(); };
  sw.nominal = [p, nominal] {
    Model n = nominal;
    n.cameras = p->truth().cameras;
    return n;
  };
  sw.apply = [p](const EventSpec& e, int c) {
    if (e.kind != EventKind::BumpCamera) throw std::invalid_argument(std::string("the model world cannot ") + toString(e.kind));
    Model m = p->truth();
    Camera& cam = m.cameras[static_cast<std::size_t>(c)];
    cam.extrinsics = bumpedExtrinsics(cam.extrinsics, e.translation_m, e.rotation_rad);
    p->setTruth(m);
  };
  sw.world = std::move(w);
  sw.backend = "model";
  return sw;
}

Dataset collectBabble(World& w, const BabbleOptions& o, std::mt19937_64& rng, BabbleStats* stats,
                      const std::function<void(Sample&, int, const BabbleStats&)>& on_sample) {
  Dataset d;
  d.dof = w.dof();
  d.features = w.numFeatures();
  d.cameras = w.cameras();
  const JointLimits lim = w.limits();
  const Eigen::VectorXd home = w.home();
  const bool limited = lim.lower.size() == home.size() && lim.upper.size() == home.size();
  const long max_attempts = o.max_attempts > 0 ? o.max_attempts : std::max<long>(200, 40L * o.samples);
  std::normal_distribution<double> gauss(0.0, 1.0);
  BabbleStats st;
  Eigen::VectorXd q(d.dof);
  std::set<int> seen;
  while (static_cast<int>(d.samples.size()) < o.samples && st.attempts < max_attempts) {
    ++st.attempts;
    for (int i = 0; i < d.dof; ++i) {
      double x = home[i] + o.sigma_rad * gauss(rng);
      if (limited) {
        for (int k = 0; k < 10 && (x < lim.lower[i] || x > lim.upper[i]); ++k) x = home[i] + o.sigma_rad * gauss(rng);
        x = std::min(std::max(x, lim.lower[i]), lim.upper[i]);
      }
      q[i] = x;
    }
    if (!w.setJoints(q)) {
      ++st.collisions;
      continue;
    }
    Sample s;
    s.q = q;
    s.obs = w.observe();
    seen.clear();
    for (const Observation& ob : s.obs) seen.insert(ob.feature);
    if (2 * static_cast<int>(seen.size()) < d.features || s.obs.size() < 4) {
      ++st.too_few;
      continue;
    }
    d.samples.push_back(std::move(s));
    if (on_sample) on_sample(d.samples.back(), static_cast<int>(d.samples.size()) - 1, st);
  }
  if (stats) *stats = st;
  return d;
}

ControllerStats summarizeTrials(const std::string& name, const std::vector<TrialResult>& trials) {
  ControllerStats s;
  s.name = name;
  std::vector<double> finals, steps;
  double us = 0;
  int us_n = 0;
  for (const TrialResult& t : trials) {
    if (t.controller != name) continue;
    ++s.trials;
    s.converged += t.converged;
    ++s.reasons[t.stop_reason];
    if (std::isfinite(t.final_px)) finals.push_back(t.final_px);
    steps.push_back(t.steps);
    if (t.steps > 0) {
      us += t.control_us_mean;
      ++us_n;
    }
  }
  s.success_rate = s.trials ? static_cast<double>(s.converged) / s.trials : 0;
  s.median_final_px = median(finals);
  double sum = 0;
  for (double f : finals) sum += f;
  s.mean_final_px = finals.empty() ? std::nan("") : sum / finals.size();
  s.median_steps = median(steps);
  s.control_us_mean = us_n ? us / us_n : std::nan("");
  return s;
}

RunResult runScenario(const Scenario& sc, const RunOptions& o) {
  const auto t_run = Clock::now();
  const std::string& path = sc.path;
  const LearnSpec learn_spec = parseLearnSpec(sc.learn, path);
  const ServoSpec base_servo = parseServoSpec(sc.servo, path, ServoSpec{}, "servo", &o.controllers);
  const std::vector<EventSpec> events = parseEvents(sc.events, path);
  std::vector<VariantSpec> variants = parseVariants(sc.variants, path);
  if (variants.empty()) variants.push_back({sc.world.robot.name, YAML::Node(), YAML::Node()});

  // every variant's world and servo settings are checked before any work starts
  std::vector<WorldSpec> specs;
  std::vector<ServoSpec> servos;
  for (std::size_t vi = 0; vi < variants.size(); ++vi) {
    const VariantSpec& var = variants[vi];
    const std::string ctx = "variants[" + std::to_string(vi) + "]";
    specs.push_back(var.world.IsMap()
                        ? parseWorldSpec(mergedWorld(path, var.world), path, scenariosDirFor(path), ctx + ".world")
                        : sc.world);
    servos.push_back(var.servo.IsMap() ? parseServoSpec(var.servo, path, base_servo, ctx + ".servo", &o.controllers)
                                       : base_servo);
    checkServoFitsWorld(servos.back(), specs.back().marker.numFeatures(), path,
                        var.servo.IsMap() ? ctx + ".servo" : "servo");
  }

  RunResult run;
  run.scenario = sc.name;
  run.description = sc.description;
  run.file = path;
  run.seed = sc.seed;
  for (std::size_t vi = 0; vi < variants.size(); ++vi) {
    const VariantSpec& var = variants[vi];
    const WorldSpec& spec = specs[vi];
    const ServoSpec& servo = servos[vi];
    const std::uint64_t seed = sc.seed + 1000ull * vi;
    std::mt19937_64 rng(seed);
    report(o, RunProgress::Phase::Variant, var.name, 0, 0, sc.name + " / " + var.name + " (robot " + spec.robot.name + ")");
    SimWorld sw = o.make_world(spec, seed);
    run.backend = sw.backend;
    World& world = *sw.world;
    VariantResult vr;
    vr.name = var.name;
    vr.robot = spec.robot.name;
    vr.backend = sw.backend;
    vr.seed = seed;

    // The calibrated baseline is calibrated now, before any change to the world.
    const Model calibrated = calibratedModel(sw.truth(), sw.nominal(), servo.calibration, rng);
    vr.calibration = servo.calibration.describe() + "; calibrated before any world change. Targets given as " +
                     toString(servo.targets.given_as);
    if (servo.targets.given_as == TargetSpace::Joints)
      vr.calibration += " (each model-based controller predicts the target pixels with its own model)";
    auto apply = [&](EventTime when) {
      for (const EventSpec& e : events) {
        if (e.at != when) continue;
        sw.apply(e, cameraIndex(sw.truth(), e.camera));
        vr.events.push_back(e.describe());
        report(o, RunProgress::Phase::Variant, var.name, 0, 0, "event: " + e.describe());
      }
    };
    apply(EventTime::AfterCalibration);

    // Collect and learn.
    auto t0 = Clock::now();
    BabbleOptions bo;
    bo.samples = sc.collect.samples;
    bo.sigma_rad = sc.collect.babble_rad;
    const Dataset train = collectBabble(world, bo, rng);
    bo.samples = learn_spec.test_samples;
    const Dataset test = collectBabble(world, bo, rng);
    vr.collect_seconds = since(t0);
    vr.samples = static_cast<int>(train.samples.size());
    vr.test_samples = static_cast<int>(test.samples.size());
    report(o, RunProgress::Phase::Collected, var.name, vr.samples, sc.collect.samples,
           "collected " + std::to_string(vr.samples) + " samples");
    LearnOptions lo = learn_spec.options;
    lo.seed = seed;
    vr.method = lo.method;
    t0 = Clock::now();
    // A variant whose data cannot determine a model (a camera that sees nothing, too few
    // samples) is reported; the controllers that need no learned model still run.
    try {
      vr.learned = learn(train, lo, &vr.learn);
      vr.learned_ok = true;
    } catch (const std::exception& e) {
      vr.learn_error = e.what();
    }
    vr.learn_seconds = since(t0);
    vr.test_mean_px = vr.test_median_px = std::nan("");
    if (vr.learned_ok && !test.samples.empty()) {
      const Evaluation ev = evaluate(vr.learned, test);
      vr.test_mean_px = ev.overall.mean;
      vr.test_median_px = ev.overall.median;
    }
    {
      std::ostringstream os;
      if (vr.learned_ok)
        os << "learned in " << vr.learn_seconds << " s; held-out error mean " << vr.test_mean_px << " px";
      else
        os << "learning failed: " << vr.learn_error;
      report(o, RunProgress::Phase::Learned, var.name, 0, 0, os.str());
    }
    apply(EventTime::BeforeServo);

    // The same seeded start/target pairs for every controller.
    const std::vector<TrialSetup> setups = drawTrials(world, servo.targets, servo.trials, rng);
    ServoOptions so = servo.options;
    so.record_joints = o.views;
    const int total = static_cast<int>(servo.controllers.size() * setups.size());
    int done = 0;
    t0 = Clock::now();
    ControllerContext cc;
    cc.learned = vr.learned_ok ? &vr.learned : nullptr;
    cc.calibrated = &calibrated;
    cc.dof = world.dof();
    cc.gain = servo.gain;
    for (const std::string& cname : servo.controllers) {
      const ControllerInfo* info = o.controllers.find(cname);
      std::unique_ptr<Controller> ctl;
      std::string why;
      if (!info) why = "unknown_controller";
      else if (info->model == ControllerModel::Learned && !vr.learned_ok) why = "no_learned_model";
      else ctl = o.controllers.make(cname, cc);
      for (std::size_t k = 0; k < setups.size(); ++k) {
        TrialResult r = !setups[k].failure.empty() ? failedTrial(cname, setups[k].failure)
                        : !ctl ? failedTrial(cname, why)
                               : runTrial(world, *ctl, *info, setups[k], servo, so, cc.learned, calibrated);
        r.controller = cname;
        r.trial = static_cast<int>(k);
        vr.trials.push_back(std::move(r));
        report(o, RunProgress::Phase::Trial, var.name, ++done, total, var.name + " " + cname);
      }
      vr.stats.push_back(summarizeTrials(cname, vr.trials));
    }
    vr.servo_seconds = since(t0);
    if (o.views) captureViews(world, setups, servo.controllers.front(), vr);
    std::ostringstream os;
    for (const ControllerStats& s : vr.stats) {
      char line[200];
      std::snprintf(line, sizeof line, "  %-18s %2d/%2d converged, median final %.3f px, median steps %.0f\n",
                    s.name.c_str(), s.converged, s.trials, s.median_final_px, s.median_steps);
      os << line;
    }
    report(o, RunProgress::Phase::VariantDone, var.name, 0, 0, os.str());
    run.variants.push_back(std::move(vr));
  }
  run.seconds = since(t_run);
  return run;
}

}  // namespace dvs
