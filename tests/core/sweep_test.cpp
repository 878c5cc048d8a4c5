// The learner over many datasets (dvs/sweep.hpp): its rows in a fixed order whatever the number
// of jobs, each dataset the one its seed draws, a refusal a row with its reason, and the sweep
// file's errors named by file, line and key.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <string>

#include "dvs/evaluate.hpp"
#include "dvs/formats.hpp"
#include "dvs/sweep.hpp"
#include "scratch_dir.hpp"
#include "synth_case.hpp"

namespace dvs {
namespace {

SweepOptions tiny() {
  SweepOptions o;
  o.robots = {"ur5"};
  o.setups = {{"tag", 1}, {"cloud", 2}};
  o.noise_px = {0.3};
  o.seeds = 2;
  o.seed = 5;
  o.train_samples = 40;
  o.test_samples = 50;
  return o;
}

// Two jobs give the rows one job gives, in the order robots x setups x noise x seeds; each row is
// the dataset its options and seed draw, as dvs synth writes it (learned here again, alone),
// near the floor.
TEST(Sweep, RowsDoNotDependOnTheJobsAndAreTheDatasetsTheirSeedsDraw) {
  SweepOptions o = tiny();
  o.truth_start = true;
  const SweepResult one = runSweep(o);
  o.jobs = 2;
  const SweepResult two = runSweep(o);
  ASSERT_EQ(one.rows.size(), 4u);
  ASSERT_EQ(two.rows.size(), 4u);
  const char* markers[] = {"tag", "tag", "cloud", "cloud"};
  for (std::size_t i = 0; i < 4; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(one.rows[i].setup.marker, markers[i]);
    EXPECT_EQ(one.rows[i].seed, 5 + i % 2);
    ASSERT_TRUE(one.rows[i].learned) << one.rows[i].refused;
    EXPECT_EQ(one.rows[i].test_mean_px, two.rows[i].test_mean_px);
    EXPECT_EQ(one.rows[i].forecast_ratio, two.rows[i].forecast_ratio);
    EXPECT_EQ(one.rows[i].truth_start_ratio, two.rows[i].truth_start_ratio);
    // stage A's noise level: 0.3 px, to the spread of an estimate from 40 samples' residuals
    // (2 degrees of freedom per sample of one tag: about 8%; 4 of them either way)
    EXPECT_GT(one.rows[i].noise_read_px / 0.3, 0.7);
    EXPECT_LT(one.rows[i].noise_read_px / 0.3, 1.4);
    // 40 samples of one tag: its forecast is about 1.08x (docs/results.md: 1.11x from 33,
    // 1.06x from 50), so 1.25x is far out
    EXPECT_GT(one.rows[i].ratio(), 0.95);
    EXPECT_LT(one.rows[i].ratio(), 1.25);
  }
  // the last row by hand: the same world, samples (as dvs synth writes them) and learner
  const SweepRow& last = one.rows[3];
  const SynthOptions so = sweepSynthOptions(o, "ur5", {"cloud", 2}, 0.3, last.seed);
  std::mt19937_64 rng(last.seed);
  const Model truth = synthModel(so, rng);
  const Eigen::VectorXd home = synthHome(truth, so);
  const Dataset train = test::asWritten(synthDataset(truth, home, so, o.train_samples, rng), "sweep_train");
  const Dataset test = test::asWritten(synthDataset(truth, home, so, o.test_samples, rng), "sweep_test");
  LearnOptions lo;
  lo.seed = last.seed;
  EXPECT_EQ(evaluate(learn(train, lo), test).overall.mean, last.test_mean_px);
  EXPECT_EQ(evaluate(truth, test).overall.mean, last.floor_px);
  EXPECT_EQ(evaluate(learnFrom(truth, train, lo), test).overall.mean / last.floor_px, last.truth_start_ratio);
  // the CSV: a header and a row per dataset
  const std::string csv = one.csv();
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "robot,marker,cameras,noise_px,seed,learned,ratio,forecast_ratio,train_mean_px,test_mean_px,floor_px,"
            "rejected,starts,seconds,truth_start_ratio,noise_read_px");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
}

// world.outliers: wrong training detections (8-68 px off on each axis, against 0.3 px of noise) are
// set aside, each of them and few clean ones, and the model is as near the floor as without
// them; the held-out samples are clean, so the floor is the noise's.
TEST(Sweep, WrongTrainingDetectionsAreSetAsideAndTheHeldOutSamplesAreClean) {
  SweepOptions o = tiny();
  o.setups = {{"cloud", 2}};
  o.outlier_rate = 0.02;
  const SweepResult r = runSweep(o);
  ASSERT_EQ(r.rows.size(), 2u);
  for (const SweepRow& row : r.rows) {
    SCOPED_TRACE(row.seed);
    ASSERT_TRUE(row.learned) << row.refused;
    // the same datasets by hand, to count the wrong detections: more than 5 px from the truth
    // (17 sd of the noise) is wrong, and a wrong one is at least 8 px off on each axis
    SynthOptions so = sweepSynthOptions(o, "ur5", {"cloud", 2}, 0.3, row.seed);
    std::mt19937_64 rng(row.seed);
    const Model truth = synthModel(so, rng);
    const Eigen::VectorXd home = synthHome(truth, so);
    const Dataset train = synthDataset(truth, home, so, o.train_samples, rng);
    so.outlier_rate = 0;
    const Dataset test = synthDataset(truth, home, so, o.test_samples, rng);
    const std::size_t bad = test::wrongDetections(truth, train), all = train.numObservations();
    EXPECT_GT(bad, all / 100);  // about 2% of them
    EXPECT_EQ(test::wrongDetections(truth, test), 0u);
    EXPECT_NEAR(row.floor_px, evaluate(truth, test).overall.mean, 1e-6);
    EXPECT_GE(row.rejected, bad);
    EXPECT_LE(row.rejected, bad + all / 100);
    EXPECT_GT(row.ratio(), 0.95);
    EXPECT_LT(row.ratio(), 1.25);  // the bound of the clean sweep's test above
  }
}

// Too few samples for a model: learn() refuses, and the sweep keeps the row with the reason.
TEST(Sweep, ARefusalIsARowWithItsReason) {
  SweepOptions o = tiny();
  o.setups = {{"cloud", 2}};
  o.seeds = 1;
  o.train_samples = 3;
  const SweepResult r = runSweep(o);
  ASSERT_EQ(r.rows.size(), 1u);
  EXPECT_FALSE(r.rows[0].learned);
  EXPECT_NE(r.rows[0].refused.find("samples"), std::string::npos) << r.rows[0].refused;
  EXPECT_TRUE(std::isnan(r.rows[0].ratio()));
  EXPECT_NE(r.csv().find("ur5,cloud,2,0.3,5,0,nan,"), std::string::npos) << r.csv();
}

// A sweep against a baseline, on rows made by hand: datasets paired by robot, setup, noise and
// seed; the mean change and its standard error over those learned in both, the largest rise and
// where, and the datasets that crossed 1.10x or between learned and refused.
TEST(Sweep, AComparisonPairsEachDatasetWithItsBaseline) {
  SweepOptions o = tiny();
  auto row = [](const char* marker, int cameras, std::uint64_t seed, double ratio) {
    SweepRow r;
    r.robot = "ur5";
    r.setup = {marker, cameras};
    r.noise_px = 0.3;
    r.seed = seed;
    r.learned = std::isfinite(ratio);
    r.floor_px = 0.4;
    r.test_mean_px = 0.4 * ratio;
    return r;
  };
  const double kNo = std::nan("");
  SweepResult before, now;
  before.rows = {row("tag", 1, 5, 1.05), row("tag", 1, 6, 1.12), row("cloud", 2, 5, 1.03), row("cloud", 2, 6, kNo)};
  now.rows = {row("tag", 1, 5, 1.08), row("tag", 1, 6, 1.06), row("cloud", 2, 5, 1.03), row("cloud", 2, 6, 1.04),
              row("cloud", 2, 7, 1.02)};
  const SweepComparison c = compareSweeps(now, before.rows, o);
  ASSERT_EQ(c.setups.size(), 2u);
  const SweepDelta& tag = c.setups[0];
  EXPECT_EQ(tag.setup, "tag, 1 camera");
  EXPECT_EQ(tag.paired, 2);
  EXPECT_EQ(tag.changed, 2);
  EXPECT_NEAR(tag.mean_delta, (0.03 - 0.06) / 2, 1e-12);
  EXPECT_NEAR(tag.se_delta, 0.045, 1e-12);  // the sd of {0.03, -0.06}, 0.0636, over sqrt(2)
  EXPECT_NEAR(tag.worst_rise, 0.03, 1e-12);
  EXPECT_EQ(tag.worst, "ur5, 0.3 px, seed 5");
  EXPECT_EQ(tag.newly_within, 1);
  EXPECT_EQ(tag.newly_above, 0);
  const SweepDelta& cloud = c.setups[1];
  EXPECT_EQ(cloud.paired, 2);
  EXPECT_EQ(cloud.changed, 1);  // seed 6, learned now
  EXPECT_EQ(cloud.newly_learned, 1);
  EXPECT_EQ(cloud.both_learned, 1);
  EXPECT_NEAR(cloud.mean_delta, 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(cloud.se_delta));  // one pair: no spread
  EXPECT_EQ(c.all.paired, 4);
  EXPECT_EQ(c.all.changed, 3);
  EXPECT_EQ(c.all.worst, "tag, 1 camera, ur5, 0.3 px, seed 5");
  EXPECT_EQ(c.unpaired, 1);  // seed 7 is not in the baseline
}

class SweepSpec : public test::ScratchDir {
 protected:
  SweepSpec() : ScratchDir("SweepSpec") {}
  std::string error(const std::string& text) {
    const std::string p = write("s.yaml", text);
    try {
      loadSweepSpec(p);
    } catch (const FormatError& e) {
      return std::string(e.what()).substr(p.size());
    }
    return "";
  }
};

// sweep.csv read back as a baseline: every column as written (10 digits), and a file that is
// not one refused by line.
TEST_F(SweepSpec, ASweepCsvReadsBackAsWritten) {
  SweepResult r;
  SweepRow a;
  a.robot = "xarm6";
  a.setup = {"cube", 2};
  a.noise_px = 0.1;
  a.seed = 12;
  a.learned = true;
  a.test_mean_px = 0.123456789012;
  a.floor_px = 0.11;
  a.forecast_ratio = 1.0625;
  a.train_mean_px = 0.1;
  a.rejected = 3;
  a.starts = 2;
  a.seconds = 0.25;
  a.truth_start_ratio = 1.0421;
  a.noise_read_px = 0.1043;
  SweepRow b = a;
  b.seed = 13;
  b.learned = false;
  b.test_mean_px = b.floor_px = b.forecast_ratio = b.train_mean_px = b.truth_start_ratio = b.noise_read_px =
      std::nan("");
  r.rows = {a, b};
  const std::vector<SweepRow> back = readSweepCsv(write("sweep.csv", r.csv()));
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].robot, "xarm6");
  EXPECT_EQ(back[0].setup.name(), "cube, 2 cameras");
  EXPECT_EQ(back[0].seed, 12u);
  EXPECT_TRUE(back[0].learned);
  EXPECT_NEAR(back[0].test_mean_px, a.test_mean_px, 1e-10);
  EXPECT_EQ(back[0].rejected, 3u);
  EXPECT_EQ(back[0].starts, 2);
  EXPECT_NEAR(back[0].truth_start_ratio, 1.0421, 1e-12);
  EXPECT_NEAR(back[0].noise_read_px, 0.1043, 1e-12);
  EXPECT_FALSE(back[1].learned);
  EXPECT_TRUE(std::isnan(back[1].ratio()));
  EXPECT_TRUE(std::isnan(back[1].truth_start_ratio));
  // a sweep.csv written before the last columns (14 of them, before truth_start_ratio; 15,
  // before noise_read_px): read without them
  for (int dropped : {1, 2}) {
    SCOPED_TRACE(dropped);
    std::string old_csv;
    std::istringstream in(r.csv());
    for (std::string line; std::getline(in, line);) {
      for (int k = 0; k < dropped; ++k) line.erase(line.rfind(','));
      old_csv += line + "\n";
    }
    const std::vector<SweepRow> old_rows = readSweepCsv(write("old.csv", old_csv));
    ASSERT_EQ(old_rows.size(), 2u);
    EXPECT_NEAR(old_rows[0].test_mean_px, a.test_mean_px, 1e-10);
    EXPECT_NEAR(old_rows[0].seconds, 0.25, 1e-12);
    EXPECT_EQ(std::isnan(old_rows[0].truth_start_ratio), dropped == 2);
    EXPECT_TRUE(std::isnan(old_rows[0].noise_read_px));
  }
  const std::string bad = write("bad.csv", r.csv() + "ur5,tag,1,0.3,1,1,x,1,1,1,1,0,1,1,nan,nan\n");
  try {
    readSweepCsv(bad);
    ADD_FAILURE() << "a bad row was read";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), bad + ":4: column 7: 'x' is not a number");
  }
}

