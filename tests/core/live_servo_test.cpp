// The live servo loop (live_servo.hpp): converges within the speed and acceleration limits,
// stops with zero velocity and a reason on every kind of bad frame, and reports a bumped
// camera through the change detector.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "dvs/live_servo.hpp"
#include "servo_rig.hpp"

namespace dvs::test {
namespace {

struct LiveRig : ServoRig {
  Eigen::VectorXd q0, qt;
  std::vector<Observation> start, target;
  explicit LiveRig(std::uint64_t seed) : ServoRig("ur5", 0.1, 21, seed) {
    std::mt19937_64 rng(seed);
    EXPECT_TRUE(sampleVisibleConfiguration(*world, home, 0.2, 12, rng, qt, target));
    EXPECT_TRUE(sampleVisibleConfiguration(*world, home, 0.2, 12, rng, q0, start));
  }
  LiveFrame frame(double t) { return {t, world->joints(), world->observe()}; }
};

LiveServoOptions limitedOptions(int dof) {
  LiveServoOptions o;
  o.gain = 1.0;
  o.max_speed = Eigen::VectorXd::Constant(dof, 0.3);
  o.max_accel = Eigen::VectorXd::Constant(dof, 1.0);
  o.change.noise_px = 0.15;
  return o;
}

TEST(LiveServo, ConvergesWithinSpeedAndAccelerationLimits) {
  for (std::uint64_t seed : {3u, 4u, 5u}) {
    LiveRig r(seed);
    const LiveServoOptions o = limitedOptions(r.truth.dof());
    LiveServo servo(r.truth, r.target, o);
    const double dt = 0.1;
    Eigen::VectorXd prev = Eigen::VectorXd::Zero(r.truth.dof());
    int settled = 0, limited = 0, k = 0;
    double first_error = 0, error = 0;
    for (; k < 300 && settled < 3; ++k) {
      const LiveCommand& c = servo.step(r.frame(k * dt), k * dt);
      ASSERT_FALSE(c.stop) << "seed " << seed << " frame " << k << ": " << c.reason;
      EXPECT_EQ(c.frame, k);
      EXPECT_LE(c.qdot.cwiseAbs().maxCoeff(), 0.3 + 1e-12) << "speed limit, frame " << k;
      EXPECT_LE((c.qdot - prev).cwiseAbs().maxCoeff(), 1.0 * dt + 1e-12) << "acceleration limit, frame " << k;
      EXPECT_FALSE(c.change_event) << "a change reported in an unchanged world, frame " << k;
      if (k == 0) first_error = c.error_px;
      error = c.error_px;
      limited += c.limited;
      settled = c.converged ? settled + 1 : 0;
      prev = c.qdot;
      r.world->setJoints(r.world->joints() + c.qdot * dt);
    }
    std::cout << "seed " << seed << ": " << first_error << " px -> " << error << " px in " << k << " frames, " << limited
              << " limited\n";
    EXPECT_EQ(settled, 3) << "seed " << seed << ": not converged after " << k << " frames, error " << error
                          << " px (start " << first_error << " px)";
    EXPECT_LT(error, 1.0);
    EXPECT_GT(first_error, 20.0) << "the target should be far from the start";
    EXPECT_GT(limited, 0) << "the limits were never active: this test would not see them fail";
  }
}

TEST(LiveServo, StopsWithZeroVelocityAndAReason) {
  LiveRig r(3);
  LiveServoOptions o = limitedOptions(r.truth.dof());
  o.max_age = 0.5;
  LiveServo servo(r.truth, r.target, o);
  auto expectStop = [](const LiveCommand& c, const std::string& reason) {
    EXPECT_TRUE(c.stop) << reason;
    EXPECT_EQ(std::string(c.reason), reason);
    EXPECT_EQ(c.qdot.cwiseAbs().maxCoeff(), 0.0) << reason;
  };
  // a few good frames to get moving
  double last = 0;
  for (int k = 0; k < 5; ++k) {
    last = 0.1 * k;
    const LiveCommand& c = servo.step(r.frame(last), last);
    ASSERT_FALSE(c.stop) << c.reason;
    r.world->setJoints(r.world->joints() + c.qdot * 0.1);
  }
  double t = 0.5;
  ASSERT_GT(servo.last().qdot.norm(), 0.05);

  LiveFrame f = r.frame(t);
  f.q[2] = std::nan("");
  expectStop(servo.step(f, t), "nan_input");
  f = r.frame(t);
  f.obs[3].v = std::numeric_limits<double>::infinity();
  expectStop(servo.step(f, t), "nan_input");
  f = r.frame(t);
  f.q.conservativeResize(f.q.size() - 1);
  expectStop(servo.step(f, t), "bad_frame");
  f = r.frame(t);
  f.obs[0].camera = 7;
  expectStop(servo.step(f, t), "bad_frame");
  expectStop(servo.step(r.frame(last - 0.3), t), "out_of_order");  // before the last accepted frame
  expectStop(servo.step(r.frame(last), t), "out_of_order");        // the same stamp again
  expectStop(servo.step(r.frame(t), t + 0.8), "stale");           // captured 0.8 s ago
  f = r.frame(t);
  f.obs.resize(3);
  expectStop(servo.step(f, t), "features_lost");
  expectStop(servo.stop(0.6, "timeout"), "timeout");
  EXPECT_TRUE(std::isnan(servo.last().error_px));

  // after a stop, the robot starts again from rest within the acceleration limit (dt = 0.1 s
  // since the last accepted frame, the features_lost one at 0.5 s)
  const LiveCommand& c = servo.step(r.frame(0.6), 0.6);
  ASSERT_FALSE(c.stop) << c.reason;
  EXPECT_GT(c.qdot.norm(), 0.0);
  EXPECT_LE(c.qdot.cwiseAbs().maxCoeff(), 1.0 * 0.1 + 1e-9);
}

TEST(LiveServo, ReportsABumpedCameraOnce) {
  LiveRig r(4);
  LiveServo servo(r.truth, r.target, limitedOptions(r.truth.dof()));
  double t = 0;
  for (int k = 0; k < 10; ++k, t += 0.1) {
    const LiveCommand& c = servo.step(r.frame(t), t);
    ASSERT_FALSE(c.change_event) << "frame " << k;
    r.world->setJoints(r.world->joints() + c.qdot * 0.1);
  }
  Model bumped = r.world->truth();
  bumped.cameras[1].extrinsics = bumpedExtrinsics(bumped.cameras[1].extrinsics, Vec3(0.015, 0, 0), Vec3(0, 0.026, 0));
  r.world->setTruth(bumped);
  int events = 0, first = -1;
  for (int k = 0; k < 10; ++k, t += 0.1) {
    const LiveCommand& c = servo.step(r.frame(t), t);
    if (c.change_event && first < 0) first = k;
    events += c.change_event;
    r.world->setJoints(r.world->joints() + c.qdot * 0.1);
  }
  EXPECT_EQ(events, 1);
  EXPECT_GE(first, 0);
  EXPECT_LE(first, 2) << "seen within three frames of the bump";
  ASSERT_EQ(servo.changeDetector().changedCameras(), std::vector<int>{1});
}

TEST(LiveServo, RefusesBadOptionsAndTargets) {
  LiveRig r(3);
  LiveServoOptions o;
  o.max_speed = Eigen::VectorXd::Constant(2, 1.0);
  EXPECT_THROW(LiveServo(r.truth, r.target, o), std::invalid_argument);
  o = LiveServoOptions();
  o.gain = -1;
  EXPECT_THROW(LiveServo(r.truth, r.target, o), std::invalid_argument);
  std::vector<Observation> few(r.target.begin(), r.target.begin() + 3);
  EXPECT_THROW(LiveServo(r.truth, few, LiveServoOptions()), std::invalid_argument);
}

}  // namespace
}  // namespace dvs::test
