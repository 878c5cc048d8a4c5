#include "dvs/runner.hpp"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <limits>
#include <optional>
#include <set>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "dvs/evaluate.hpp"
#include "dvs/model_world.hpp"
#include "dvs/yaml_util.hpp"
#include "util.hpp"

namespace dvs {
using detail::Clock;
using detail::secondsSince;
namespace {

/// A seeded start/target pair, the same for every controller.
struct TrialSetup {
  Eigen::VectorXd q0, qt;
  std::vector<Observation> target;
  std::optional<StopReason> failure;  ///< set when no start/target could be drawn
};

std::vector<TrialSetup> drawTrials(World& world, const TargetSpec& t, int n, std::mt19937_64& rng) {
  std::vector<TrialSetup> trials(static_cast<std::size_t>(n));
  for (TrialSetup& s : trials) {
    std::vector<Observation> start;
    if (!sampleVisibleConfiguration(world, world.home(), t.sigma_rad, t.min_visible, rng, s.qt, s.target))
      s.failure = StopReason::TargetNotVisible;
    else if (!sampleVisibleConfiguration(world, world.home(), t.sigma_rad, t.min_visible, rng, s.q0, start))
      s.failure = StopReason::StartNotVisible;
  }
  return trials;
}

TrialResult failedTrial(const std::string& controller, StopReason reason, const std::string& detail = {}) {
  TrialResult r;
  r.controller = controller;
  r.stop_reason = reason;
  r.stop_detail = detail;
  r.final_px = std::nan("");
  return r;
}

/// One controller's trial as it runs: a ServoTrial, or the result of a trial that could not
/// run or whose controller threw. Never throws (a controller that throws ends its trial only).
struct TrialRun {
  std::string name;
  std::optional<ServoTrial> t;
  TrialResult failed;  ///< the result when there is no t
  bool finished() const { return !t || t->finished(); }
  void runUntil(int steps) {
    guarded([&] { t->runUntil(steps); });
  }
  void worldChanged(const std::vector<Observation>& target) {
    guarded([&] { t->worldChanged(target); });
  }
  TrialResult result() const { return t ? t->result() : failed; }

