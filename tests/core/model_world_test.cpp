// ModelWorld: pixels are the true model's projections plus seeded noise, inside the image.
#include <gtest/gtest.h>

#include <cmath>

#include "dvs/model_world.hpp"
#include "dvs/synth.hpp"

namespace dvs {
namespace {

struct Fixture {
  Model truth;
  Eigen::VectorXd home;
  explicit Fixture(const std::string& robot = "ur5") {
    SynthOptions o;
    o.robot = robot;
    o.cameras = 2;
    o.features = 12;
    o.seed = 11;
    std::mt19937_64 rng(o.seed);
    truth = synthModel(o, rng);
    home = synthHome(truth, o);
  }
};

TEST(ModelWorld, NoiseFreeObservationsAreTheModelsPixels) {
  Fixture f;
  ModelWorldOptions o;
  o.noise_px = 0;
  o.border_px = 0;
  ModelWorld w(f.truth, {}, f.home, o);
  const std::vector<Observation> obs = w.observe();
  ASSERT_GT(obs.size(), 12u);
  Workspace ws(f.truth);
  forward(f.truth, f.home, ws);
  for (const Observation& ob : obs) {
    Vec2 uv;
    ASSERT_TRUE(project(f.truth, ws, ob.camera, ob.feature, uv));
    EXPECT_NEAR(uv.x(), ob.u, 1e-12);
    EXPECT_NEAR(uv.y(), ob.v, 1e-12);
  }
}

TEST(ModelWorld, NoiseHasTheRequestedSpreadAndIsSeeded) {
  Fixture f;
  ModelWorldOptions o;
  o.noise_px = 0.5;
  o.seed = 3;
  ModelWorld a(f.truth, {}, f.home, o), b(f.truth, {}, f.home, o);
  Workspace ws(f.truth);
  forward(f.truth, f.home, ws);
  double sum2 = 0;
  int n = 0;
  for (int rep = 0; rep < 100; ++rep) {
    const auto oa = a.observe(), ob = b.observe();
    ASSERT_EQ(oa.size(), ob.size());
    for (std::size_t k = 0; k < oa.size(); ++k) {
      EXPECT_EQ(oa[k].u, ob[k].u);  // same seed, same numbers
      Vec2 uv;
      project(f.truth, ws, oa[k].camera, oa[k].feature, uv);
      sum2 += (Vec2(oa[k].u, oa[k].v) - uv).squaredNorm();
      n += 2;
    }
  }
  const double sd = std::sqrt(sum2 / n);
  EXPECT_NEAR(sd, 0.5, 0.03);  // ~2400 samples: 3 sigma of the estimate is ~0.02
}

TEST(ModelWorld, FeaturesOutsideTheImageAreNotObserved) {
  Fixture f;
  ModelWorldOptions o;
  o.noise_px = 0;
  ModelWorld w(f.truth, {}, f.home, o);
  const std::size_t all = w.observe().size();
  // Turn camera 0 away by 90 degrees about its y axis: it sees nothing.
  Model m = f.truth;
  m.cameras[0].extrinsics = bumpedExtrinsics(m.cameras[0].extrinsics, Vec3::Zero(), Vec3(0, M_PI / 2, 0));
  w.setTruth(m);
  const auto obs = w.observe();
  for (const Observation& ob : obs) EXPECT_EQ(ob.camera, 1);
  EXPECT_LT(obs.size(), all);
  for (const Observation& ob : obs) {
    EXPECT_GE(ob.u, 0);
    EXPECT_LE(ob.u, m.cameras[1].width);
  }
}

TEST(ModelWorld, BumpMovesTheCameraInItsOwnFrame) {
  const Vec6 cTw = (Vec6() << 0.1, -0.2, 1.5, 0.3, -0.2, 0.1).finished();
  const Vec6 b = bumpedExtrinsics(cTw, Vec3(0.015, 0, 0), Vec3::Zero());
  // Camera centre moves by 1.5 cm along its own x axis.
  const Iso3 wTc = poseToIso(cTw).inverse(), wTc2 = poseToIso(b).inverse();
  const Vec3 d = wTc.inverse() * wTc2.translation();
  EXPECT_NEAR(d.x(), 0.015, 1e-12);
  EXPECT_NEAR(d.y(), 0, 1e-12);
  EXPECT_NEAR(d.z(), 0, 1e-12);
}

TEST(ModelWorld, JointsAreClampedAndBadInputRejected) {
  Fixture f;
  JointLimits lim;
  lim.lower = f.home.array() - 0.1;
  lim.upper = f.home.array() + 0.1;
  lim.max_velocity = Eigen::VectorXd::Ones(6);
  ModelWorld w(f.truth, lim, f.home);
  w.setJoints(f.home.array() + 1.0);
  EXPECT_NEAR((w.joints() - lim.upper).norm(), 0, 1e-12);
  EXPECT_THROW(ModelWorld(f.truth, lim, Eigen::VectorXd::Zero(5)), std::invalid_argument);
  EXPECT_THROW(w.setJoints(Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

}  // namespace
}  // namespace dvs
