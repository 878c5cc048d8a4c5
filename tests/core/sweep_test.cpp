// The learner over many datasets (dvs/sweep.hpp): its rows in a fixed order whatever the number
// of jobs, each dataset the one its seed draws, a refusal a row with its reason, and the sweep
// file's errors named by file, line and key.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "dvs/evaluate.hpp"
#include "dvs/formats.hpp"
#include "dvs/sweep.hpp"
#include "scratch_dir.hpp"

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
// the dataset its options and seed draw (learned here again, alone), near the floor.
TEST(Sweep, RowsDoNotDependOnTheJobsAndAreTheDatasetsTheirSeedsDraw) {
  SweepOptions o = tiny();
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
    // 40 samples of one tag: its forecast is about 1.08x (README), so 1.25x is far out
    EXPECT_GT(one.rows[i].ratio(), 0.95);
    EXPECT_LT(one.rows[i].ratio(), 1.25);
  }
  // the last row by hand: the same world, samples and learner
  const SweepRow& last = one.rows[3];
  const SynthOptions so = sweepSynthOptions(o, "ur5", {"cloud", 2}, 0.3, last.seed);
  std::mt19937_64 rng(last.seed);
  const Model truth = synthModel(so, rng);
  const Eigen::VectorXd home = synthHome(truth, so);
  const Dataset train = synthDataset(truth, home, so, o.train_samples, rng);
  const Dataset test = synthDataset(truth, home, so, o.test_samples, rng);
  LearnOptions lo;
  lo.seed = last.seed;
  EXPECT_EQ(evaluate(learn(train, lo), test).overall.mean, last.test_mean_px);
  EXPECT_EQ(evaluate(truth, test).overall.mean, last.floor_px);
  // the CSV: a header and a row per dataset
  const std::string csv = one.csv();
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "robot,marker,cameras,noise_px,seed,learned,ratio,forecast_ratio,train_mean_px,test_mean_px,floor_px,"
            "rejected,starts,seconds");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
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

TEST_F(SweepSpec, ReadsTheShippedFileAndNamesEveryBadKey) {
  const SweepOptions o = loadSweepSpec(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/learner.yaml");
  EXPECT_EQ(o.count(), 288u);
  EXPECT_EQ(o.setups.size(), 4u);
  EXPECT_EQ(o.setups[1].name(), "tag, 2 cameras");
  EXPECT_EQ(error("sweep:\n  robots: [ur5]\n  seedz: 2\n"), ":3: unknown key 'seedz' in 'sweep' (allowed: robots, setups, noise_px, seeds, train_samples, test_samples, world)");
  EXPECT_EQ(error("sweep:\n  robots: [ur5, puma]\n"), ":2: 'sweep.robots[1]': unknown robot 'puma' (known: ur5, xarm6, baxter, random)");
  EXPECT_EQ(error("sweep:\n  setups:\n    - {marker: ball}\n"),
            ":3: 'sweep.setups[0].marker': unknown marker 'ball' (known: tag, cube, cloud)");
  EXPECT_EQ(error("sweep:\n  noise_px: [0.3, -1]\n"), ":2: 'sweep.noise_px[1]' must be in [0, 100] px");
  EXPECT_EQ(error("sweep:\n  world: {drop_rate: 1}\n"), ":2: 'sweep.world.drop_rate' must be in [0, 1)");
}

}  // namespace
}  // namespace dvs
