// The paper scenario's parser (dvs/paper.hpp) and the experiment on a recorded environment.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "dvs/paper.hpp"
#include "dvs/synth.hpp"
#include "test_paths.hpp"

namespace fs = std::filesystem;

namespace dvs::test {
namespace {

std::string dir() {
  const fs::path d = fs::path(DVS_BINARY_DIR) / "test_scratch" / "paper";
  fs::create_directories(d);
  return d.string();
}

std::string write(const std::string& name, const std::string& text) {
  const std::string p = dir() + "/" + name;
  std::ofstream(p) << text;
  return p;
}

TEST(Paper, BadKeysNameFileLineAndKey) {
  const std::string p = write("bad.yaml",
                              "name: x\nseed: 1\npaper:\n  environments:\n    - {name: a, train: t.jsonl, test: t.jsonl}\n"
                              "  methods: [nn1, nn7]\n");
  try {
    loadPaperSpec(p);
    FAIL() << "no error";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(p + ":6:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("nn7"), std::string::npos) << e.what();
  }
  const std::string q = write("bad2.yaml", "name: x\nseed: 1\npaper:\n  environments: []\n  sample: [50]\n");
  EXPECT_THROW(loadPaperSpec(q), FormatError);
  EXPECT_TRUE(isPaperScenario(q));
  EXPECT_FALSE(isPaperScenario(write("plain.yaml", "name: x\nseed: 1\n")));
}

TEST(Paper, RecordedEnvironmentGivesEveryCellWithItsFloor) {
  // A recorded robot: synthesized train/test files and the true model; DVS at the floor, the
  // ablation measured, a network without a trainer reported as failed, not fatal.
  SynthOptions o;
  o.seed = 5;
  o.noise_px = 0.3;
  std::mt19937_64 rng(5);
  const Model truth = synthModel(o, rng);
  const Eigen::VectorXd home = synthHome(truth, o);
  writeDataset(dir() + "/train.jsonl", synthDataset(truth, home, o, 60, rng));
  writeDataset(dir() + "/test.jsonl", synthDataset(truth, home, o, 50, rng));
  writeModel(dir() + "/truth.json", truth);
  const std::string p = write("rec.yaml",
                              "name: rec\nseed: 3\npaper:\n  environments:\n"
                              "    - {name: rec, train: train.jsonl, test: test.jsonl, truth: truth.json}\n"
                              "  samples: [40, 60]\n  seeds: 2\n  methods: [nn1, dvs-nofull, dvs]\n  table3: false\n");
  const PaperSpec spec = loadPaperSpec(p);
  ASSERT_EQ(spec.environments.size(), 1u);
  EXPECT_FALSE(spec.environments[0].simulated);
  const PaperTables t = runPaperTables(spec, PaperHooks{});
  ASSERT_EQ(t.table2.size(), 2u * 2u * 3u);
  for (const PaperCell& c : t.table2) {
    EXPECT_NEAR(c.floor_px, evaluate(truth, readDataset(dir() + "/test.jsonl")).overall.mean, 1e-12);
    if (c.method == "nn1") {
      EXPECT_FALSE(c.error.empty());
      EXPECT_TRUE(std::isnan(c.test_mean_px));
    } else {
      EXPECT_TRUE(c.error.empty()) << c.error;
      EXPECT_LT(c.test_mean_px, (c.method == "dvs" ? 1.1 : 1.5) * c.floor_px) << c.method << " n=" << c.samples;
    }
  }
  EXPECT_NE(t.table2[0].seed, t.table2.back().seed);  // seeds 3 and 4
}

}  // namespace
}  // namespace dvs::test