TEST_F(SweepSpec, ReadsTheShippedFileAndNamesEveryBadKey) {
  const SweepOptions o = loadSweepSpec(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/learner.yaml");
  EXPECT_EQ(o.count(), 288u);
  EXPECT_EQ(o.setups.size(), 4u);
  EXPECT_EQ(o.setups[1].name(), "tag, 2 cameras");
  EXPECT_EQ(error("sweep:\n  robots: [ur5]\n  seedz: 2\n"), ":3: unknown key 'seedz' in 'sweep' (allowed: robots, setups, noise_px, seeds, train_samples, test_samples, world, truth_start)");
  EXPECT_EQ(error("sweep:\n  truth_start: maybe\n"), ":2: expected true or false for 'sweep.truth_start', got 'maybe'");
  EXPECT_EQ(error("sweep:\n  robots: [ur5, puma]\n"), ":2: 'sweep.robots[1]': unknown robot 'puma' (known: ur5, xarm6, baxter, random)");
  EXPECT_EQ(error("sweep:\n  setups:\n    - {marker: ball}\n"),
            ":3: 'sweep.setups[0].marker': unknown marker 'ball' (known: tag, cube, cloud)");
  EXPECT_EQ(error("sweep:\n  noise_px: [0.3, 0]\n"),
            ":2: 'sweep.noise_px[1]' must be in (0, 100] px (a ratio to the noise floor needs noise)");
  EXPECT_EQ(error("sweep:\n  world: {drop_rate: 1}\n"), ":2: 'sweep.world.drop_rate' must be in [0, 1)");
  EXPECT_EQ(error("sweep:\n  world: {outliers: 0.7}\n"), ":2: 'sweep.world.outliers' must be in [0, 0.5]");
}

}  // namespace
}  // namespace dvs
