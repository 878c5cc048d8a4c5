// The paper's online-adaptation experiment (Fig. 3a-c) as a library function: learn a model in
// one world, change the world (world_change.hpp), re-learn only the changed module (refit.hpp)
// from 0, 1, 2, ... new samples of the changed world, and measure the reconstruction error on
// held-out samples of the changed world next to the true model's error on the same samples
// (the noise floor). The worlds are synthetic (synth.hpp): the true model is known.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "dvs/learn.hpp"
#include "dvs/formats.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"

namespace dvs {

/// How the n new samples are chosen: babbled at random (the paper's measure), or planned by
/// the system from a set of babbled candidates with the old model (plan.hpp).
enum class SampleChoice { Random, Planned };
std::string toString(SampleChoice c);

struct AdaptationOptions {
  std::vector<std::string> robots{"ur5", "xarm6"};
  std::vector<ChangeKind> changes = allChangeKinds();
  std::vector<int> new_samples{0, 1, 2, 3, 5, 10, 15, 20, 25};  ///< refit from the first n new samples
  int seeds = 5;                 ///< runs per robot; run s uses seed + s
  std::uint64_t seed = 1;
  int train_samples = 50;        ///< samples the first model is learned from
  int test_samples = 100;        ///< held-out samples of the changed world
  SynthOptions synth;            ///< the world (cameras, features, noise); robot and seed are set per run
  LearnOptions learn;            ///< for the first model and the refits
  RefitPrior prior;              ///< the refits' small-change prior
  /// A moved camera's shift and turn, times this: 1 is the bump (1-3 cm, 1-3 degrees),
  /// 5 a camera knocked over and set up again (5-15 cm, 5-15 degrees).
  double bump_scale = 1;
  /// Random, planned or both: each adds a curve; planned samples are picked from
  /// `candidates` babbled configurations of the changed world.
  std::vector<SampleChoice> sampling{SampleChoice::Random};
  int candidates = 40;
  /// Whether `sampling` asks for planned samples.
  bool plans() const;
  bool from_true_model = false;  ///< refit the true first model instead of a learned one (a
                                 ///< check that isolates the refit from learning's own error)
  /// Returns an empty string when valid, else what is wrong.
  std::string validate() const;
};

/// One refit: robot, change, seed, n new samples; the refitted model's mean error on the
/// held-out samples of the changed world and the true model's (floor_px). test_mean_px is NaN
/// when there is no model to evaluate: the refit refused (too few detections for the module;
/// `note` says why) or, with 0 samples, the old model cannot predict a new camera or marker.
struct AdaptationRow {
  std::string robot;
  ChangeKind change = ChangeKind::camera_moved;
  std::uint64_t seed = 0;
  int new_samples = 0;
  SampleChoice sampling = SampleChoice::Random;
  double test_mean_px = 0, floor_px = 0;
  double refit_seconds = 0;
  /// New features the samples saw once (refit's unplaced_features): their detections are left
  /// out of test_mean_px and floor_px, as dvs eval reports such features apart.
  int unplaced = 0;
  /// What the refit forecast of its ratio (refit()'s RefitForecast, at the candidates'
  /// configurations of the changed world, with the learned model's own forecast); NaN without.
  double forecast_ratio = std::numeric_limits<double>::quiet_NaN();
  /// The size of change the refit's samples chose (LearnSummary::prior_scale): 1 for a bump,
  /// RefitPrior::wide for a module that moved further.
  double prior_scale = 1;
  std::string note;
  double ratio() const { return test_mean_px / floor_px; }
};

struct AdaptationResult {
  std::vector<AdaptationRow> rows;
  /// CSV text of the rows of one sampling, with the header
  /// robot,change,seed,new_samples,test_mean_px,floor_px ("nan" where test_mean_px is NaN).
  std::string csv(SampleChoice sampling = SampleChoice::Random) const;
  /// Mean over seeds of test_mean_px / floor_px for (robot, change, n, sampling); NaN when no
  /// seed has a number. Throws std::invalid_argument when no row matches.
  double meanRatio(const std::string& robot, ChangeKind change, int new_samples,
                   SampleChoice sampling = SampleChoice::Random) const;
};

/// Reads an adaptation experiment file (scenarios/adaptation.yaml):
///   name: adaptation             # optional
///   description: "..."           # optional
///   seed: 1
///   adaptation:
///     robots: [ur5, xarm6]
///     changes: [camera_moved, camera_added, camera_refocused, marker_swapped, kinematics_changed]
///     new_samples: [0, 1, 2, 3, 5, 10, 15, 20, 25]
///     seeds: 5
///     train_samples: 50
///     test_samples: 100
///     world: {cameras: 2, features: 12, noise_px: 0.3, drop_rate: 0.05, babble_rad: 0.3}
///     sampling: [random, planned]   # optional, default [random]
///     candidates: 40                # optional: babbled configurations planned samples come from
///     bump_scale: 1                 # optional: a moved camera's shift and turn, times this
/// Unknown keys and bad values are FormatErrors "FILE:LINE: ... 'adaptation.key'".
AdaptationOptions loadAdaptationSpec(const std::string& path);

/// The modules to re-learn after a change of kind k (new cameras and features are implied by
/// the data): a moved camera's pose; a refocused camera's pose and intrinsics; the kinematics
/// and the structure after changed links (the last link lives in the structure).
RefitModules modulesFor(const WorldChange& c);

/// Runs the experiment. `progress` (may be empty) receives one line per robot and seed.
/// Throws std::invalid_argument for invalid options, and what learn() throws.
AdaptationResult runAdaptation(const AdaptationOptions& o,
                               const std::function<void(const std::string&)>& progress = {});

}  // namespace dvs
