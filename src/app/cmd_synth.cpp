// dvs synth: a synthetic dataset with its true model (for tests and experiments), of the
// world as drawn or after one change of it (a moved camera, a new marker, ...).
#include <iostream>
#include <random>
#include <stdexcept>

#include "commands.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"
#include "options.hpp"

namespace {

struct SynthArgs {
  dvs::SynthOptions o;
  std::string out, truth_out, test_out, change;
  int test_samples = 0;
  std::vector<double> lens;
  bool quiet = false;
};

dvs::app::CommandRegistrar synth_command("synth", "Write a synthetic dataset (and its true model) from a known robot, cameras and features",
                               [](CLI::App& app) {
  auto a = std::make_shared<SynthArgs>();
  app.add_option("--out", a->out, "dataset to write (JSON Lines)")->required();
  app.add_option("--truth-out", a->truth_out, "write the true model here");
  app.add_option("--test-out", a->test_out, "also write an independent test set here");
  app.add_option("--test-samples", a->test_samples, "samples in the test set (default 100 when --test-out)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--robot", a->o.robot, "ur5 | xarm6 | baxter | random | random7")->capture_default_str();
  app.add_option("--cameras", a->o.cameras, "number of cameras (1-4)")->capture_default_str()->check(CLI::Range(1, 4));
  app.add_option("--features", a->o.features, "number of features")->capture_default_str()->check(CLI::Range(1, 64));
  app.add_option("--samples", a->o.samples, "samples in the dataset")->capture_default_str()->check(CLI::Range(1, 1000000));
  app.add_option("--noise", a->o.noise_px, "pixel noise (std per axis)")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.0, 1000.0));
  app.add_option("--drop", a->o.drop_rate, "fraction of detections dropped")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.0, 1.0));
  app.add_option("--outliers", a->o.outlier_rate, "fraction of wrong detections")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.0, 1.0));
  app.add_option("--empty", a->o.empty_rate, "fraction of samples with nothing detected")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.0, 1.0));
  app.add_option("--focal", a->o.focal_scale, "focal length as a multiple of the image width")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.05, 100.0));
  app.add_flag("--random-focal", a->o.random_focal, "draw the focal length in [0.8, 3] x width");
  app.add_option("--width", a->o.width, "image width")->capture_default_str()->check(CLI::Range(16, 20000));
  app.add_option("--height", a->o.height, "image height")->capture_default_str()->check(CLI::Range(16, 20000));
  app.add_option("--babble", a->o.babble_rad, "joint babbling std (rad)")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.0, 3.2));
  app.add_flag("--marker-cube", a->o.marker_cube, "features are 12 corners of tags on three faces of a cube");
  app.add_flag("--planar", a->o.planar, "features lie in one plane (a grid; 4 = the corners of one tag)");
  app.add_option("--lens", a->lens, "every camera's lens distortion: K1,K2,P1,P2 (Brown-Conrady, OpenCV's)")
      ->delimiter(',')
      ->expected(4)
      ->check(dvs::app::Finite);
  app.add_flag("--seen-only", a->o.seen_only,
               "keep only samples in which half the features or more are detected, as dvs collect does (--empty still "
               "adds empty ones)");
  app.add_option("--round", a->o.round_px, "round pixels to this step (1 = whole pixels)")->capture_default_str()->check(dvs::app::Finite & CLI::Range(0.0, 100.0));
  dvs::app::addSeedOption(app, "--seed", a->o.seed, UINT64_MAX, "random seed (default 1)");
  app.add_option("--change", a->change,
                 "draw the samples after this change of the world: camera_moved, camera_added, camera_refocused, "
                 "marker_swapped or kinematics_changed (sized as dvs adapt's; the same --seed gives the same world "
                 "before it, and --truth-out writes the changed one)");
  app.add_flag("--quiet,-q", a->quiet, "print nothing");
  return [a]() {
    dvs::checkOutputPath(a->out, {}, "--out");
    if (!a->truth_out.empty()) dvs::checkOutputPath(a->truth_out, {}, "--truth-out");
    if (!a->test_out.empty()) dvs::checkOutputPath(a->test_out, {}, "--test-out");
    dvs::checkDistinctOutputs({{"--out", a->out}, {"--truth-out", a->truth_out}, {"--test-out", a->test_out}});
    if (a->lens.size() == 4) a->o.distortion = Eigen::Vector4d(a->lens[0], a->lens[1], a->lens[2], a->lens[3]);
    std::mt19937_64 rng(a->o.seed);
    dvs::Model truth = dvs::synthModel(a->o, rng);
    const Eigen::VectorXd home = dvs::synthHome(truth, a->o);
    std::vector<char> present;
    std::string changed;
    if (!a->change.empty()) {
      dvs::ChangeKind k;
      try {
        k = dvs::changeKindFromString(a->change);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(std::string("--change: ") + e.what());
      }
      // its own stream (as in dvs adapt): the samples come from the same stream as without it
      std::mt19937_64 crng(dvs::changeSeed(a->o.seed, k));
      const dvs::WorldChange c = dvs::randomChange(k, truth, home, crng);
      truth = dvs::applyChange(truth, c, present);
      changed = c.describe();
    }
    const dvs::Dataset d = dvs::synthDataset(truth, home, a->o, a->o.samples, rng, present);
    dvs::writeDataset(a->out, d);
    if (!a->truth_out.empty()) dvs::writeModel(a->truth_out, truth, R"({"source":"dvs synth"})");
    if (!a->test_out.empty()) {
      const dvs::Dataset test =
          dvs::synthHeldOut(truth, home, a->o, a->test_samples > 0 ? a->test_samples : 100, rng, present);
      dvs::writeDataset(a->test_out, test);
    }
    if (!a->quiet) {
      const auto ev = dvs::evaluate(truth, d);
      std::cerr << "wrote " << a->out << ": " << d.samples.size() << " samples, " << d.numObservations()
                << " detections; noise floor of the true model " << ev.overall.mean << " px (mean)\n";
      if (!changed.empty()) std::cerr << "the world changed before them: " << changed << "\n";
    }
    return 0;
  };
});

}  // namespace
