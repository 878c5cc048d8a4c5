// The scenario runner's five world changes (dvs/experiment.hpp's EventSpec) made in the MuJoCo
// world through applyEvent, the function behind the runner's sw.apply: after each change the
// true model predicts what the world detects as well as before it, and the change moved the
// pixels (the model of before is far off).
//
// Tolerances come from the unchanged worlds' noise floor (mujoco_world_test's
// TrueModelPredictsDetectionsToDetectorAccuracy, 25 babbled samples; measured on the ur5,
// xarm6 and baxter worlds: mean 0.155-0.164 px, median 0.080-0.088 px, signed mean
// |u|, |v| <= 0.013 px): mean < 0.3, median < 0.2, |signed| < 0.05 px, as there, on 20
// samples. The values measured before and after each change are printed as "[ info ]"; on
// the llvmpipe build machine: before 0.14-0.19 px mean, 0.08-0.10 median; after each change
// 0.16-0.20 mean, 0.09-0.15 median, |signed| <= 0.03 (the swapped-in 8.5 cm tags' median
// 0.146 px is the marker's own: a world built with it from the start detects the same
// pixels); the model of before the change is 8.7 (refocus) to 45 (swap) px off.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "dvs/experiment.hpp"
#include "dvs/scenario.hpp"
#include "dvs_mujoco/events.hpp"
#include "dvs_mujoco/mujoco_world.hpp"
#include "mujoco/sim_residuals.hpp"
#include "test_paths.hpp"

