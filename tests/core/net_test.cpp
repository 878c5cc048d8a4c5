// The neural baselines' value type (dvs/net.hpp): forward pass, metric, file round trip, bad files.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "dvs/net.hpp"
#include "dvs/synth.hpp"
#include "test_paths.hpp"

namespace fs = std::filesystem;

namespace dvs::test {
namespace {

/// A small random network for a 2-camera, 3-feature, 2-DoF shape.
PixelNet smallNet(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> N(0, 1);
  PixelNet n;
  n.method = "nn3";
  n.dof = 2;
  n.features = 3;
  n.cameras = {{"left", 640, 480}, {"right", 320, 240}};
  n.q_mean = Eigen::Vector2d(0.1, -0.2);
  n.q_scale = Eigen::Vector2d(0.5, 2.0);
  n.y_mean = Eigen::VectorXd::Constant(12, 100.0);
  n.y_scale = Eigen::VectorXd::Constant(12, 30.0);
  const int widths[] = {4, 3, 12};
  const char* act[] = {"tanh", "relu", "linear"};
  int in = 2;
  for (int k = 0; k < 3; ++k) {
    NetLayer L;
    L.W = Eigen::MatrixXd::NullaryExpr(widths[k], in, [&] { return N(rng); });
    L.b = Eigen::VectorXd::NullaryExpr(widths[k], [&] { return N(rng); });
    L.activation = act[k];
    n.layers.push_back(L);
    in = widths[k];
  }
  return n;
}

std::string scratch(const std::string& name) {
  const fs::path d = fs::path(DVS_BINARY_DIR) / "test_scratch" / "net";
  fs::create_directories(d);
  return (d / name).string();
}

TEST(Net, PredictIsTheDocumentedPerceptron) {
  const PixelNet n = smallNet(3);
  const Eigen::Vector2d q(0.7, -1.1);
  Eigen::VectorXd h = (q - n.q_mean).cwiseQuotient(n.q_scale);
  h = (n.layers[0].W * h + n.layers[0].b).array().tanh().matrix();
  h = (n.layers[1].W * h + n.layers[1].b).cwiseMax(0.0);
  h = n.layers[2].W * h + n.layers[2].b;
  const Eigen::VectorXd y = h.cwiseProduct(n.y_scale) + n.y_mean;
  EXPECT_LT((predictPixels(n, q) - y).norm(), 1e-12);
}

TEST(Net, MetricCountsObservedPairsOnly) {
  const PixelNet n = smallNet(4);
  Dataset d;
  d.dof = 2;
  d.features = 3;
  d.cameras = n.cameras;
  Sample s;
  s.q = Eigen::Vector2d(0.3, 0.4);
  const Eigen::VectorXd y = predictPixels(n, s.q);
  // camera 1, feature 2 is output pair 1*3+2 = 5; 3 px off in u and 4 in v: 5 px
  s.obs.push_back({1, 2, y[10] + 3.0, y[11] - 4.0});
  s.obs.push_back({0, 0, y[0], y[1]});  // exact
  d.samples.push_back(s);
  d.samples.push_back(Sample{Eigen::Vector2d(0, 0), {}, 0});  // nothing observed: nothing counted
  const Evaluation ev = evaluateNet(n, d);
  EXPECT_EQ(ev.overall.count, 2u);
  EXPECT_NEAR(ev.overall.mean, 2.5, 1e-9);
  EXPECT_NEAR(ev.per_camera[1].mean, 5.0, 1e-9);
  EXPECT_NEAR(ev.per_camera[0].mean, 0.0, 1e-9);
}

TEST(Net, FileRoundTripIsExactAndDetected) {
  const PixelNet n = smallNet(5);
  const std::string p = scratch("roundtrip.json");
  writeNet(p, n, R"({"learned":{"seed":5}})");
  EXPECT_EQ(jsonFileFormat(p), "durablevs-net/1");
  const PixelNet r = readNet(p);
  EXPECT_EQ(r.method, "nn3");
  ASSERT_EQ(r.layers.size(), 3u);
  const Eigen::Vector2d q(-0.3, 0.9);
  EXPECT_EQ((predictPixels(r, q) - predictPixels(n, q)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(r.cameras[1].name, "right");
  EXPECT_EQ(r.cameras[1].width, 320);
}

TEST(Net, BadFilesNameTheKey) {
  const PixelNet n = smallNet(6);
  const std::string p = scratch("bad.json");
  writeNet(p, n);
  std::ifstream in(p);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto expectError = [&](std::string t, const std::string& needle) {
    const std::string q = scratch("bad_edit.json");
    std::ofstream(q) << t;
    try {
      readNet(q);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(q), std::string::npos) << e.what();
    }
  };
  std::string t = text;
  t.replace(t.find("\"tanh\""), 6, "\"gelu\"");
  expectError(t, "layers[0].activation");
  t = text;
  t.replace(t.find("durablevs-net/1"), 15, "durablevs-net/9");
  expectError(t, "format");
  t = text;
  t.replace(t.find("\"input\""), 7, "\"inputs\"");
  expectError(t, "input");
  expectError("{\"format\":", "malformed JSON");
}

TEST(Net, ArchitecturesAreThePapers) {
  EXPECT_EQ(netArchitecture("nn1").widths, std::vector<int>({200}));
  EXPECT_EQ(netArchitecture("nn2").activations, std::vector<std::string>({"relu"}));
  EXPECT_EQ(netArchitecture("nn3").widths, std::vector<int>({100, 50}));
  EXPECT_EQ(netArchitecture("nn3").activations, std::vector<std::string>({"tanh", "relu"}));
  EXPECT_EQ(netArchitecture("nn4").activations, std::vector<std::string>({"relu", "relu"}));
  EXPECT_THROW(netArchitecture("nn5"), std::invalid_argument);
  NetOptions o;
  EXPECT_EQ(o.validate(), "");
  o.learning_rates.clear();
  EXPECT_NE(o.validate(), "");
}

}  // namespace
}  // namespace dvs::test
