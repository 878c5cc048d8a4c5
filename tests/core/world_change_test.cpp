// Changes of the model world (dvs/world_change.hpp): the kinds by name, a swapped marker's
// features numbered after the old ones and an added camera after the others.
#include <gtest/gtest.h>

#include <random>

#include "dvs/model_world.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"

namespace dvs {
namespace {

TEST(WorldChange, KindsRoundTripAndUnknownIsRefused) {
  for (ChangeKind k : allChangeKinds()) EXPECT_EQ(changeKindFromString(toString(k)), k);
  EXPECT_EQ(changeKindFromString("swap_marker"), ChangeKind::marker_swapped);
  EXPECT_THROW(changeKindFromString("camera_melted"), std::invalid_argument);
}

// A swapped marker's old features are no longer seen and the new ones come numbered after
// them; an added camera is numbered after the others.
TEST(WorldChange, ModelWorldSwapsTheMarkerAndAddsACamera) {
  SynthOptions so;
  std::mt19937_64 rng(3);
  const Model truth = synthModel(so, rng);
  const Eigen::VectorXd home = synthHome(truth, so);
  ModelWorld w(truth, {}, home);
  std::mt19937_64 crng(4);
  w.change(randomChange(ChangeKind::marker_swapped, truth, home, crng));
  ASSERT_EQ(w.numFeatures(), 2 * truth.numFeatures());
  const std::vector<Observation> obs = w.observe();
  ASSERT_FALSE(obs.empty());
  for (const Observation& o : obs) EXPECT_GE(o.feature, truth.numFeatures());
  w.change(randomChange(ChangeKind::camera_added, w.truth(), home, crng));
  ASSERT_EQ(static_cast<int>(w.cameras().size()), truth.numCameras() + 1);
  int in_new = 0;
  for (const Observation& o : w.observe()) in_new += o.camera == truth.numCameras();
  EXPECT_GE(in_new, 6) << "the new camera does not see the marker";
}

// Random changes are of the sizes the issue names, the same from the same seed, and
// applyChange makes exactly them.
TEST(WorldChange, RandomChangesHaveTheIssuesSizesAndAreApplied) {
  SynthOptions so;
  std::mt19937_64 rng(6);
  const Model truth = synthModel(so, rng);
  const Eigen::VectorXd home = synthHome(truth, so);
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 a(seed), b(seed);
    const WorldChange moved = randomChange(ChangeKind::camera_moved, truth, home, a);
    EXPECT_EQ(moved.translation_m, randomChange(ChangeKind::camera_moved, truth, home, b).translation_m);
    EXPECT_GE(moved.translation_m.norm(), 0.01 - 1e-12);
    EXPECT_LE(moved.translation_m.norm(), 0.03 + 1e-12);
    EXPECT_GE(moved.rotation_rad.norm(), M_PI / 180 - 1e-12);
    EXPECT_LE(moved.rotation_rad.norm(), 3 * M_PI / 180 + 1e-12);
    std::vector<char> present;
    const Model m = applyChange(truth, moved, present);
    // the camera moved by that pose d in its own frame: new cTw = d^-1 old cTw
    const Iso3 d = poseToIso(truth.cameras[moved.camera].extrinsics) * poseToIso(m.cameras[moved.camera].extrinsics).inverse();
    EXPECT_LT((d.translation() - moved.translation_m).norm(), 1e-12);
    EXPECT_NEAR(Eigen::AngleAxisd(d.linear()).angle(), moved.rotation_rad.norm(), 1e-9);
    for (int c = 0; c < truth.numCameras(); ++c) {
      if (c != moved.camera) {
        EXPECT_EQ(m.cameras[c].extrinsics, truth.cameras[c].extrinsics);
      }
    }

    const WorldChange focus = randomChange(ChangeKind::camera_refocused, truth, home, a);
    EXPECT_GE(std::abs(focus.focal_scale - 1), 0.03 - 1e-12);
    EXPECT_LE(std::abs(focus.focal_scale - 1), 0.08 + 1e-12);
    const Model f = applyChange(truth, focus, present);
    EXPECT_DOUBLE_EQ(f.cameras[focus.camera].fx, truth.cameras[focus.camera].fx * focus.focal_scale);

    const WorldChange links = randomChange(ChangeKind::kinematics_changed, truth, home, a);
    ASSERT_EQ(links.dh_delta.rows(), truth.dof());
    EXPECT_LE(links.dh_delta.leftCols(1).cwiseAbs().maxCoeff(), 0.0);  // theta offsets stay
    const Model k = applyChange(truth, links, present);
    EXPECT_LT((k.dh - truth.dh - links.dh_delta).cwiseAbs().maxCoeff(), 1e-15);
  }
}

}  // namespace
}  // namespace dvs
