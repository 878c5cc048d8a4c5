// dvs collect: random joint babbling around home in a simulated world, recording joint
// angles and detected marker corners as a dataset (FORMATS.md).
#include <sys/stat.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <random>
#include <optional>
#include <set>
#include <sstream>

#include "commands.hpp"
#include "progress.hpp"
#include "dvs/formats.hpp"
#include "dvs/runner.hpp"
#include "dvs/scenario.hpp"
#include "options.hpp"

#ifdef DVS_MUJOCO_ENABLED
#include "dvs_mujoco/draw.hpp"
#include "dvs_mujoco/mujoco_world.hpp"
#endif

namespace dvs::app {
namespace {

struct CollectArgs {
  std::string scenario, out, images, truth_out;
  int samples = -1;       // -1: not given (the scenario's)
  std::optional<unsigned> seed;
  double babble = -1;     // -1: not given
  bool quiet = false;
};

#ifdef DVS_MUJOCO_ENABLED
void makeDirs(const std::string& dir) {
  std::string cur;
  for (std::size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!cur.empty() && ::mkdir(cur.c_str(), 0755) != 0 && errno != EEXIST)
        throw std::runtime_error(dir + ": cannot create folder");
    }
    if (i < dir.size()) cur += dir[i];
  }
}
#endif

int runCollect(const CollectArgs& a) {
  // the arguments and the scenario are checked first, with or without the simulator
  checkOutputPath(a.out, {a.scenario}, "--out");
  if (!a.truth_out.empty()) checkOutputPath(a.truth_out, {a.scenario}, "--truth-out");
  checkDistinctOutputs({{"--out", a.out}, {"--truth-out", a.truth_out}});
  if (!a.images.empty()) checkOutputFolder(a.images, {a.scenario}, "--images");
  const Scenario sc = loadScenario(a.scenario);
#ifndef DVS_MUJOCO_ENABLED
  (void)sc;
  throw std::runtime_error("dvs was built without the MuJoCo plugin (MuJoCo, OSMesa, OpenCV or apriltag missing): collect is unavailable");
#else
  // the options were range-checked by the parser: given means used, never a silent fallback
  const int n_samples = a.samples > 0 ? a.samples : sc.collect.samples;
  const unsigned seed = a.seed ? *a.seed : sc.seed;
  if (sc.collect.up_to > 0 && a.samples <= 0 && !a.quiet)
    std::fprintf(stderr,
                 "dvs collect: the scenario's collect.up_to (%d) is for dvs run, which learns between rounds and "
                 "collects what the forecast asks for; collecting collect.samples (%d) here (dvs learn then says how "
                 "many samples would give 1.05x)\n",
                 sc.collect.up_to, n_samples);
  const double sigma = a.babble >= 0 ? a.babble : sc.collect.babble_rad;
  if (!a.images.empty()) makeDirs(a.images);

  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<sim::MujocoWorld> world_ptr;
  try {
    world_ptr = std::make_unique<sim::MujocoWorld>(sc.world);
  } catch (const std::exception& e) {
    throw std::runtime_error(a.scenario + ": world: the simulated world could not be built: " + e.what());
  }
  sim::MujocoWorld& world = *world_ptr;
  const int nc = static_cast<int>(world.cameras().size());

  std::mt19937_64 rng(seed);
  ProgressBar bar(!a.quiet && stderrIsTerminal());
  BabbleOptions bo;
  bo.samples = n_samples;
  bo.sigma_rad = sigma;
  bo.squares = markerSquares(sc.world.marker);
  BabbleStats st;
  std::vector<Image> imgs(nc);
  const std::vector<CameraInfo> cams = world.cameras();
  // with --images, also what a real rig records (the input of dvs detect): plain images in one
  // folder per camera with their time stamps, and the joint log
  std::ostringstream joint_log;
  std::vector<std::ostringstream> stamps(nc);
  joint_log.precision(17);
  if (!a.images.empty()) {
    joint_log << "t";
    for (int i = 0; i < world.dof(); ++i) joint_log << ",q" << i;
    joint_log << "\n";
    for (int c = 0; c < nc; ++c) {
      makeDirs(a.images + "/" + cams[c].name);
      stamps[c] << "file,t\n";
    }
  }
  Dataset data = collectBabble(world, bo, rng, &st, [&](Sample& s, int k, const BabbleStats& so_far) {
    // the world is still at this sample: its images are current
    s.t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!a.images.empty()) {
      char name[64], stamp[64];
      std::snprintf(stamp, sizeof stamp, "%.9f", s.t);
      for (int c = 0; c < nc; ++c) {
        world.image(c, imgs[c]);
        std::snprintf(name, sizeof name, "/sample_%04d_", k);
        sim::writeAnnotatedPng(a.images + name + cams[c].name + ".png", imgs[c], s.obs, c);
        std::snprintf(name, sizeof name, "sample_%04d.png", k);
        sim::writeAnnotatedPng(a.images + "/" + cams[c].name + "/" + name, imgs[c], {}, c);
        stamps[c] << name << "," << stamp << "\n";
      }
      joint_log << stamp;
      for (int i = 0; i < s.q.size(); ++i) joint_log << "," << s.q[i];
      joint_log << "\n";
    }
    bar.draw("collect", k + 1, n_samples, std::to_string(so_far.attempts) + " babbles");
  });
  bar.finish();
  const long attempts = st.attempts, collisions = st.collisions, too_few = st.too_few;
  if (static_cast<int>(data.samples.size()) < n_samples)
    throw std::runtime_error("collect: only " + std::to_string(data.samples.size()) + " of " + std::to_string(n_samples) +
                             " samples after " + std::to_string(attempts) + " babbles (" + std::to_string(collisions) +
                             " in collision, " + std::to_string(too_few) +
                             " with fewer than half of the features seen): are the cameras looking at the marker?");
  std::vector<long> per_camera(nc, 0);
  for (const Sample& s : data.samples)
    for (const Observation& o : s.obs) ++per_camera[o.camera];
  writeDataset(a.out, data);
  if (!a.images.empty()) {
    writeFileAtomic(a.images + "/joints.csv", joint_log.str());
    for (int c = 0; c < nc; ++c) writeFileAtomic(a.images + "/" + cams[c].name + "/stamps.csv", stamps[c].str());
  }
  if (!a.truth_out.empty())
    writeModel(a.truth_out, world.truth(),
               "{\"source\":\"dvs collect: true model of the simulated world\",\"scenario\":\"" + sc.name + "\"}");
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int missing = 0;
  for (int c = 0; c < nc; ++c) {
    if (per_camera[c] == 0) {
      std::cerr << "dvs collect: warning: camera '" << data.cameras[c].name << "' never saw the marker\n";
      ++missing;
    }
  }
  if (!a.quiet) {
    std::fprintf(stderr, "dvs collect: %zu samples from %ld babbles (%.0f%% kept; %ld in collision, %ld saw too little) in %.2f s, seed %u\n",
                 data.samples.size(), attempts, 100.0 * data.samples.size() / attempts, collisions, too_few, secs, seed);
    for (int c = 0; c < nc; ++c)
      std::fprintf(stderr, "  camera '%s': %ld corner detections (%.1f per sample)\n", data.cameras[c].name.c_str(),
                   per_camera[c], static_cast<double>(per_camera[c]) / data.samples.size());
    std::fprintf(stderr, "  wrote %s%s%s\n", a.out.c_str(), a.truth_out.empty() ? "" : (", " + a.truth_out).c_str(),
                 a.images.empty() ? "" : (", images in " + a.images).c_str());
  }
  return missing > 0 ? 3 : 0;
