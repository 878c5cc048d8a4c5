// Training of the neural baselines with libtorch (plugins/torch): determinism, the masked
// loss, and that training learns (far better than the per-output mean it starts from).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <thread>

#include "dvs/synth.hpp"
#include "dvs_torch/torch_net.hpp"

namespace dvs::test {
namespace {

struct Data {
  Dataset train, test;
};

Data synth(int n_train, std::uint64_t seed) {
  SynthOptions o;
  o.robot = "ur5";
  o.cameras = 2;
  o.features = 12;
  o.noise_px = 0.2;
  o.seed = seed;
  std::mt19937_64 rng(seed);
  const Model m = synthModel(o, rng);
  const Eigen::VectorXd home = synthHome(m, o);
  return {synthDataset(m, home, o, n_train, rng), synthDataset(m, home, o, 100, rng)};
}

NetOptions fast(const std::string& method) {
  NetOptions o;
  o.method = method;
  o.learning_rates = {1e-2};
  o.weight_decays = {0.0, 1e-4};
  o.max_steps = 800;
  o.patience = 200;
  return o;
}

/// The error of predicting every output's training mean (what the network starts from).
double meanPredictorError(const PixelNet& trained, const Dataset& test) {
  PixelNet constant = trained;
  for (NetLayer& L : constant.layers) {
    L.W.setZero();
    L.b.setZero();
  }
  return evaluateNet(constant, test).overall.mean;
}

TEST(TorchNet, SameSeedSameNetwork) {
  const Data d = synth(40, 11);
  const PixelNet a = torchnet::trainNet(d.train, fast("nn2"));
  const PixelNet b = torchnet::trainNet(d.train, fast("nn2"));
  ASSERT_EQ(a.layers.size(), 2u);
  for (std::size_t k = 0; k < a.layers.size(); ++k) {
    EXPECT_EQ((a.layers[k].W - b.layers[k].W).cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ((a.layers[k].b - b.layers[k].b).cwiseAbs().maxCoeff(), 0.0);
  }
  // two trainings at once on two threads: each is what its seed makes
  PixelNet c1, c2;
  std::thread t1([&] { c1 = torchnet::trainNet(d.train, fast("nn2")); });
  std::thread t2([&] { c2 = torchnet::trainNet(d.train, fast("nn1")); });
  t1.join();
  t2.join();
  EXPECT_EQ((c1.layers[0].W - a.layers[0].W).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((c1.layers[1].W - a.layers[1].W).cwiseAbs().maxCoeff(), 0.0);
  NetOptions other = fast("nn2");
  other.seed = 2;
  const PixelNet c = torchnet::trainNet(d.train, other);
  EXPECT_GT((a.layers[0].W - c.layers[0].W).cwiseAbs().maxCoeff(), 0.0);
}

TEST(TorchNet, LearnsEachArchitectureAndReportsTheSearch) {
  const Data d = synth(60, 12);
  for (const char* m : {"nn1", "nn2", "nn3", "nn4"}) {
    NetSummary s;
    const PixelNet net = torchnet::trainNet(d.train, fast(m), &s);
    EXPECT_EQ(net.method, m);
    EXPECT_EQ(s.search.size(), 2u);
    EXPECT_EQ(s.train_samples, 60);
    EXPECT_EQ(s.validation_samples, 12);
    EXPECT_GT(s.chosen.best_step, 0);
    const double test = evaluateNet(net, d.test).overall.mean, base = meanPredictorError(net, d.test);
    EXPECT_TRUE(std::isfinite(test));
    // a network that learned anything is far better than the per-output mean
    EXPECT_LT(test, 0.5 * base) << m << ": " << test << " px vs " << base << " px for the mean";
    EXPECT_LT(s.train_mean_px, test * 1.5) << m;
  }
}

TEST(TorchNet, LossCountsObservedEntriesOnly) {
  // Feature 5 is seen in every other training sample only. Were its missing entries counted
  // (as the output mean they are stored as), its predictions would be pulled halfway to the
  // mean and its test error would be many times the other features'.
  Data d = synth(60, 13);
  for (std::size_t k = 0; k < d.train.samples.size(); k += 2) {
    std::vector<Observation> keep;
    for (const Observation& o : d.train.samples[k].obs)
      if (o.feature != 5) keep.push_back(o);
    d.train.samples[k].obs = keep;
  }
  const PixelNet net = torchnet::trainNet(d.train, fast("nn1"));
  const Evaluation ev = evaluateNet(net, d.test);
  std::vector<double> others;
  for (int f = 0; f < 12; ++f)
    if (f != 5 && ev.per_feature[f].count > 0) others.push_back(ev.per_feature[f].mean);
  std::sort(others.begin(), others.end());
  const double typical = others[others.size() / 2];
  ASSERT_GT(ev.per_feature[5].count, 0u);
  EXPECT_LT(ev.per_feature[5].mean, 3.0 * typical) << "feature 5: " << ev.per_feature[5].mean << " px, typical " << typical;
  PixelNet constant = net;
  for (NetLayer& L : constant.layers) L.W.setZero(), L.b.setZero();
  EXPECT_LT(ev.per_feature[5].mean, 0.3 * evaluateNet(constant, d.test).per_feature[5].mean);
}

TEST(TorchNet, RefusesTooFewSamplesAndBadOptions) {
  const Data d = synth(4, 14);
  EXPECT_THROW(torchnet::trainNet(d.train, fast("nn1")), std::invalid_argument);
  const Data e = synth(20, 14);
  NetOptions o = fast("nn9");
  EXPECT_THROW(torchnet::trainNet(e.train, o), std::invalid_argument);
}

}  // namespace
}  // namespace dvs::test
