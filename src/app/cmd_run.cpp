// dvs run SCENARIO [--out DIR] [--world auto|mujoco|model] [--quiet]: the scenario runner.
// Per variant: build the world, snapshot the calibrated baseline's model, apply the world
// changes, collect babbling samples, learn, evaluate on held-out samples, then servo the same
// seeded start/target pairs with every controller. Writes DIR/summary.json, DIR/trials.csv
// and DIR/report.html (atomically).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "commands.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/experiment.hpp"
#include "dvs/learn.hpp"
#include "dvs/model_world.hpp"
#include "dvs/scenario.hpp"
#include "dvs/servo.hpp"
#include "dvs/yaml_util.hpp"
#include "report.hpp"

#if DVS_MUJOCO_ENABLED
#include "dvs_mujoco/mujoco_world.hpp"
#endif
#if DVS_VISP_ENABLED
#include "dvs_visp/visp_controllers.hpp"
#endif

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace dvs::app {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// A World plus what the runner needs beyond the interface.
struct RunWorld {
  std::unique_ptr<World> world;
  std::function<Model()> truth, nominal;
  std::function<void(int, const Iso3&)> bump;  ///< camera index, cTc_new (camera frame)
  std::string backend;
};

Model modelFromSpec(const WorldSpec& w, bool true_dh) {
  Model m;
  m.base = w.robot.base;
  m.dh = true_dh ? w.robot.dhTrue() : w.robot.dh_nominal;
  m.features = markerCorners(w.marker);
  for (const CameraSpec& c : w.cameras) {
    Camera cam;
    cam.name = c.name;
    cam.width = c.width;
    cam.height = c.height;
    intrinsicsFromSpec(c, cam.fx, cam.fy, cam.cx, cam.cy);
    cam.extrinsics = isoToPose(cameraPoseFromSpec(c).inverse());
    m.cameras.push_back(cam);
  }
  return m;
}

RunWorld makeWorld(const WorldSpec& spec, const std::string& backend, unsigned seed, bool quiet) {
  RunWorld rw;
#if DVS_MUJOCO_ENABLED
  if (backend == "auto" || backend == "mujoco") {
    try {
      auto w = std::make_unique<sim::MujocoWorld>(spec);
      sim::MujocoWorld* p = w.get();
      rw.truth = [p] { return p->truth(); };
      rw.nominal = [p] { return p->nominal(); };
      rw.bump = [p](int c, const Iso3& d) { p->moveCameraBy(c, d); };
      rw.world = std::move(w);
      rw.backend = "mujoco";
      return rw;
    } catch (const std::exception& e) {
      if (backend == "mujoco") throw;
      if (!quiet) std::cerr << "dvs run: the MuJoCo world is not available (" << e.what() << "): using the model world\n";
    }
  }
#else
  if (backend == "mujoco") throw std::runtime_error("this dvs was built without the MuJoCo plugin (--world mujoco)");
#endif
  JointLimits lim;
  lim.lower = spec.robot.lower;
  lim.upper = spec.robot.upper;
  lim.max_velocity = spec.robot.max_velocity;
  ModelWorldOptions o;
  o.noise_px = 0.15;  // about AprilTag's corner noise (DESIGN.md: median 0.1, mean 0.2 px)
  o.seed = seed;
  auto w = std::make_unique<ModelWorld>(modelFromSpec(spec, true), lim, spec.robot.home, o);
  ModelWorld* p = w.get();
  const Model nominal = modelFromSpec(spec, false);
  rw.truth = [p] { return p->truth(); };
  rw.nominal = [p, nominal] {
    Model n = nominal;
    n.cameras = p->truth().cameras;
    return n;
  };
  rw.bump = [p](int c, const Iso3& d) {
    Model m = p->truth();
    Camera& cam = m.cameras[static_cast<std::size_t>(c)];
    cam.extrinsics = bumpedExtrinsics(cam.extrinsics, d.translation(), vectorFromRotation(d.linear()));
    p->setTruth(m);
  };
  rw.world = std::move(w);
  rw.backend = "model";
  return rw;
}

/// Babbling samples around home (collision-free, something detected).
Dataset collect(World& w, int samples, double babble, std::mt19937_64& rng) {
  Dataset d;
  d.dof = w.dof();
  d.features = w.numFeatures();
  d.cameras = w.cameras();
  const JointLimits lim = w.limits();
  const Eigen::VectorXd home = w.home();
  std::normal_distribution<double> N(0.0, babble);
  for (int attempt = 0; attempt < 20 * samples && static_cast<int>(d.samples.size()) < samples; ++attempt) {
    Eigen::VectorXd q = home;
    for (int i = 0; i < q.size(); ++i) q[i] += N(rng);
    if (lim.lower.size() == q.size()) q = q.cwiseMax(lim.lower).cwiseMin(lim.upper);
    if (!w.setJoints(q)) continue;
    Sample s;
    s.q = q;
    s.obs = w.observe();
    if (s.obs.size() < 4) continue;
    d.samples.push_back(std::move(s));
  }
  return d;
}

class ProgressBar {
 public:
  ProgressBar(bool on, int total) : on_(on), total_(total) {}
  void tick(const std::string& label) {
    ++done_;
    if (!on_) return;
    const int w = 30, k = total_ ? w * done_ / total_ : w;
    std::fprintf(stderr, "\r  servo [%s%s] %d/%d %-40s", std::string(static_cast<std::size_t>(k), '#').c_str(),
                 std::string(static_cast<std::size_t>(w - k), '.').c_str(), done_, total_, label.c_str());
    if (done_ == total_) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  bool on_;
  int total_, done_ = 0;
};

std::unique_ptr<Controller> makeController(const std::string& name, const Model& learned, const Model& calibrated,
                                           int dof, double gain) {
  if (name == "learned-inference") return makeLearnedInferenceController(learned, gain);
  if (name == "broyden") return makeBroydenController(dof, gain);
#if DVS_VISP_ENABLED
  if (name == "learned-jacobian") return visp::makeLearnedJacobianController(learned, gain);
  if (name == "calibrated-visp") return visp::makeCalibratedVispController(calibrated, gain);
#endif
  return nullptr;
}

json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

/// A world map with the variant's keys replacing the scenario's.
YAML::Node mergedWorld(const std::string& path, const YAML::Node& over) {
  const YAML::Node root = yaml::loadFile(path);
  return overrideKeys(root["world"], over);
}

struct Trial {
  Eigen::VectorXd q0, qt;
  std::vector<Observation> target;
  std::string failure;  // set when no start/target could be drawn
};

int runScenario(const std::string& path, const std::string& out_dir, const std::string& backend, bool quiet) {
  const auto t_run = Clock::now();
  const Scenario sc = loadScenario(path);
  const LearnSpec learn_spec = parseLearnSpec(sc.learn, path);
  const ServoSpec base_servo = parseServoSpec(sc.servo, path);
  const std::vector<EventSpec> events = parseEvents(sc.events, path);
  std::vector<VariantSpec> variants = parseVariants(sc.variants, path);
  if (variants.empty()) variants.push_back({sc.world.robot.name, YAML::Node()});
#if !DVS_VISP_ENABLED
  for (const std::string& c : base_servo.controllers)
    if (c == "learned-jacobian" || c == "calibrated-visp")
      throw std::runtime_error(path + ": controller '" + c + "' needs the ViSP plugin, which this dvs was built without");
#endif
  fs::create_directories(out_dir);
  const std::string scratch = (fs::path(out_dir) / ".work").string();
  fs::create_directories(scratch);
  const bool bar = !quiet && stderrIsTerminal();

  RunReport report;
  report.scenario = sc.name;
  report.description = sc.description;
  report.seed = sc.seed;
  json jvariants = json::array();
  std::ostringstream csv;
  csv << "variant,controller,trial,step,error_px,matched,converged,stop_reason\n";

  for (std::size_t vi = 0; vi < variants.size(); ++vi) {
    const VariantSpec& var = variants[vi];
    const WorldSpec spec = var.world.IsMap()
                               ? parseWorldSpec(mergedWorld(path, var.world), path, scenariosDirFor(path),
                                                "variants[" + std::to_string(vi) + "].world")
                               : sc.world;
    const ServoSpec servo =
        var.servo.IsMap() ? parseServoSpec(var.servo, path, base_servo, "variants[" + std::to_string(vi) + "].servo")
                          : base_servo;
    const unsigned seed = sc.seed + 1000u * static_cast<unsigned>(vi);
    std::mt19937_64 rng(seed);
    if (!quiet) std::cerr << "dvs run: " << sc.name << " / " << var.name << " (robot " << spec.robot.name << ")\n";
    RunWorld rw = makeWorld(spec, backend, seed, quiet);
    report.backend = rw.backend;
    World& world = *rw.world;
    VariantReport vr;
    vr.name = var.name;
    vr.robot = spec.robot.name;

    // The calibrated baseline is calibrated now, before any change to the world.
    const Model truth0 = rw.truth();
    const Model calibrated = calibratedModel(truth0, rw.nominal(), servo.calibration, rng);
    {
      const CalibrationSpec& k = servo.calibration;
      std::ostringstream os;
      os << k.kind;
      if (k.kind == "errors")
        os << " (focal " << k.focal_pct << "%, principal point " << k.principal_px << " px, camera pose " << k.extrinsic_mm
           << " mm / " << k.extrinsic_deg << " deg)";
      os << ", kinematics " << k.kinematics << ", marker " << k.marker << "; calibrated before any world change";
      os << ". Targets given as " << servo.targets.given_as;
      if (servo.targets.given_as == "joints") os << " (each model-based controller predicts the target pixels with its own model)";
      vr.calibration = os.str();
    }
    auto apply = [&](const std::string& when) {
      for (const EventSpec& e : events) {
        if (e.at != when) continue;
        const int c = cameraIndex(rw.truth(), e.camera);
        Iso3 d = Iso3::Identity();
        d.linear() = rotationFromVector(e.rotation_rad);
        d.translation() = e.translation_m;
        rw.bump(c, d);
        vr.events.push_back(e.describe());
        if (!quiet) std::cerr << "  event: " << e.describe() << "\n";
      }
    };
    apply("after_calibration");

    // Collect and learn.
    auto t0 = Clock::now();
    const Dataset train = collect(world, sc.collect.samples, sc.collect.babble_rad, rng);
    const Dataset test = collect(world, learn_spec.test_samples, sc.collect.babble_rad, rng);
    vr.collect_seconds = since(t0);
    vr.samples = static_cast<int>(train.samples.size());
    if (!quiet) std::cerr << "  collected " << train.samples.size() << " samples (" << vr.collect_seconds << " s)\n";
    LearnOptions lo = learn_spec.options;
    lo.seed = seed;
    lo.verbose = false;
    LearnSummary ls;
    t0 = Clock::now();
    // A variant whose data cannot determine a model (a camera that sees nothing, too few
    // samples) is reported; the controllers that need no learned model still run.
    Model learned;
    bool have_model = false;
    std::string learn_error;
    try {
      learned = learn(train, lo, &ls);
      have_model = true;
    } catch (const std::exception& e) {
      learn_error = e.what();
      vr.learning_lines.push_back("learning failed: " + learn_error);
      if (!quiet) std::cerr << "  learning failed: " << learn_error << "\n";
    }
    vr.learn_seconds = since(t0);
    for (const StageSummary& s : ls.stages) vr.learning_lines.push_back(s.brief());
    for (const std::string& w : ls.warnings) vr.learning_lines.push_back("warning: " + w);
    vr.rejected = static_cast<int>(ls.rejected);
    vr.train_mean_px = ls.train_mean_px;
    vr.test_mean_px = vr.test_median_px = std::nan("");
    if (have_model && !test.samples.empty()) {
      const Evaluation ev = evaluate(learned, test);
      vr.test_mean_px = ev.overall.mean;
      vr.test_median_px = ev.overall.median;
    }
    if (!quiet && have_model)
      std::cerr << "  learned in " << vr.learn_seconds << " s; held-out error mean " << vr.test_mean_px << " px\n";
    if (have_model) writeModel((fs::path(out_dir) / ("model_" + var.name + ".json")).string(), learned);
    apply("before_servo");

    // The same seeded start/target pairs for every controller.
    std::vector<Trial> trials(static_cast<std::size_t>(servo.trials));
    for (Trial& t : trials) {
      std::vector<Observation> start;
      if (!sampleVisibleConfiguration(world, world.home(), servo.targets.sigma_rad, servo.targets.min_visible, rng, t.qt,
                                      t.target))
        t.failure = "target_not_visible";
      else if (!sampleVisibleConfiguration(world, world.home(), servo.targets.sigma_rad, servo.targets.min_visible, rng,
                                           t.q0, start))
        t.failure = "start_not_visible";
    }
    ServoOptions so = servo.options;
    so.record_joints = true;
    ProgressBar progress(bar, static_cast<int>(servo.controllers.size() * trials.size()));
    t0 = Clock::now();
    for (const std::string& cname : servo.controllers) {
      const bool needs_model = cname == "learned-jacobian" || cname == "learned-inference";
      std::unique_ptr<Controller> ctl;
      if (have_model || !needs_model) ctl = makeController(cname, learned, calibrated, world.dof(), servo.gain);
      for (std::size_t k = 0; k < trials.size(); ++k) {
        TrialResult r;
        if (!trials[k].failure.empty() || !ctl) {
          r.controller = cname;
          r.stop_reason = !trials[k].failure.empty() ? trials[k].failure : "no_learned_model";
          r.final_px = std::nan("");
        } else {
          try {
            if (servo.targets.given_as == "joints" && cname != "broyden") {
              // The controller's own model turns the target configuration into pixels.
              const Model& own = cname == "calibrated-visp" ? calibrated : learned;
              const std::vector<Observation> cmd = predictedObservations(own, trials[k].qt, trials[k].target);
              r = runServoTrial(world, *ctl, trials[k].q0, trials[k].qt, trials[k].target, so, &cmd);
            } else {
              r = runServoTrial(world, *ctl, trials[k].q0, trials[k].qt, trials[k].target, so);
            }
          } catch (const std::exception& e) {  // a controller that throws ends its trial only
            r = TrialResult();
            r.controller = cname;
            r.stop_reason = std::string("error:") + e.what();
            r.final_px = std::nan("");
          }
        }
        r.controller = cname;
        r.trial = static_cast<int>(k);
        vr.trials.push_back(std::move(r));
        progress.tick(var.name + " " + cname);
      }
      vr.stats.push_back(summarizeTrials(cname, vr.trials));
    }
    vr.servo_seconds = since(t0);

    // One trial seen by camera 0: the first converged trial of the first controller.
    const TrialResult* shown = nullptr;
    for (const TrialResult& t : vr.trials) {
      if (t.controller != servo.controllers.front() || t.q_path.size() < 2) continue;
      if (!shown) shown = &t;
      if (t.converged) {
        shown = &t;
        break;
      }
    }
    Image img;
    if (shown && world.setJoints(shown->q_path.front()) && world.image(0, img)) {
      const Trial& tr = trials[static_cast<std::size_t>(shown->trial)];
      auto view = [&](const Eigen::VectorXd& q, const std::string& cap) {
        world.setJoints(q);
        const std::vector<Observation> obs = world.observe();
        Image im;
        world.image(0, im);
        return drawViewPng(im, obs, tr.target, 0, cap);
      };
      vr.view_caption = "Camera '" + world.cameras()[0].name + "', controller " + shown->controller + ", trial " +
                        std::to_string(shown->trial) + " (" + shown->stop_reason + ").";
      vr.png_start = view(shown->q_path.front(), "start");
      vr.png_target = view(tr.qt, "target");
      vr.png_end = view(shown->q_path.back(), "end: " + std::to_string(shown->final_px).substr(0, 5) + " px");
      std::vector<std::string> frames;
      const std::size_t n = shown->q_path.size(), stride = std::max<std::size_t>(1, n / 40);
      for (std::size_t i = 0; i < n; i += stride)
        frames.push_back(view(shown->q_path[i], shown->controller + " step " + std::to_string(i) + ": " +
                                                    std::to_string(shown->error_px[i]).substr(0, 6) + " px"));
      for (int i = 0; i < 6; ++i) frames.push_back(frames.back());  // linger on the end
      vr.gif = makeGif(frames, scratch);
    }

    // Records.
    json jc = json::object();
    for (const ControllerStats& s : vr.stats) {
      json reasons = json::object();
      for (const auto& kv : s.reasons) reasons[kv.first] = kv.second;
      jc[s.name] = {{"trials", s.trials},
                    {"converged", s.converged},
                    {"success_rate", s.success_rate},
                    {"median_final_px", num(s.median_final_px)},
                    {"mean_final_px", num(s.mean_final_px)},
                    {"median_steps", num(s.median_steps)},
                    {"control_step_us", num(s.control_us_mean)},
                    {"stop_reasons", reasons}};
    }
    json jstages = json::array();
    for (const StageSummary& s : ls.stages)
      jstages.push_back({{"name", s.name}, {"cost_before", s.cost_before}, {"cost_after", s.cost_after},
                         {"rms_px_after", s.rms_px_after}, {"iterations", s.iterations}, {"seconds", s.seconds}});
    jvariants.push_back({{"name", var.name},
                         {"robot", spec.robot.name},
                         {"world", rw.backend},
                         {"seed", seed},
                         {"events", vr.events},
                         {"calibration", vr.calibration},
                         {"controllers", jc},
                         {"learning",
                          {{"method", lo.method},
                           {"ok", have_model},
                           {"error", learn_error},
                           {"samples", vr.samples},
                           {"observations", ls.observations},
                           {"rejected", ls.rejected},
                           {"train_mean_px", ls.train_mean_px},
                           {"test_samples", test.samples.size()},
                           {"test_mean_px", num(vr.test_mean_px)},
                           {"test_median_px", num(vr.test_median_px)},
                           {"stages", jstages},
                           {"warnings", ls.warnings}}},
                         {"timings", {{"collect_s", vr.collect_seconds}, {"learn_s", vr.learn_seconds},
                                      {"servo_s", vr.servo_seconds}}}});
    for (const TrialResult& t : vr.trials)
      for (std::size_t i = 0; i < std::max<std::size_t>(1, t.error_px.size()); ++i) {
        const double e = i < t.error_px.size() ? t.error_px[i] : std::nan("");
        csv << var.name << "," << t.controller << "," << t.trial << "," << i << ",";
        if (std::isfinite(e)) csv << e;
        csv << "," << (i < t.matched.size() ? t.matched[i] : 0) << "," << (t.converged ? 1 : 0) << "," << t.stop_reason
            << "\n";
      }
    if (!quiet)
      for (const ControllerStats& s : vr.stats)
        std::fprintf(stderr, "  %-18s %2d/%2d converged, median final %.3f px, median steps %.0f\n", s.name.c_str(),
                     s.converged, s.trials, s.median_final_px, s.median_steps);
    report.variants.push_back(std::move(vr));
  }
  report.seconds = since(t_run);

  json summary = {{"format", "durablevs-run/1"},
                  {"scenario", sc.name},
                  {"file", path},
                  {"seed", sc.seed},
                  {"world", report.backend},
                  {"seconds", report.seconds},
                  {"variants", jvariants}};
  // Per controller at the top level: plain names with one variant, "variant/controller" else.
  json top = json::object();
  for (const json& v : jvariants)
    for (auto it = v["controllers"].begin(); it != v["controllers"].end(); ++it)
      top[jvariants.size() == 1 ? it.key() : v["name"].get<std::string>() + "/" + it.key()] = it.value();
  summary["controllers"] = top;
  writeFileAtomic((fs::path(out_dir) / "summary.json").string(), summary.dump(2) + "\n");
  writeFileAtomic((fs::path(out_dir) / "trials.csv").string(), csv.str());
  writeFileAtomic((fs::path(out_dir) / "report.html").string(), renderReportHtml(report, scratch));
  std::error_code ec;
  fs::remove_all(scratch, ec);
  if (!quiet) std::cerr << "dvs run: wrote " << out_dir << "/{summary.json,trials.csv,report.html} in " << report.seconds << " s\n";
  return 0;
}

CommandRegistrar reg("run",
                     "Run a scenario: collect, learn, evaluate, servo with several controllers, and write "
                     "summary.json, trials.csv and report.html",
                     [](CLI::App& sub) {
                       auto path = std::make_shared<std::string>();
                       auto out = std::make_shared<std::string>();
                       auto backend = std::make_shared<std::string>("auto");
                       auto quiet = std::make_shared<bool>(false);
                       sub.add_option("scenario", *path, "scenario file (scenarios/*.yaml)")->required();
                       sub.add_option("--out", *out, "output folder (default: runs/<scenario name>)");
                       sub.add_option("--world", *backend, "world: auto (MuJoCo if built), mujoco, model")
                           ->check(CLI::IsMember({"auto", "mujoco", "model"}));
                       sub.add_flag("--quiet", *quiet, "no progress output");
                       return [=]() {
                         std::string dir = *out;
                         if (dir.empty()) dir = (fs::path("runs") / fs::path(*path).stem()).string();
                         return runScenario(*path, dir, *backend, *quiet);
                       };
                     });

}  // namespace
}  // namespace dvs::app