#endif
}

CommandRegistrar collect_command("collect",
                     "Collect a dataset by random joint babbling in a simulated world (MuJoCo + AprilTag).\n"
                     "Keeps a sample when at least half of the features are detected by some camera. Exit status 3\n"
                     "when a camera never saw the marker (named on stderr), 2 on errors.",
                     [](CLI::App& sub) -> std::function<int()> {
                       auto a = std::make_shared<CollectArgs>();
                       sub.add_option("scenario", a->scenario, "Scenario file (scenarios/*.yaml)")->required();
                       sub.add_option("--samples,-n", a->samples, "Number of samples to keep (default: the scenario's collect.samples)")
                           ->check(CLI::Range(1, kMaxRunSamples));
                       sub.add_option("--out,-o", a->out, "Dataset to write (JSON Lines)")->required();
                       addSeedOption(sub, "--seed", a->seed, 0xffffffffULL, "Random seed (default: the scenario's seed)");
                       sub.add_option("--babble", a->babble, "Babble standard deviation per joint, radians (default: the scenario's, 0.3)")
                           ->check(Finite & CLI::Range(0.0, 3.2));
                       sub.add_option("--images", a->images,
                                      "Folder for PNGs of every camera with the detected corners drawn (sample_NNNN_CAMERA.png),\n"
                                      "and what a real rig would record, the input of 'dvs detect': plain images in one folder\n"
                                      "per camera (CAMERA/sample_NNNN.png, time stamps in CAMERA/stamps.csv) and the joint log\n"
                                      "joints.csv (t,q0,q1,...; seconds, radians)");
                       sub.add_option("--truth-out", a->truth_out, "Write the true model of the world (model format) here");
                       sub.add_flag("--quiet,-q", a->quiet, "No progress bar or summary");
                       return [a] { return runCollect(*a); };
                     });

}  // namespace
}  // namespace dvs::app