namespace dvs::sim {
namespace {

using test::babble;
using test::Recording;
using test::Residuals;
using test::residuals;

constexpr double kMeanPx = 0.3, kMedianPx = 0.2, kBiasPx = 0.05;
constexpr int kSamples = 20;

const WorldSpec& ur5() {
  static const WorldSpec spec = loadScenario(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/ur5.yaml").world;
  return spec;
}

void print(const char* what, const Residuals& r) {
  std::printf("[ info ] %-34s %4d corners, mean %7.3f median %7.3f px, signed u %+.4f v %+.4f px\n", what, r.count,
              r.mean, r.median, r.signed_u, r.signed_v);
}

// The true model explains the recording to the detector's accuracy, without bias.
void expectNoiseFloor(const Residuals& r, int min_count) {
  EXPECT_GE(r.count, min_count);
  EXPECT_LT(r.mean, kMeanPx);
  EXPECT_LT(r.median, kMedianPx);
  EXPECT_LT(std::abs(r.signed_u), kBiasPx);
  EXPECT_LT(std::abs(r.signed_v), kBiasPx);
}

// The unchanged world, measured the same way as after the change.
Residuals before(MujocoWorld& w, unsigned seed) {
  const Residuals r = residuals(w.truth(), babble(w, kSamples, seed));
  print("before the change", r);
  expectNoiseFloor(r, kSamples * 8);
  return r;
}

TEST(MujocoEvents, BumpCamera) {
  MujocoWorld w(ur5());
  before(w, 11);
  const Model old = w.truth();
  EventSpec e;
  e.kind = EventKind::BumpCamera;
  e.translation_m = Vec3(0.012, 0.008, 0);
  e.rotation_rad = Vec3(0, 1.5, 0) * M_PI / 180;
  applyEvent(w, e, 1);
  const Recording data = babble(w, kSamples, 12);
  const Residuals now = residuals(w.truth(), data), stale = residuals(old, data, 1);
  print("bump_camera: truth after", now);
  print("bump_camera: truth before, camera 1", stale);
  expectNoiseFloor(now, kSamples * 8);
  EXPECT_GT(stale.mean, 10.0);
  EXPECT_LT(residuals(old, data, 0).mean, kMeanPx);  // the other camera did not move
}

TEST(MujocoEvents, AddCamera) {
  MujocoWorld w(ur5());
  before(w, 21);
  EventSpec e;
  e.kind = EventKind::AddCamera;
  e.new_camera = w.spec().cameras[1];
  e.new_camera.name = "top";
  e.new_camera.position += Vec3(-0.2, 0.4, 0.3);
  e.new_camera.fovy = 40;
  e.new_camera.width = 800;  // bigger than the others: the off-screen buffer grows mid-run
  e.new_camera.height = 600;
  applyEvent(w, e, -1);
  ASSERT_EQ(w.cameras().size(), 3u);
  EXPECT_EQ(w.cameras().back().name, "top");
  const Model truth = w.truth();
  ASSERT_EQ(truth.numCameras(), 3);
  const Camera expected = cameraFromSpec(e.new_camera);
  EXPECT_EQ(truth.cameras[2].name, "top");
  EXPECT_EQ(truth.cameras[2].width, 800);
  EXPECT_DOUBLE_EQ(truth.cameras[2].fy, expected.fy);
  const Recording data = babble(w, kSamples, 22);
  const Residuals now = residuals(truth, data), added = residuals(truth, data, 2);
  print("add_camera: truth after", now);
  print("add_camera: truth after, new camera", added);
  expectNoiseFloor(now, kSamples * 12);
  expectNoiseFloor(added, kSamples * 4);  // the new camera sees the marker, where truth says
  EXPECT_THROW(applyEvent(w, e, -1), std::invalid_argument);  // the same name again
}

TEST(MujocoEvents, RefocusCameraScalesTheFocalAndShiftsThePrincipalPoint) {
  MujocoWorld w(ur5());
  before(w, 31);
  const Model old = w.truth();
  EventSpec e;
  e.kind = EventKind::RefocusCamera;
  e.focal_scale = 1.06;
  e.principal_shift_px = Vec2(3.4, -2.7);  // subpixel on purpose
  applyEvent(w, e, 0);
  const Model truth = w.truth();
  const Camera &a = old.cameras[0], &b = truth.cameras[0];
  EXPECT_EQ(b.fx, a.fx * 1.06);  // exactly what the change says
  EXPECT_EQ(b.fy, a.fy * 1.06);
  EXPECT_EQ(b.cx, a.cx + 3.4);
  EXPECT_EQ(b.cy, a.cy - 2.7);
  EXPECT_NEAR(w.spec().cameras[0].fovy, 2 * std::atan(240 / b.fy) * 180 / M_PI, 1e-12);
  EXPECT_EQ(truth.cameras[1].fx, old.cameras[1].fx);  // the other camera is untouched

  const Recording data = babble(w, kSamples, 32);
  const Residuals now = residuals(truth, data), now0 = residuals(truth, data, 0);
  print("refocus_camera: truth after", now);
  print("refocus_camera: truth after, camera 0", now0);
  expectNoiseFloor(now, kSamples * 8);
  expectNoiseFloor(now0, kSamples * 4);
  // each half of the change is seen: without the shift the residuals have the shift as their
  // bias; without the focal change they are several pixels off but the bias is gone
  Model no_shift = truth, no_focal = truth;
  no_shift.cameras[0].cx = a.cx;
  no_shift.cameras[0].cy = a.cy;
  no_focal.cameras[0].fx = a.fx;
  no_focal.cameras[0].fy = a.fy;
  const Residuals rs = residuals(no_shift, data, 0), rf = residuals(no_focal, data, 0), ro = residuals(old, data, 0);
  print("refocus_camera: focal only, camera 0", rs);
  print("refocus_camera: shift only, camera 0", rf);
  print("refocus_camera: truth before, camera 0", ro);
  EXPECT_NEAR(rs.signed_u, 3.4, kBiasPx);
  EXPECT_NEAR(rs.signed_v, -2.7, kBiasPx);
  EXPECT_GT(rf.mean, 3.0);
  EXPECT_GT(ro.mean, 5.0);
}

TEST(MujocoEvents, RefocusTranslatesTheRenderedImage) {
  MujocoWorld w(ur5());
  Image a, b, c;
  ASSERT_TRUE(w.image(1, a));
  w.refocusCamera(1, 1.0, Vec2(5, 2));  // an integer shift: the image moves by whole pixels
  ASSERT_TRUE(w.image(1, b));
  ASSERT_EQ(b.rgb.size(), a.rgb.size());
  int differ = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int ch = 0; ch < 3; ++ch) {
        const int got = b.rgb[(y * a.width + x) * 3 + ch];
        const int want = x < 5 || y < 2 ? 0 : a.rgb[((y - 2) * a.width + x - 5) * 3 + ch];
        differ += got != want;
      }
  EXPECT_EQ(differ, 0);
  w.refocusCamera(1, 1.0, Vec2(0.5, 0));  // half a pixel more: the mean of two neighbours
  ASSERT_TRUE(w.image(1, c));
  int off = 0;
  for (int y = 2; y < a.height; ++y)
    for (int x = 6; x < a.width; ++x)
      for (int ch = 0; ch < 3; ++ch) {
        const double want = 0.5 * (b.rgb[(y * a.width + x - 1) * 3 + ch] + b.rgb[(y * a.width + x) * 3 + ch]);
        off += std::abs(c.rgb[(y * a.width + x) * 3 + ch] - want) > 0.5 + 1e-9;
      }
  EXPECT_EQ(off, 0);
  EXPECT_EQ(w.truth().cameras[1].cx, ur5().cameras[1].width / 2.0 - 0.5 + 5.5);
}

TEST(MujocoEvents, SwapMarkerNumbersTheNewFeaturesAfterTheOld) {
  MujocoWorld w(ur5());
  before(w, 41);
  const Model old = w.truth();
  const int n_old = old.numFeatures();
  ASSERT_EQ(n_old, 12);
  EventSpec e;
  e.kind = EventKind::SwapMarker;
  e.new_marker.cube_size = 0.1;
  e.new_marker.tag_size = 0.085;
  e.new_marker.ids = {3, 4};
  e.new_marker.faces = {"up", "front"};
  e.new_marker.offset = Vec3(0, 0, 0.06);
  applyEvent(w, e, -1);
  EXPECT_EQ(w.retiredFeatures(), n_old);
  ASSERT_EQ(w.numFeatures(), n_old + 8);
  const Model truth = w.truth();
  ASSERT_EQ(truth.numFeatures(), n_old + 8);
  EXPECT_EQ(w.nominal().numFeatures(), n_old + 8);
  EXPECT_TRUE(truth.features.leftCols(n_old) == old.features);  // the old ones stay where they were
  // the new tags where the texture draws them: 0.085 m on a 0.1 m face of 256 texels is 109
  // texels either side of its centre, 0.08516 m
  MarkerSpec drawn = e.new_marker;
  drawn.tag_size = 2 * 109 * 0.1 / 256;
  EXPECT_TRUE(truth.features.rightCols(8).isApprox(markerCorners(drawn), 1e-12));
  const Recording data = babble(w, kSamples, 42);
  int old_seen = 0, new_seen = 0;
  for (const auto& [q, obs] : data)
    for (const Observation& o : obs) {
      old_seen += o.feature < n_old;
      new_seen += o.feature >= n_old && o.feature < n_old + 8;
    }
  EXPECT_EQ(old_seen, 0);
  EXPECT_GE(new_seen, kSamples * 4);
  const Residuals now = residuals(truth, data);
  print("swap_marker: truth after", now);
  expectNoiseFloor(now, kSamples * 4);
  // the same detections as the old marker's numbers would be far off
  Recording renumbered = data;
  for (auto& [q, obs] : renumbered)
    for (Observation& o : obs) o.feature -= n_old;
  const Residuals stale = residuals(old, renumbered);
  print("swap_marker: truth before, old numbers", stale);
  EXPECT_GT(stale.mean, 10.0);

  // the pixels are those of a world built with the new marker, renumbered
  WorldSpec fresh_spec = ur5();
  fresh_spec.marker = e.new_marker;
  MujocoWorld fresh(fresh_spec);
  for (const auto& [q, obs] : data) {
    ASSERT_TRUE(fresh.setJoints(q));
    const std::vector<Observation> want = fresh.observe();
    ASSERT_EQ(obs.size(), want.size());
    for (std::size_t i = 0; i < obs.size(); ++i) {
      EXPECT_EQ(obs[i].feature, want[i].feature + n_old);
      EXPECT_EQ(obs[i].u, want[i].u);
      EXPECT_EQ(obs[i].v, want[i].v);
    }
  }

  // a second swap appends again; setMarker starts the numbering over
  e.new_marker = ur5().marker;
  applyEvent(w, e, -1);
  EXPECT_EQ(w.numFeatures(), n_old + 8 + n_old);
  EXPECT_EQ(w.truth().numFeatures(), n_old + 8 + n_old);
  w.setMarker(ur5().marker);
  EXPECT_EQ(w.numFeatures(), n_old);
  EXPECT_EQ(w.retiredFeatures(), 0);
  e.new_marker.ids.clear();
  e.new_marker.faces.clear();
  EXPECT_THROW(applyEvent(w, e, -1), std::invalid_argument);
  EXPECT_EQ(w.numFeatures(), n_old);
}

TEST(MujocoEvents, ChangeKinematicsMovesTheTrueDhTable) {
  MujocoWorld w(ur5());
  before(w, 51);
  const Model old = w.truth();
  EventSpec e;
  e.kind = EventKind::ChangeKinematics;
  EXPECT_THROW(applyEvent(w, e, -1), std::invalid_argument);  // not resolved for the robot
  Eigen::Matrix<double, 5, 1> row;
  row << 2, 0, 0.002, -0.003, 0;  // link 2: d +2 mm, a -3 mm
  e.link_deltas = {row};
  e.random_m = 0.001;
  e.tool_m = 0.03;
  std::mt19937_64 rng(7);
  const EventSpec r = resolveEvent(e, w.dof(), rng);
  applyEvent(w, r, -1);
  const Model truth = w.truth();
  EXPECT_LT((truth.dh - (old.dh + r.dh_delta)).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_TRUE(w.nominal().dh == ur5().robot.dh_nominal);
  const Recording data = babble(w, kSamples, 52);
  const Residuals now = residuals(truth, data), stale = residuals(old, data);
  print("change_kinematics: truth after", now);
  print("change_kinematics: truth before", stale);
  expectNoiseFloor(now, kSamples * 8);
  EXPECT_GT(stale.mean, 10.0);
  // the flange MuJoCo moves is the new DH chain's
  Workspace ws(truth);
  forward(truth, w.joints(), ws);
  EXPECT_LT((endEffector(ws).inverse() * w.flangePose()).translation().norm(), 1e-9);
  e.dh_delta = Eigen::Matrix<double, Eigen::Dynamic, 4>::Zero(3, 4);
  EXPECT_THROW(applyEvent(w, e, -1), std::invalid_argument);
}

// The runner's order during a task: every change after the others in one world, each kept
// through the rebuilds the later ones make (a refocus survives a marker swap, ...).
TEST(MujocoEvents, AllFiveInOneRun) {
  MujocoWorld w(ur5());
  std::vector<EventSpec> events(5);
  events[0].kind = EventKind::BumpCamera;
  events[0].translation_m = Vec3(-0.01, 0.02, 0.005);
  events[0].rotation_rad = Vec3(0.02, -0.01, 0.015);
  events[1].kind = EventKind::RefocusCamera;
  events[1].focal_scale = 0.95;
  events[1].principal_shift_px = Vec2(-4.25, 3.5);
  events[2].kind = EventKind::AddCamera;
  events[2].new_camera = w.spec().cameras[0];
  events[2].new_camera.name = "extra";
  events[2].new_camera.position += Vec3(0.3, -0.3, 0.2);
  events[3].kind = EventKind::SwapMarker;
  events[3].new_marker.ids = {7, 8, 9};
  events[3].new_marker.faces = {"up", "front", "right"};  // other ids on other faces
  events[3].new_marker.offset = Vec3(0, 0, 0.04);
  events[4].kind = EventKind::ChangeKinematics;
  events[4].tool_m = 0.025;
  std::mt19937_64 rng(3);
  const int cams[5] = {0, 1, -1, -1, -1};
  for (int k = 0; k < 5; ++k) {
    const Model old = w.truth();
    applyEvent(w, resolveEvent(events[k], w.dof(), rng), cams[k]);
    const Recording data = babble(w, kSamples, 60 + k);
    const Residuals now = residuals(w.truth(), data);
    print((std::string("in one run: after ") + toString(events[k].kind)).c_str(), now);
    expectNoiseFloor(now, kSamples * 8);
    if (events[k].kind != EventKind::SwapMarker && events[k].kind != EventKind::AddCamera) {
      EXPECT_GT(residuals(old, data).mean, 2.0) << toString(events[k].kind);
    }
  }
  EXPECT_EQ(w.truth().numCameras(), 3);
  EXPECT_EQ(w.truth().numFeatures(), 24);
  EXPECT_NEAR(w.truth().cameras[1].cx, 319.5 - 4.25, 1e-12);
}

TEST(MujocoEvents, RefusedChangesSayWhy) {
  MujocoWorld w(ur5());
  EventSpec e;
  e.kind = EventKind::RefocusCamera;
  try {
    applyEvent(w, e, 5);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& x) {
    EXPECT_NE(std::string(x.what()).find("refocus_camera"), std::string::npos) << x.what();
    EXPECT_NE(std::string(x.what()).find("no camera 5"), std::string::npos) << x.what();
  }
  e.focal_scale = 0;
  EXPECT_THROW(applyEvent(w, e, 0), std::invalid_argument);
  e.kind = EventKind::BumpCamera;
  EXPECT_THROW(applyEvent(w, e, -1), std::invalid_argument);
  EXPECT_EQ(w.truth().cameras[0].fx, cameraFromSpec(ur5().cameras[0]).fx);  // nothing changed
}

}  // namespace
}  // namespace dvs::sim
