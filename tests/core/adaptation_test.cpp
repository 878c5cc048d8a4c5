// Online adaptation (issue 8): changes of the world, refit of one module with new cameras and
// features and a small-change prior, and the Fig. 3 targets on small cases, each as a ratio to
// the true model's error on the same held-out samples of the changed world.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dvs/adapt.hpp"
#include "dvs/adaptation.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/learn.hpp"
#include "dvs/model_world.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"

namespace dvs {
namespace {

AdaptationOptions small(ChangeKind k, std::vector<int> n) {
  AdaptationOptions o;
  o.robots = {"ur5"};
  o.changes = {k};
  o.new_samples = std::move(n);
  o.seeds = 3;
  o.seed = 101;
  return o;
}

void expectRatio(const AdaptationResult& r, ChangeKind k, int n, double limit,
                 SampleChoice sampling = SampleChoice::Random) {
  const double ratio = r.meanRatio("ur5", k, n, sampling);
  EXPECT_LE(ratio, limit) << toString(k) << " from " << n << " " << toString(sampling) << " samples\n"
                          << r.csv(sampling);
  for (const AdaptationRow& row : r.rows) {
    if (row.new_samples == n && row.change == k && row.sampling == sampling) {
      EXPECT_TRUE(std::isfinite(row.test_mean_px)) << row.note;
    }
  }
}

// Fig. 3a-c on UR5, 3 seeds, every kind of change (one learned model per seed). The issue's
// targets from 2 samples (1.2x moved, 1.5x added or swapped) are not reached: from 2 babbled
// samples even a refit of the true model gives ~1.5x for a moved camera (the pose's rotation
// about the line through the two marker positions is barely seen); 3 samples are checked.
TEST(Adaptation, Fig3TargetsOnUr5) {
  AdaptationOptions o = small(ChangeKind::camera_moved, {3, 5, 10});
  o.changes = allChangeKinds();
  const AdaptationResult r = runAdaptation(o);
  expectRatio(r, ChangeKind::camera_moved, 3, 1.2);
  expectRatio(r, ChangeKind::camera_moved, 10, 1.05);
  expectRatio(r, ChangeKind::camera_added, 3, 1.6);
  expectRatio(r, ChangeKind::camera_added, 5, 1.1);
  expectRatio(r, ChangeKind::marker_swapped, 3, 1.3);
  expectRatio(r, ChangeKind::marker_swapped, 5, 1.1);
  expectRatio(r, ChangeKind::camera_refocused, 10, 1.1);
  expectRatio(r, ChangeKind::kinematics_changed, 10, 1.2);
}

// The same with the new samples planned by the system (plan.hpp) from 40 babbled candidates:
// the 2-sample targets for a new camera and a new marker (1.5x), and its 5- and
// 10-sample ones. A new marker from 5 samples stays at ~1.11x: each of its features has 3
// unknowns and is seen about 7 times (2 cameras, a quarter of the views self-occluded), so
// even the true model's other modules leave 3/14 of the noise variance, sqrt(1 + 3/14) = 1.10,
// before leverage; 1.15 is asserted there.
TEST(Adaptation, PlannedSamplesReachTheTargetsOnUr5) {
  AdaptationOptions o = small(ChangeKind::camera_moved, {2, 5, 10});
  o.changes = allChangeKinds();
  o.sampling = {SampleChoice::Planned};
  const AdaptationResult r = runAdaptation(o);
  expectRatio(r, ChangeKind::camera_moved, 10, 1.05, SampleChoice::Planned);
  expectRatio(r, ChangeKind::camera_added, 2, 1.5, SampleChoice::Planned);
  expectRatio(r, ChangeKind::camera_added, 5, 1.1, SampleChoice::Planned);
  expectRatio(r, ChangeKind::marker_swapped, 2, 1.5, SampleChoice::Planned);
  expectRatio(r, ChangeKind::marker_swapped, 5, 1.15, SampleChoice::Planned);
  expectRatio(r, ChangeKind::kinematics_changed, 10, 1.2, SampleChoice::Planned);
  expectRatio(r, ChangeKind::camera_refocused, 10, 1.1, SampleChoice::Planned);
}

// A moved camera from 2 planned samples, the bump (1-3 cm, 1-3 degrees), 10 UR5 seeds:
// the refit's prior is a bump of that size (1% of the distance, 0.02 rad) or one five times
// larger, whichever the samples make likelier. Measured: 1.127x the floor on these seeds, where
// one prior between the two sizes (5%, 0.05 rad, the default before) gives 1.189x (20 seeds of
// scenarios/adaptation.yaml: 1.185 against 1.270). The 1.2x asserted is the target, 2.8
// standard errors of these 10 seeds' mean above what they give.
TEST(Adaptation, AMovedCameraFromTwoPlannedSamplesWithinTheTarget) {
  AdaptationOptions o = small(ChangeKind::camera_moved, {2});
  o.seeds = 10;
  o.sampling = {SampleChoice::Planned};
  const AdaptationResult two_sizes = runAdaptation(o);
  o.prior.camera_shift = 0.05;
  o.prior.camera_turn_rad = 0.05;
  o.prior.wide = 1;
  const AdaptationResult one_size = runAdaptation(o);
  expectRatio(two_sizes, ChangeKind::camera_moved, 2, 1.2, SampleChoice::Planned);
  EXPECT_LT(two_sizes.meanRatio("ur5", ChangeKind::camera_moved, 2, SampleChoice::Planned),
            one_size.meanRatio("ur5", ChangeKind::camera_moved, 2, SampleChoice::Planned))
      << two_sizes.csv(SampleChoice::Planned) << one_size.csv(SampleChoice::Planned);
}

// The choice of size by the evidence: the same refits (2 planned samples of 40 candidates) after
// the bumps and after bumps five times larger (AdaptationOptions::bump_scale 5: 5-15 cm,
// 5-15 degrees), 8 UR5 seeds. The samples choose the bump's size for most of the first and the
// larger size for most of the second (measured: 8 of 8 each); for the larger bumps the two sizes
// beat the bump's size alone (measured: 1.78x against 2.80x; the bumps 1.18x).
TEST(Adaptation, TheSamplesChooseTheSizeOfTheChange) {
  AdaptationOptions o = small(ChangeKind::camera_moved, {2});
  o.seeds = 8;
  o.seed = 301;
  o.sampling = {SampleChoice::Planned};
  auto chose = [](const AdaptationResult& r, double scale) {
    int n = 0;
    for (const AdaptationRow& row : r.rows) n += row.prior_scale == scale;
    return n;
  };
  const AdaptationResult bumps = runAdaptation(o);
  o.bump_scale = 5;
  const AdaptationResult knocks = runAdaptation(o);
  o.prior.wide = 1;
  const AdaptationResult tight = runAdaptation(o);
  EXPECT_GE(chose(bumps, 1.0), o.seeds * 3 / 4) << bumps.csv(SampleChoice::Planned);
  EXPECT_GE(chose(knocks, RefitPrior().wide), o.seeds * 3 / 4) << knocks.csv(SampleChoice::Planned);
  EXPECT_LT(knocks.meanRatio("ur5", ChangeKind::camera_moved, 2, SampleChoice::Planned),
            tight.meanRatio("ur5", ChangeKind::camera_moved, 2, SampleChoice::Planned))
      << knocks.csv(SampleChoice::Planned) << tight.csv(SampleChoice::Planned);
}

// The detector on the true model: no false alarm in 5000 frames of an unchanged world with
// 0.3 px noise, 1% false detections and a camera that loses the marker for 600 frames; then each
// change is seen within 3 frames and named (a camera's pose; a new camera; new features).
// A refit forecasts its own error on new samples (refit()'s RefitForecast, at babbled
// configurations of the changed world, with the learned model's own forecast): over 8 UR5
// seeds, where the samples determine the module (a camera's pose, a new camera, a refocused
// camera from 3, 5 and 10 samples; the links from 10), the measured ratio less the forecast
// averages zero within three standard errors of these paired differences, over them all and
// over the refits from 10 samples alone (where the learned model's own error is most of it: a
// forecast that leaves it out is 0.02 low, 3.5 standard errors). Where the samples do not
// determine the module (the links from 3 samples: 30 parameters, 3 views) the first-order
// forecast is low (about 10x where 50-120x is measured), but it says so: far above the floor.
TEST(Adaptation, ARefitForecastsItsErrorOnNewSamples) {
  AdaptationOptions o = small(ChangeKind::camera_moved, {3, 5, 10});
  o.changes = {ChangeKind::camera_moved, ChangeKind::camera_added, ChangeKind::camera_refocused,
               ChangeKind::kinematics_changed};
  o.seeds = 8;
  const AdaptationResult r = runAdaptation(o);
  // measured less forecast, its mean over the rows of `which` and that mean's standard error
  auto paired = [&](auto which, const char* what) {
    std::vector<double> diff;
    for (const AdaptationRow& row : r.rows) {
      if (!which(row)) continue;
      EXPECT_TRUE(std::isfinite(row.ratio()) && std::isfinite(row.forecast_ratio))
          << toString(row.change) << " from " << row.new_samples << ": " << row.note;
      EXPECT_GE(row.forecast_ratio, 1.0);
      diff.push_back(row.ratio() - row.forecast_ratio);
    }
    double mean = 0, ss = 0;
    for (double d : diff) mean += d / diff.size();
    for (double d : diff) ss += (d - mean) * (d - mean);
    const double se = std::sqrt(ss / (diff.size() - 1) / diff.size());
    EXPECT_LE(std::abs(mean), 3 * se) << what << ": measured less forecast " << mean << " (standard error " << se
                                      << ", " << diff.size() << " refits)";
    return diff.size();
  };
  const auto determined = [](const AdaptationRow& row) {
    return row.change != ChangeKind::kinematics_changed || row.new_samples >= 10;
  };
  EXPECT_EQ(paired(determined, "every determined refit"), 8u * 3 * 3 + 8u);
  EXPECT_EQ(paired([](const AdaptationRow& row) { return row.new_samples == 10; }, "from 10 samples"), 8u * 4);
  for (const AdaptationRow& row : r.rows)
    if (row.change == ChangeKind::kinematics_changed && row.new_samples == 3 && std::isfinite(row.ratio())) {
      EXPECT_GT(row.forecast_ratio, 2.0) << "seed " << row.seed << ": measured " << row.ratio();
      EXPECT_GT(row.ratio(), 2.0) << "seed " << row.seed;
    }
}

TEST(ChangeDetection, QuietOnNoiseAndFalseDetectionsThenNamesEachChange) {
  SynthOptions so;
  std::mt19937_64 rng(9);
  const Model truth = synthModel(so, rng);
  const Eigen::VectorXd home = synthHome(truth, so);
  ModelWorldOptions wo;
  wo.noise_px = 0.3;
  wo.seed = 10;
  ChangeDetectorOptions co;
  co.noise_px = 0.3 * 1.2533;  // mean radius of the 2-D noise
  std::normal_distribution<double> N(0.0, 0.15);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto frame = [&](ModelWorld& w, int k, bool lose_camera1) {
    Eigen::VectorXd q = home;
    for (int i = 0; i < q.size(); ++i) q[i] += N(rng);
    w.setJoints(q);
    std::vector<Observation> obs;
    for (Observation o : w.observe()) {
      if (lose_camera1 && o.camera == 1) continue;
      if (U(rng) < 0.01) {  // a false detection
        o.u += 40 * (U(rng) - 0.5) + 10;
        o.v += 40 * (U(rng) - 0.5) - 10;
      }
      obs.push_back(o);
    }
    (void)k;
    return std::make_pair(q, obs);
  };
  {
    ModelWorld w(truth, {}, home, wo);
    ChangeDetector det(truth, co);
    int alarms = 0;
    for (int k = 0; k < 5000; ++k) {
      const auto [q, obs] = frame(w, k, k >= 2000 && k < 2600);
      alarms += det.add(q, obs);
    }
    EXPECT_EQ(alarms, 0);
  }
  for (ChangeKind kind : {ChangeKind::camera_moved, ChangeKind::camera_added, ChangeKind::marker_swapped}) {
    ModelWorld w(truth, {}, home, wo);
    ChangeDetector det(truth, co);
    for (int k = 0; k < 20; ++k) {
      const auto [q, obs] = frame(w, k, false);
      ASSERT_FALSE(det.add(q, obs)) << det.describe();
    }
    std::mt19937_64 crng(11);
    const WorldChange change = randomChange(kind, truth, home, crng);
    w.change(change);
    int seen = -1;
    for (int k = 0; k < 3 && seen < 0; ++k) {
      const auto [q, obs] = frame(w, k, false);
      if (det.add(q, obs)) seen = k + 1;
    }
    ASSERT_GT(seen, 0) << toString(kind) << " not seen within 3 frames";
    if (kind == ChangeKind::camera_moved) {
      EXPECT_EQ(det.suggestion().cameras, std::vector<int>{change.camera});
    }
    if (kind == ChangeKind::camera_added) {
      EXPECT_TRUE(det.newCamera()) << det.describe();
    }
    if (kind == ChangeKind::marker_swapped) {
      EXPECT_TRUE(det.newFeatures()) << det.describe();
    }
  }
}

}  // namespace
}  // namespace dvs