 private:
  /// Runs f on an unfinished trial; a throw ends the trial with StopReason::Error.
  template <class F>
  void guarded(F&& f) {
    if (finished()) return;
    try {
      f();
    } catch (const std::exception& e) {
      failed = failedTrial(name, StopReason::Error, e.what());
      t.reset();
    }
  }
};

TrialRun startTrial(World& world, Controller& ctl, const ControllerInfo& info, const TrialSetup& t,
                    const ServoSpec& servo, const ServoOptions& so, const Model* learned, const Model& calibrated) {
  TrialRun run;
  run.name = info.name;
  try {
    if (servo.targets.given_as == TargetSpace::Joints && info.model != ControllerModel::None) {
      // The controller's own model turns the target configuration into pixels.
      // (a controller that re-learns keeps its own model: the refitted one predicts the target)
      const Model& own = ctl.model()                                  ? *ctl.model()
                         : info.model == ControllerModel::Calibrated ? calibrated
                                                                      : *learned;
      const std::vector<Observation> cmd = predictedObservations(own, t.qt, t.target);
      run.t.emplace(world, ctl, t.q0, t.qt, t.target, so, &cmd);
    } else {
      run.t.emplace(world, ctl, t.q0, t.qt, t.target, so);
    }
  } catch (const std::exception& e) {
    run.failed = failedTrial(info.name, StopReason::Error, e.what());
    run.t.reset();
  }
  return run;
}

/// Camera-0 views of one trial of the first controller (its first converged one, else its
/// first that moved): start, goal, end and an animation of about 40 frames. They are rendered
/// after the run, in the world as it ended, so the trial is one that ran in that world: one
/// from the last change of the world on (none: no views).
void captureViews(World& world, const std::vector<TrialSetup>& setups, const std::string& first_controller,
                  VariantResult& vr) {
  int final_from = 0;  // the first trial that ran in the world as it ended
  if (!vr.changes.empty()) final_from = vr.changes.back().trial + (vr.changes.back().step > 0 ? 1 : 0);
  const TrialResult* shown = nullptr;
  for (const TrialResult& t : vr.trials) {
    if (t.controller != first_controller || t.q_path.size() < 2 || t.trial < final_from) continue;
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
                    std::to_string(shown->trial) + " (" + toString(shown->stop_reason, shown->stop_detail) + ")" +
                    (vr.changes.empty() ? "" : ", after the last change of the world") + ".";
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

ChangeKind changeKindOf(EventKind k) {
  switch (k) {
    case EventKind::BumpCamera: return ChangeKind::camera_moved;
    case EventKind::AddCamera: return ChangeKind::camera_added;
    case EventKind::RefocusCamera: return ChangeKind::camera_refocused;
    case EventKind::SwapMarker: return ChangeKind::marker_swapped;
    case EventKind::ChangeKinematics: return ChangeKind::kinematics_changed;
  }
  throw std::invalid_argument("an event of no known kind");
}

std::string toString(const std::vector<ChangeKind>& kinds) {
  std::string s;
  for (ChangeKind k : kinds) s += (s.empty() ? "" : "+") + toString(k);
  return s;
}

const char* toString(ChangeOutcome o) {
  switch (o) {
    case ChangeOutcome::Adapted: return "adapted";
    case ChangeOutcome::NoTrialAfter: return "no trial after it";
    case ChangeOutcome::NotDetected: return "not detected";
    case ChangeOutcome::NotExplained: return "not explained";
    case ChangeOutcome::NotResolved: return "not resolved";
  }
  return "?";
}

std::string ChangeResult::outcomeText() const {
  std::string s = toString(outcome);
  if (outcome == ChangeOutcome::Adapted) return module ? s + " (" + toString(*module) + ")" : s;
  if (outcome == ChangeOutcome::NoTrialAfter) return s;
  if (stopped != DurableStop::None) s += ", stopped: " + std::string(toString(stopped));
  if (!trials_ended.empty()) s += "; trials ended " + trials_ended;
  return s;
}

WorldChange worldChangeOf(const EventSpec& e, int camera) {
  WorldChange w;
  w.camera = camera;
  w.kind = changeKindOf(e.kind);
  switch (e.kind) {
    case EventKind::BumpCamera:
      w.translation_m = e.translation_m;
      w.rotation_rad = e.rotation_rad;
      break;
    case EventKind::AddCamera:
      w.new_camera = cameraFromSpec(e.new_camera);
      break;
    case EventKind::RefocusCamera:
      w.focal_scale = e.focal_scale;
      w.principal_shift_px = e.principal_shift_px;
      break;
    case EventKind::SwapMarker:
      w.new_features = markerCorners(e.new_marker);
      break;
    case EventKind::ChangeKinematics:
      if (e.dh_delta.rows() == 0) throw std::invalid_argument("change_kinematics: the event was not resolved for a robot");
      w.dh_delta = e.dh_delta;
      break;
  }
  return w;
}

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
  sw.apply = [p](const EventSpec& e, int c) { p->change(worldChangeOf(e, c)); };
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
  d.squares = o.squares;
  const JointLimits lim = w.limits();
  const Eigen::VectorXd home = w.home();
  const bool limited = lim.lower.size() == home.size() && lim.upper.size() == home.size();
  const long max_attempts = o.max_attempts > 0 ? o.max_attempts : std::max<long>(200, 40L * o.samples);
  std::normal_distribution<double> gauss(0.0, 1.0);
  BabbleStats st;
  Eigen::VectorXd q(d.dof);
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
    if (!enoughDetections(s, d.features)) {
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
    ++s.reasons[{t.stop_reason, t.stop_detail}];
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
    for (std::size_t ei = 0; ei < events.size(); ++ei) {
      const EventSpec& e = events[ei];
      const std::string at = "events[" + std::to_string(ei) + "]";
      if (e.at == EventTime::AtTrial && e.trial >= servos.back().trials)
        throw FormatError(path + ": '" + at + ".at.trial' is " + std::to_string(e.trial) + ", but " +
                          (var.servo.IsMap() ? ctx + ".servo" : std::string("servo")) + ".trials is " +
                          std::to_string(servos.back().trials) + ": the change would never happen");
      if (e.at == EventTime::AtTrial && e.step >= servos.back().options.max_steps)
        throw FormatError(path + ": '" + at + ".at.step' is " + std::to_string(e.step) + ", but " +
                          (var.servo.IsMap() ? ctx + ".servo" : std::string("servo")) + ".max_steps is " +
                          std::to_string(servos.back().options.max_steps) + ": no trial gets that far");
      if (e.at != EventTime::AtTrial && e.kind != EventKind::BumpCamera)
        throw FormatError(path + ": '" + at + "': " + toString(e.kind) +
                          " happens during the task only (at: {trial: N}); before it, change the world itself");
      if (e.kind == EventKind::BumpCamera || e.kind == EventKind::RefocusCamera) {
        // a camera of the world, or one an earlier event adds
        std::vector<std::string> names;
        for (const CameraSpec& c : specs.back().cameras) names.push_back(c.name);
        for (std::size_t ej = 0; ej < ei; ++ej)
          if (events[ej].kind == EventKind::AddCamera) names.push_back(events[ej].new_camera.name);
        bool known = std::find(names.begin(), names.end(), e.camera) != names.end();
        if (!known && !e.camera.empty() && std::all_of(e.camera.begin(), e.camera.end(), ::isdigit))
          known = e.camera.size() < 4 && std::stoi(e.camera) < static_cast<int>(names.size());
        if (!known) {
          std::string list;
          for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
          throw FormatError(path + ": '" + at + "." + toString(e.kind) + ".camera': no camera '" + e.camera +
                            "' (cameras: " + list + ")");
        }
      }
      if (e.kind == EventKind::AddCamera)
        for (const CameraSpec& c : specs.back().cameras)
          if (c.name == e.new_camera.name)
            throw FormatError(path + ": '" + at + ".add_camera.name': the world has a camera '" + c.name + "' already");
      if (e.kind == EventKind::ChangeKinematics)
        for (const auto& row : e.link_deltas)
          if (row[0] >= specs.back().robot.dof())
            throw FormatError(path + ": '" + at + ".change_kinematics.links': link " + std::to_string(static_cast<int>(row[0])) +
                              " of a robot with " + std::to_string(specs.back().robot.dof()) + " links (0-based)");
    }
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
    const std::string world_key = var.world.IsMap() ? "variants[" + std::to_string(vi) + "].world" : std::string("world");
    SimWorld sw;
    try {
      sw = o.make_world(spec, seed);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(path + ": '" + world_key + "': " + e.what());
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(path + ": '" + world_key + "': " + e.what());
    }
    // A change the world cannot make names its event.
    auto applyEvent = [&](const EventSpec& e, int camera) {
      const auto at = std::find_if(events.begin(), events.end(), [&](const EventSpec& x) { return &x == &e; });
      const std::string key = "events[" + std::to_string(at - events.begin()) + "]";
      try {
        const EventSpec r = resolveEvent(e, sw.world->dof(), rng);
        sw.apply(r, camera);
      } catch (const std::exception& ex) {
        throw std::invalid_argument(path + ": '" + key + "' (" + e.describe() + "): " + ex.what());
      }
    };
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
        applyEvent(e, cameraIndex(sw.truth(), e.camera));
        vr.events.push_back(e.describe());
        report(o, RunProgress::Phase::Variant, var.name, 0, 0, "event: " + e.describe());
      }
    };
    apply(EventTime::AfterCalibration);

    // Collect and learn: collect.samples, and with collect.up_to, after learning from them, the
    // samples the learner's forecast asks for (1.05x the noise floor), up to that many in all.
    auto t0 = Clock::now();
    BabbleOptions bo;
    bo.samples = sc.collect.samples;
    bo.sigma_rad = sc.collect.babble_rad;
    bo.squares = markerSquares(spec.marker);  // this variant's marker
    Dataset train = collectBabble(world, bo, rng);
    vr.collect_seconds = secondsSince(t0);
    LearnOptions lo = learn_spec.options;
    lo.seed = seed;
    vr.method = lo.method;
    std::optional<std::size_t> learned_on;  // the samples of the last learning (none yet)
    // A variant whose data cannot determine a model (a camera that sees nothing, too few
    // samples) is reported; the controllers that need no learned model still run.
    auto learnFromTrain = [&]() {
      const auto t1 = Clock::now();
      vr.learned_ok = false;
      vr.learn_error.clear();
      vr.learn = LearnSummary{};
      try {
        vr.learned = learn(train, lo, &vr.learn);
        vr.learned_ok = true;
      } catch (const std::exception& e) {
        vr.learn_error = e.what();
      }
      vr.learn_seconds += secondsSince(t1);
      learned_on = train.samples.size();
    };
    auto recordRound = [&]() {
      vr.collect_rounds.push_back({static_cast<int>(train.samples.size()),
                                   vr.learned_ok ? vr.learn.expected_ratio : std::nan(""),
                                   vr.learned_ok ? vr.learn.samples_for_105 : 0});
    };
    constexpr int kCollectRounds = 4;
    for (int round = 0; sc.collect.up_to > 0 && round < kCollectRounds; ++round) {
      learnFromTrain();
      recordRound();
      const int want = std::min(sc.collect.up_to, vr.collect_rounds.back().samples_for_105);
      if (!vr.learned_ok || want <= static_cast<int>(train.samples.size())) break;
      const int have = static_cast<int>(train.samples.size());
      char buf[200];
      std::snprintf(buf, sizeof buf, "forecast %.3fx the noise floor from %d samples: collecting %d more",
                    vr.learn.expected_ratio, have, want - have);
      report(o, RunProgress::Phase::Variant, var.name, 0, 0, buf);
      const auto t1 = Clock::now();
      bo.samples = want - have;
      Dataset more = collectBabble(world, bo, rng);
      for (Sample& smp : more.samples) train.samples.push_back(std::move(smp));
      vr.collect_seconds += secondsSince(t1);
    }
    t0 = Clock::now();
    bo.samples = learn_spec.test_samples;
    const Dataset test = collectBabble(world, bo, rng);
    vr.collect_seconds += secondsSince(t0);
    vr.samples = static_cast<int>(train.samples.size());
    vr.test_samples = static_cast<int>(test.samples.size());
    report(o, RunProgress::Phase::Collected, var.name, vr.samples, std::max(sc.collect.samples, vr.samples),
           "collected " + std::to_string(vr.samples) + " samples");
    if (learned_on != train.samples.size()) {
      learnFromTrain();
      if (sc.collect.up_to > 0) recordRound();  // the rounds ran out with samples still to learn from
    }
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

    // The trials, one at a time for every controller, so that each meets the same world: a
    // change `at: {trial: k}` happens before trial k of all of them, `at: {trial: k, step: K}`
    // after step K of trial k of each. Start/target pairs are seeded and the same for every
    // controller.
    ServoOptions so = servo.options;
    so.record_joints = o.views;
    const int total = static_cast<int>(servo.controllers.size()) * servo.trials;
    int done = 0;
    t0 = Clock::now();
    ControllerContext cc;
    cc.learned = vr.learned_ok ? &vr.learned : nullptr;
    cc.calibrated = &calibrated;
    cc.dof = world.dof();
    cc.gain = servo.gain;
    // the model's usual error: measured on the held-out samples, else forecast by the learner
    const double forecast_px = vr.learned_ok ? vr.learn.forecastMeanPx() : std::nan("");
    cc.noise_px = std::isfinite(vr.test_mean_px) ? vr.test_mean_px : std::isfinite(forecast_px) ? forecast_px : 0.3;
    cc.seed = seed;
    cc.learned_ratio = vr.learned_ok ? vr.learn.expected_ratio : std::nan("");
    cc.tag_corners = true;  // every world's marker is AprilTags, numbered as markerSquares says
    struct Slot {
      const ControllerInfo* info = nullptr;
      std::unique_ptr<Controller> ctl;
      StopReason why = StopReason::UnknownController;  ///< when there is no ctl
    };
    std::vector<Slot> slots(servo.controllers.size());
    const DurableController* durable = nullptr;
    for (std::size_t ci = 0; ci < slots.size(); ++ci) {
      Slot& sl = slots[ci];
      const std::string& cname = servo.controllers[ci];
      sl.info = o.controllers.find(cname);
      if (!sl.info) sl.why = StopReason::UnknownController;
      else if (sl.info->model == ControllerModel::Learned && !vr.learned_ok) sl.why = StopReason::NoLearnedModel;
      else sl.ctl = o.controllers.make(cname, cc);
      if (!durable && sl.ctl)
        if (const auto* d = dynamic_cast<const DurableController*>(sl.ctl.get())) {
          durable = d;
          vr.durable_controller = cname;
        }
    }
    std::vector<TrialSetup> setups;
    auto measureStretch = [&](ChangeResult& ch) {
      BabbleOptions hb;
      hb.samples = o.heldout_after_change;
      hb.sigma_rad = sc.collect.babble_rad;
      hb.squares = tagCornerSquares(sw.truth().numFeatures());  // a swapped marker's after the old ones
      const Dataset held = collectBabble(world, hb, rng);
      ch.heldout = static_cast<int>(held.samples.size());
      auto meanOf = [&](const Model& m) {
        const ErrorStats e = evaluateKnown(m, held);
        return e.count ? e.mean : std::nan("");
      };
      ch.floor_px = meanOf(sw.truth());
      if (vr.learned_ok) ch.stale_px = meanOf(vr.learned);
      if (durable) ch.after_px = meanOf(*durable->model());
    };
    // The changes `at: {trial: k, step: K}` (K = 0: before the trial): the events there make
    // one change of the world.
    auto change = [&](int k, int K) {
      for (const EventSpec& e : events) {
        if (e.at != EventTime::AtTrial || e.trial != k || e.step != K) continue;
        const bool same = !vr.changes.empty() && vr.changes.back().trial == k && vr.changes.back().step == K;
        if (!vr.changes.empty() && !same) measureStretch(vr.changes.back());
        const bool names_camera = e.kind == EventKind::BumpCamera || e.kind == EventKind::RefocusCamera;
        applyEvent(e, names_camera ? cameraIndex(sw.truth(), e.camera) : -1);
        vr.events.push_back(e.describe());
        report(o, RunProgress::Phase::Variant, var.name, done, total, "event: " + e.describe());
        const ChangeKind kind = changeKindOf(e.kind);
        if (same) {
          // two changes at once: one change of the world for the controllers; no single
          // module explains it, a full re-learn does
          ChangeResult& ch = vr.changes.back();
          ch.kinds.push_back(kind);
          ch.description += "; " + e.describeChange();
          ch.expected_module = DurableModule::Full;
          continue;
        }
        ChangeResult ch;
        ch.kinds = {kind};
        ch.description = e.describeChange();
        ch.trial = k;
        ch.step = K;
        ch.expected_module = expectedModule(kind);
        ch.controller = vr.durable_controller;
        if (durable) ch.frame = static_cast<long>(durable->log().frames.size());
        vr.changes.push_back(ch);
      }
    };
    for (int k = 0; k < servo.trials; ++k) {
      change(k, 0);
      setups.push_back(drawTrials(world, servo.targets, 1, rng).front());
      const TrialSetup& setup = setups.back();
      // Changes during this trial: every controller's trial is taken to the same step, the
      // world changes once, and each goes on from where it was, measured against the goal's
      // detections in the changed world. (Each trial starts just before it runs, so that the
      // world's noise is drawn in the same order whether or not a change comes.)
      std::set<int> during;  // the steps of this trial's changes, in order
      for (const EventSpec& e : events)
        if (e.at == EventTime::AtTrial && e.trial == k && e.step > 0) during.insert(e.step);
      std::vector<int> stops(during.begin(), during.end());
      stops.push_back(so.max_steps);
      std::vector<TrialRun> runs(slots.size());
      for (std::size_t ci = 0; ci < slots.size(); ++ci) {
        Slot& sl = slots[ci];
        const std::string& cname = servo.controllers[ci];
        if (setup.failure) runs[ci].failed = failedTrial(cname, *setup.failure);
        else if (!sl.ctl) runs[ci].failed = failedTrial(cname, sl.why);
        else runs[ci] = startTrial(world, *sl.ctl, *sl.info, setup, servo, so, cc.learned, calibrated);
        runs[ci].runUntil(stops.front());
      }
      for (std::size_t i = 0; i + 1 < stops.size(); ++i) {
        change(k, stops[i]);
        if (!setup.failure) {
          world.setJoints(setup.qt);
          const std::vector<Observation> goal = world.observe();
          for (TrialRun& r : runs) r.worldChanged(goal);
        }
        for (TrialRun& r : runs) r.runUntil(stops[i + 1]);
      }
      for (std::size_t ci = 0; ci < slots.size(); ++ci) {
        TrialResult r = runs[ci].result();
        r.controller = servo.controllers[ci];
        r.trial = k;
        vr.trials.push_back(std::move(r));
        report(o, RunProgress::Phase::Trial, var.name, ++done, total, var.name + " " + servo.controllers[ci]);
      }
    }
    if (!vr.changes.empty()) measureStretch(vr.changes.back());
    // what the durable controller did in each stretch
    if (durable) {
      vr.durable_log = durable->log();
      for (std::size_t i = 0; i < vr.changes.size(); ++i) {
        ChangeResult& ch = vr.changes[i];
        const long from = ch.frame;
        const long to = i + 1 < vr.changes.size() ? vr.changes[i + 1].frame : std::numeric_limits<long>::max();
        for (const DurableEvent& ev : vr.durable_log.events) {
          if (ev.frame < from || ev.frame >= to) continue;
          if (ev.what == DurableAction::Detected && ch.detected_after_frames < 0)
            ch.detected_after_frames = static_cast<int>(ev.frame - from + 1);
          if (ev.what == DurableAction::Escalated) ++ch.escalations;
          if (const DurableStop s = stopOf(ev.what); s != DurableStop::None) ch.stopped = s;
          if (ev.what == DurableAction::Refit) {
            if (ch.refits++ == 0) ch.module_first = ev.module;
            ch.samples_used += ev.samples;
            ch.refit_seconds += ev.seconds;
          }
          if (ev.what == DurableAction::Refit || ev.what == DurableAction::Refined) {
            ch.module = ev.module;
            ch.forecast_ratio = ev.forecast_ratio;
            ch.prior_scale = ev.prior_scale;
          }
        }
        const int next_trial = i + 1 < vr.changes.size() ? vr.changes[i + 1].trial : servo.trials;
        std::map<std::string, int> reasons;  // the file names of the stop reasons, for the outcome's words
        for (const TrialResult& t : vr.trials)
          if (t.controller == vr.durable_controller && t.trial >= ch.trial && t.trial < next_trial) {
            ++ch.trials_after;
            ch.converged_after += t.converged;
            if (!t.converged) ++reasons[toString(t.stop_reason, t.stop_detail)];
          }
        // what became of it
        if (ch.trials_after == 0)
          ch.outcome = ChangeOutcome::NoTrialAfter;
        else if (ch.refits > 0 && ch.stopped == DurableStop::None && ch.converged_after >= 0.95 * ch.trials_after)
          ch.outcome = ChangeOutcome::Adapted;  // a refit set the module
        else
          ch.outcome = ch.detected_after_frames < 0 ? ChangeOutcome::NotDetected
                       : ch.refits == 0             ? ChangeOutcome::NotExplained
                                                    : ChangeOutcome::NotResolved;
        ch.trials_ended = detail::joined(reasons, ", ", [](const auto& r) { return r.first + " x" + std::to_string(r.second); });
      }
    }
    // trials grouped by controller, in the scenario's order
    std::stable_sort(vr.trials.begin(), vr.trials.end(), [&](const TrialResult& a, const TrialResult& b) {
      auto pos = [&](const std::string& n) {
        return std::find(servo.controllers.begin(), servo.controllers.end(), n) - servo.controllers.begin();
      };
      return pos(a.controller) < pos(b.controller);
    });
    for (const std::string& cname : servo.controllers) vr.stats.push_back(summarizeTrials(cname, vr.trials));
    vr.servo_seconds = secondsSince(t0);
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
  run.seconds = secondsSince(t_run);
  return run;
}

}  // namespace dvs
