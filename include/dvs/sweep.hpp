// The learner over many synthetic datasets (issue 7's measure): arms x markers x cameras x noise
// levels x seeds, each learned from its training samples and judged on held-out samples of the
// same world, as a ratio to the true model's error there (1 = the noise floor). It is how a
// change to the learner is checked against every kind of dataset at once, not one lucky seed.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "dvs/learn.hpp"
#include "dvs/synth.hpp"

namespace dvs {

/// Issue 7's bound: every dataset learned within this ratio to the noise floor.
inline constexpr double kSweepTargetRatio = 1.10;

/// What is on the end effector, and how many cameras look at it.
struct SweepSetup {
  /// "tag": the 4 corners of one square tag (coplanar), in the samples that see it, as dvs
  /// collect keeps them; "cube": three tags on the faces of a cube (12 corners); "cloud":
  /// SweepOptions::features points scattered in a 4 cm cube.
  std::string marker = "cloud";
  int cameras = 2;  ///< 1..4
  /// "tag, 1 camera"
  std::string name() const;
  bool operator==(const SweepSetup& o) const { return marker == o.marker && cameras == o.cameras; }
};

struct SweepOptions {
  std::vector<std::string> robots{"ur5", "xarm6", "baxter"};
  std::vector<SweepSetup> setups{{"tag", 1}, {"tag", 2}, {"cube", 2}, {"cloud", 2}};
  std::vector<double> noise_px{0.1, 0.3, 1.0};
  int seeds = 8;            ///< datasets per (robot, setup, noise); dataset s uses seed + s
  std::uint64_t seed = 1;
  int train_samples = 50;
  int test_samples = 100;   ///< held out, without outliers
  int features = 12;        ///< of a cloud
  double drop_rate = 0.05;  ///< detections dropped at random
  /// Training detections replaced by a wrong pixel (8-68 px off on each axis, as dvs synth
  /// --outliers makes them); the held-out samples have none.
  double outlier_rate = 0;
  double babble_rad = 0.3;  ///< joint babbling around home
  LearnOptions learn;       ///< its seed is set per dataset
  /// Also learn each dataset from its true model (learnFrom): the optimum of the same fit nearest
  /// the truth. A dataset above 1.10x whose fit from the truth is above too is one whose 50
  /// samples do not determine the model better, whatever the starts; one whose fit from the
  /// truth is within is one the learner's own starts missed. About doubles the time.
  bool truth_start = false;
  int jobs = 1;             ///< datasets learned side by side (threads); the rows do not depend on it
  /// Returns an empty string when valid, else what is wrong.
  std::string validate() const;
  /// The datasets it makes: robots x setups x noise levels x seeds.
  std::size_t count() const;
  /// The index of s in `setups`; setups.size() when it is not there.
  std::size_t setupIndex(const SweepSetup& s) const;
};

/// One dataset and its learned model.
struct SweepRow {
  std::string robot;
  SweepSetup setup;
  double noise_px = 0;
  std::uint64_t seed = 0;
  bool learned = false;
  std::string refused;  ///< why learn() refused (empty when learned)
  double test_mean_px = std::numeric_limits<double>::quiet_NaN();  ///< the learned model's on the held-out samples
  double floor_px = std::numeric_limits<double>::quiet_NaN();      ///< the true model's on the same detections
  /// LearnSummary::expected_ratio: what the learner forecast of ratio()
  double forecast_ratio = std::numeric_limits<double>::quiet_NaN();
  double train_mean_px = std::numeric_limits<double>::quiet_NaN();
  std::size_t rejected = 0;  ///< training detections set aside as outliers
  int starts = 0;            ///< full fits tried (LearnSummary::starts_tried)
  int unplaced = 0;          ///< features training could not place: judged apart, as dvs eval does
  double seconds = 0;        ///< learn()'s wall time
  /// SweepOptions::truth_start: the model learned from the true model (learnFrom), its mean error
  /// on the held-out samples over the floor (NaN: not asked, or its fit failed the judge)
  double truth_start_ratio = std::numeric_limits<double>::quiet_NaN();
  /// LearnSummary::noise_px: the per-axis noise level stage A read, which the judge holds the
  /// fit to (noise_px is the truth's; NaN: refused)
  double noise_read_px = std::numeric_limits<double>::quiet_NaN();
  double ratio() const { return test_mean_px / floor_px; }
};

struct SweepResult {
  std::vector<SweepRow> rows;  ///< in the order robots x setups x noise levels x seeds
  /// CSV with the header
  /// robot,marker,cameras,noise_px,seed,learned,ratio,forecast_ratio,train_mean_px,test_mean_px,floor_px,rejected,starts,seconds,truth_start_ratio,noise_read_px
  /// ("nan" for a refused dataset's numbers, and for truth_start_ratio when not asked).
  std::string csv() const;
};

/// Reads a sweep.csv that dvs sweep wrote (a baseline to compare a sweep with): every column is
/// read, `seconds` too; a file written before the last columns (its header the first 14 or 15)
/// is read without them.
/// FormatError "FILE:LINE: ..." for a header or row it cannot read.
std::vector<SweepRow> readSweepCsv(const std::string& path);

/// One setup's datasets (or all of them) against the same datasets of a baseline, paired by
/// robot, setup, noise level and seed: what a change to the learner did to each.
struct SweepDelta {
  std::string setup;      ///< SweepSetup::name(), or "all"
  int paired = 0;         ///< datasets in both
  int changed = 0;        ///< of those, with another ratio or learned / refused
  int both_learned = 0;   ///< learned in both: mean_delta and se_delta are over these
  double mean_delta = std::numeric_limits<double>::quiet_NaN();  ///< mean of ratio now - ratio before
  double se_delta = std::numeric_limits<double>::quiet_NaN();    ///< its standard error
  /// the largest ratio now - before among the changed datasets learned in both (NaN: none)
  double worst_rise = std::numeric_limits<double>::quiet_NaN();
  std::string worst;       ///< which dataset: "ur5, 1 px, seed 5"
  int newly_refused = 0;   ///< learned before, refused now
  int newly_learned = 0;   ///< refused before, learned now
  int newly_above = 0;     ///< within 1.10x before, above now
  int newly_within = 0;    ///< above 1.10x before, within now
};
struct SweepComparison {
  std::vector<SweepDelta> setups;  ///< in the sweep's order of setups
  SweepDelta all;
  int unpaired = 0;  ///< datasets of the sweep the baseline does not have
};
SweepComparison compareSweeps(const SweepResult& now, const std::vector<SweepRow>& before, const SweepOptions& o);

/// Reads a sweep file (scenarios/learner.yaml):
///   name: learner                # optional
///   description: "..."           # optional
///   seed: 1
///   sweep:
///     robots: [ur5, xarm6, baxter]
///     setups: [{marker: tag, cameras: 1}, {marker: tag, cameras: 2}, {marker: cube, cameras: 2}, {marker: cloud, cameras: 2}]
///     noise_px: [0.1, 0.3, 1.0]
///     seeds: 8
///     train_samples: 50          # optional
///     test_samples: 100          # optional
///     world: {features: 12, drop_rate: 0.05, babble_rad: 0.3}   # optional
///     truth_start: true          # optional (false): also learn each dataset from its true model
/// Unknown keys and bad values are FormatErrors "FILE:LINE: ... 'sweep.key'".
SweepOptions loadSweepSpec(const std::string& path);

/// The synthetic world of one dataset (synth.hpp): the setup's marker and cameras, and the
/// training detections' outlier rate. Its samples are those `dvs synth` writes for the same
/// options and seed (pixels to 10 digits; its --test-out without outliers, as the held-out
/// samples), so a row can be looked into with dvs synth, learn and eval.
SynthOptions sweepSynthOptions(const SweepOptions& o, const std::string& robot, const SweepSetup& s, double noise_px,
                               std::uint64_t seed);

/// Learns every dataset. `progress` (may be empty) receives one line per dataset, as it ends
/// (with jobs > 1 not in the rows' order). A refusal of learn() is a row, not an error.
/// Throws std::invalid_argument for invalid options.
SweepResult runSweep(const SweepOptions& o, const std::function<void(const std::string&)>& progress = {});

}  // namespace dvs
