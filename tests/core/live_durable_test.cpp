// The live servo loop (live_servo.hpp) around the durable controller (durable.hpp), as
// `dvs servo --durable` runs it on a real arm: a camera bumped in the middle of the task is
// named within three frames, re-learned while the robot holds still and moves itself near
// where it stopped, and the task ends under 1 px in the changed world, within the speed and
// acceleration limits throughout. The same run without it ends pixels off.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <future>
#include <iostream>
#include <map>
#include <thread>

#include "dvs/durable.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/learn.hpp"
#include "dvs/live_servo.hpp"
#include "dvs/world_change.hpp"
#include "servo_rig.hpp"

namespace dvs::test {
namespace {

constexpr double kDt = 0.1, kSpeed = 0.3, kAccel = 1.0, kNoisePx = 0.1;

struct LiveDurableRig : ServoRig {
  Model learned;
  Eigen::VectorXd q0, qt;
  std::vector<Observation> seen_at_target;
  explicit LiveDurableRig(std::uint64_t seed) : ServoRig("ur5", kNoisePx, 21, seed) {
    SynthOptions so;
    so.robot = "ur5";
    so.noise_px = kNoisePx;
    so.seed = seed;
    std::mt19937_64 rng(seed);
    const Dataset train = synthDataset(truth, home, so, 50, rng);
    // learned once per seed for all the tests here (the same seed draws the same samples)
    static std::map<std::uint64_t, Model> cache;
    if (!cache.count(seed)) {
      LearnOptions lo;
      lo.seed = seed;
      cache[seed] = learn(train, lo);
    }
    learned = cache[seed];
    std::vector<Observation> start;
    EXPECT_TRUE(sampleVisibleConfiguration(*world, home, 0.2, 12, rng, qt, seen_at_target));
    EXPECT_TRUE(sampleVisibleConfiguration(*world, home, 0.2, 12, rng, q0, start));
    world->setJoints(q0);
  }
  /// The target as dvs servo --target {"q": ...} makes it: the model's pixels at qt.
  std::vector<Observation> targetPixels() const { return predictedObservations(learned, qt, seen_at_target); }
  /// Mean distance, in the world as it is now and without noise, between the features at the
  /// joints reached and at the target joints: how far off the task ended.
  double trueErrorPx() const {
    const Model& w = world->truth();
    const std::vector<Observation> at = predictedObservations(w, world->joints(), seen_at_target);
    const std::vector<Observation> want = predictedObservations(w, qt, seen_at_target);
    double sum = 0;
    for (std::size_t i = 0; i < at.size(); ++i) sum += std::hypot(at[i].u - want[i].u, at[i].v - want[i].v);
    return sum / static_cast<double>(at.size());
  }
};

LiveServoOptions liveOptions(int dof) {
  LiveServoOptions o;
  o.gain = 1.0;
  o.max_speed = Eigen::VectorXd::Constant(dof, kSpeed);
  o.max_accel = Eigen::VectorXd::Constant(dof, kAccel);
  o.change.noise_px = kNoisePx;
  return o;
}

/// Each background fit held for `frames` frames, then run (tick() after every frame): a fit
/// that takes that long, whatever the machine.
struct HeldFits {
  explicit HeldFits(int frames) : frames(frames) {}
  int frames;
  int launched = 0;
  std::vector<std::pair<int, std::packaged_task<void()>>> queue;
  std::function<std::future<void>(std::function<void()>)> launcher() {
    return [this](std::function<void()> fit) {
      std::packaged_task<void()> t(std::move(fit));
      std::future<void> done = t.get_future();
      queue.emplace_back(frames, std::move(t));
      ++launched;
      return done;
    };
  }
  void tick() {
    for (auto& [left, t] : queue)
      if (--left == 0) t();
    queue.erase(std::remove_if(queue.begin(), queue.end(), [](const auto& e) { return e.first <= 0; }), queue.end());
  }
};

/// How the durable controller's fits run: inline (each frame waits for its fits: the frames
/// below are counted exactly), or in the background as dvs servo --durable runs them, on a
/// thread of their own (launch empty) or held for frames (HeldFits).
struct Fits {
  bool background = false;
  std::function<std::future<void>(std::function<void()>)> launch;
};

std::unique_ptr<Controller> durableLaw(const Model& learned, const LiveServoOptions& o, const Fits& fits = {}) {
  DurableOptions d = liveDurableOptions();  // as dvs servo --durable: the joints below lag a period behind
  d.detector.noise_px = kNoisePx;
  d.background_fits = fits.background;
  d.launch_fit = fits.launch;
  const double gain = o.gain, damping = o.damping;
  return makeDurableController(
      learned, [=](const Model& m) { return makeDlsController(m, gain, damping); }, d);
}

WorldChange bump() {
  WorldChange c;
  c.kind = ChangeKind::camera_moved;
  c.camera = 0;
  c.translation_m = Vec3(0.015, -0.01, 0.005);
  c.rotation_rad = Vec3(0.0, 0.03, 0.01);  // 1.8 degrees
  return c;
}

struct LiveRun {
  int bump_frame = -1, detected_frame = -1;
  std::vector<DurableEvent> events;  // with the live frame at which each came, in .frame
  int limit_violations = 0, stops = 0, converged_at_end = 0;
  std::string last_reason;
  double last_error_px = 0, last_speed = 0;  // the last command's error to its target, |qdot|
  int excited = 0;  // frames it moved the arm itself to re-learn
  // background fits
  int fit_frames = 0;       // frames it held the arm while a decision's fits ran
  int holds = 0, holds_stopped = 0;  // such holds, and those that ended with the arm commanded to rest
  int hold_speedups = 0;    // frames of a hold commanded faster than the frame before
  int refining_frames = 0;  // frames of the task during which a refinement ran
};

/// Runs `frames` frames; the world's joints follow each command one period late (a real arm's
/// lag); the camera is bumped at frame `bump_at`; from frame `freeze_at` on the joints follow
/// no command (a protective stop). Frames at whose end a fit is running in the background do
/// not count towards `frames` (at most 100000 of them), so that the task gets as many frames
/// however long the fits take; `after_frame` runs after every frame.
LiveRun runLive(LiveDurableRig& r, LiveServo& servo, int frames, int bump_at, const WorldChange& change = bump(),
                int freeze_at = -1, const std::function<void()>& after_frame = {}) {
  LiveRun run;
  run.bump_frame = bump_at;
  const auto* durable = dynamic_cast<const DurableController*>(&servo.controller());
  Eigen::VectorXd prev = Eigen::VectorXd::Zero(r.learned.dof()), pending = prev;
  std::size_t seen = 0;
  bool holding = false;
  double prev_speed = 0;
  int extra = 0;
  for (int k = 0; k < frames + extra; ++k) {
    if (k == bump_at) r.world->change(change);
    const double t = k * kDt;
    const LiveCommand& c = servo.step({t, r.world->joints(), r.world->observe()}, t);
    if (c.stop) {
      ++run.stops;
      run.last_reason = c.reason;
    } else {
      run.limit_violations += c.qdot.cwiseAbs().maxCoeff() > kSpeed + 1e-12;
      run.limit_violations += (c.qdot - prev).cwiseAbs().maxCoeff() > kAccel * kDt + 1e-12;
    }
    prev = c.qdot;
    run.excited += servo.controller().adapting() && c.qdot.norm() > 0;
    run.last_error_px = c.error_px;
    run.last_speed = c.qdot.norm();
    run.converged_at_end = c.converged ? run.converged_at_end + 1 : 0;
    if (freeze_at < 0 || k < freeze_at) r.world->setJoints(r.world->joints() + pending * kDt);
    pending = c.qdot;
    if (durable)
      for (; seen < durable->log().events.size(); ++seen) {
        DurableEvent e = durable->log().events[seen];
        e.frame = k;
        if (e.what == DurableAction::Detected && run.detected_frame < 0 && k >= bump_at) run.detected_frame = k;
        run.events.push_back(e);
      }
    const bool fitting = durable && durable->fitting();
    const bool hold = fitting && servo.controller().adapting();  // a decision's fits (the task's refinements do not stop it)
    const double speed = c.stop ? 0.0 : c.qdot.norm();
    if (hold) {
      ++run.fit_frames;
      if (speed > prev_speed + 1e-12) ++run.hold_speedups;  // (from the frame that began it on)
    } else if (holding) {
      ++run.holds;
      run.holds_stopped += prev_speed == 0.0;
    }
    if (fitting && !hold) ++run.refining_frames;
    holding = hold;
    prev_speed = speed;
    if (fitting && extra < 100000) ++extra;
    if (after_frame) after_frame();
  }
  return run;
}

/// The task ended on the target within the limits: settled for 10 frames, under 1 px from it in
/// the world as it is now, no command past the speed or acceleration limit.
void expectEndedOnTarget(const LiveRun& run, const LiveDurableRig& r, const std::string& what) {
  EXPECT_EQ(run.limit_violations, 0) << what << ": a command past the speed or acceleration limit";
  EXPECT_GE(run.converged_at_end, 10) << what << ": not settled on the target (" << run.last_reason << ")";
  EXPECT_LT(r.trueErrorPx(), 1.0) << what << ": the task must end under 1 px in the changed world";
}

TEST(LiveDurable, ReLearnsACameraBumpedDuringTheTaskAndEndsOnTheTarget) {
  // bumped while the arm moves (its own frames re-learn the camera), and after it settled (it
  // must move itself through excitation waypoints first)
  for (const auto& [seed, bump_at] : {std::pair<std::uint64_t, int>{3, 30}, {4, 30}, {3, 150}, {5, 150}}) {
    LiveDurableRig r(seed);
    const LiveServoOptions o = liveOptions(r.learned.dof());
    LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o), r.qt);
    const LiveRun run = runLive(r, servo, bump_at + 370, bump_at);
    std::cout << "seed " << seed << ", bumped at frame " << bump_at << ":";
    for (const DurableEvent& e : run.events)
      std::cout << " [" << e.frame << " " << toString(e.what) << " " << toString(e.module) << "]";
    std::cout << "; moved itself in " << run.excited << " frames; ended " << r.trueErrorPx()
              << " px off in the bumped world\n";
    ASSERT_GE(run.detected_frame, 0) << "seed " << seed << ": the bump was not seen";
    EXPECT_LE(run.detected_frame - run.bump_frame, 2) << "seed " << seed << ": named within three frames";
    ASSERT_FALSE(run.events.empty());
    EXPECT_EQ(run.events.front().what, DurableAction::Detected) << "seed " << seed << ": nothing before the bump";
    EXPECT_EQ(run.events.front().module, DurableModule::CameraPose) << "seed " << seed;
    int refits = 0;
    for (const DurableEvent& e : run.events) {
      refits += e.what == DurableAction::Refit;
      EXPECT_NE(e.what, DurableAction::Failed) << "seed " << seed << ": " << e.detail;
      EXPECT_NE(e.what, DurableAction::Lost) << "seed " << seed << ": " << e.detail;
      EXPECT_NE(e.what, DurableAction::Stalled) << "seed " << seed << ": " << e.detail;
    }
    EXPECT_GE(refits, 1) << "seed " << seed;
    // at rest, its frames are one view until it moves the arm itself
    if (bump_at == 150) {
      EXPECT_GE(run.excited, 5) << "seed " << seed;
    }
    expectEndedOnTarget(run, r, "seed " + std::to_string(seed));
  }
}

// The other changes: a camera the model lacks (named to dvs servo by --new-camera), a new
// marker (new feature indices; the target, given as joints, predicted again by the new model),
// a refocus, longer links.
TEST(LiveDurable, ReLearnsEveryKindOfChangeAndEndsOnTheTarget) {
  for (ChangeKind kind : {ChangeKind::camera_added, ChangeKind::marker_swapped, ChangeKind::camera_refocused,
                          ChangeKind::kinematics_changed}) {
    LiveDurableRig r(3);
    std::mt19937_64 rng(changeSeed(3, kind));
    const WorldChange change = randomChange(kind, r.truth, r.home, rng);
    LiveServoOptions o = liveOptions(r.learned.dof());
    if (kind == ChangeKind::camera_added)
      o.new_cameras = {{change.new_camera.name, change.new_camera.width, change.new_camera.height}};
    o.new_features = r.learned.numFeatures();
    LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o), r.qt);
    const LiveRun run = runLive(r, servo, 500, 30, change);
    std::cout << toString(kind) << ":";
    for (const DurableEvent& e : run.events)
      std::cout << " [" << e.frame << " " << toString(e.what) << " " << toString(e.module) << "]";
    std::cout << "; ended " << r.trueErrorPx() << " px off\n";
    ASSERT_GE(run.detected_frame, 0) << toString(kind) << ": not seen";
    EXPECT_LE(run.detected_frame - run.bump_frame, 2) << toString(kind) << ": named within three frames";
    const DurableEvent* refit = nullptr;
    for (const DurableEvent& e : run.events)
      if (!refit && e.what == DurableAction::Refit) refit = &e;
    ASSERT_NE(refit, nullptr) << toString(kind);
    std::cout << "  first refit: " << refit->detail << "\n";
    // A refocus seen from the few frames of an arm closing in on its target is explained as
    // well by the camera's pose (focal length against depth, for a marker a few cm across):
    // either is right while the task's error stays down.
    if (kind == ChangeKind::camera_refocused)
      EXPECT_TRUE(refit->module == DurableModule::CameraPose || refit->module == DurableModule::CameraIntrinsics);
    else
      EXPECT_EQ(refit->module, expectedModule(kind)) << toString(kind);
    for (const DurableEvent& e : run.events) {
      EXPECT_NE(e.what, DurableAction::Failed) << toString(kind) << ": " << e.detail;
      EXPECT_NE(e.what, DurableAction::Lost) << toString(kind) << ": " << e.detail;
      EXPECT_NE(e.what, DurableAction::Stalled) << toString(kind) << ": " << e.detail;
    }
    expectEndedOnTarget(run, r, toString(kind));
  }
}

// As dvs servo --durable fits: in the background, every frame answered meanwhile. Each fit is
// held for 15 frames here (a full re-learn's 0.4 s at 30 Hz; a pose refit takes 0.1-1 ms):
// the arm is brought to rest and kept there while a decision's fits run, the task goes on while
// a refinement's run, and the task ends on the target as with the fits inline.
TEST(LiveDurable, FitsInTheBackgroundHoldTheArmStillAndTheTaskEndsOnTheTarget) {
  for (const auto& [seed, bump_at] : {std::pair<std::uint64_t, int>{3, 30}, {5, 150}}) {
    LiveDurableRig r(seed);
    const LiveServoOptions o = liveOptions(r.learned.dof());
    HeldFits held(15);
    LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o, {true, held.launcher()}), r.qt);
    const LiveRun run = runLive(r, servo, bump_at + 370, bump_at, bump(), -1, [&] { held.tick(); });
    std::cout << "seed " << seed << ", bumped at frame " << bump_at << ":";
    for (const DurableEvent& e : run.events)
      std::cout << " [" << e.frame << " " << toString(e.what) << " " << toString(e.module) << "]";
    std::cout << "; " << held.launched << " fits, held " << run.fit_frames << " frames in " << run.holds
              << " holds, refined during " << run.refining_frames << " frames of the task; ended " << r.trueErrorPx()
              << " px off\n";
    ASSERT_GE(run.detected_frame, 0) << "seed " << seed;
    EXPECT_LE(run.detected_frame - run.bump_frame, 2) << "seed " << seed;
    int refits = 0, refined = 0;
    for (const DurableEvent& e : run.events) {
      refits += e.what == DurableAction::Refit;
      refined += e.what == DurableAction::Refined;
      EXPECT_NE(e.what, DurableAction::Failed) << "seed " << seed << ": " << e.detail;
      EXPECT_NE(e.what, DurableAction::Lost) << "seed " << seed << ": " << e.detail;
    }
    EXPECT_GE(refits, 1) << "seed " << seed;
    EXPECT_GE(held.launched, 2) << "seed " << seed << ": the decision's fits and a refinement's, through the launcher";
    EXPECT_TRUE(held.queue.empty() || held.queue.size() == 1u) << "one fit at a time";
    // every hold brought the arm to rest, never faster than the frame before
    EXPECT_GE(run.holds, 1) << "seed " << seed;
    EXPECT_EQ(run.holds_stopped, run.holds) << "seed " << seed;
    EXPECT_EQ(run.hold_speedups, 0) << "seed " << seed;
    EXPECT_GE(run.fit_frames, 15 * run.holds - run.holds) << "seed " << seed << ": each hold lasts its fit";
    // a refinement ran while the task went on, and was taken
    EXPECT_GT(run.refining_frames, 0) << "seed " << seed;
    EXPECT_GE(refined, 1) << "seed " << seed;
    EXPECT_EQ(run.stops, 0) << "seed " << seed << ": " << run.last_reason;
    expectEndedOnTarget(run, r, "seed " + std::to_string(seed));
  }
}

// A second bump while a refinement of the first runs in the background: that refinement is of
// the world before, and is dropped (it runs on, unseen); the second bump is re-learned like the
// first (the same module fitted again on every frame since the first bump explains neither, so
// it is a new change).
TEST(LiveDurable, ASecondBumpDuringABackgroundRefinementDropsItAndIsReLearned) {
  LiveDurableRig r(3);
  const LiveServoOptions o = liveOptions(r.learned.dof());
  HeldFits held(15);
  LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o, {true, held.launcher()}), r.qt);
  const auto* durable = dynamic_cast<const DurableController*>(&servo.controller());
  WorldChange second = bump();
  second.translation_m = Vec3(-0.01, 0.015, 0.0);
  second.rotation_rad = Vec3(0.02, 0.0, -0.02);
  int frame = 0, second_at = -1;
  std::size_t events_before_second = 0;
  const LiveRun run = runLive(r, servo, 500, 30, bump(), -1, [&] {
    ++frame;
    held.tick();
    // once the first bump was re-learned and a refinement is running while the task goes on
    if (second_at < 0 && durable->fitting() && !durable->adapting() && !durable->log().events.empty() &&
        durable->log().events.back().what == DurableAction::Verified) {
      r.world->change(second);
      second_at = frame;
      events_before_second = durable->log().events.size();
    }
  });
  std::cout << "second bump at frame " << second_at << ":";
  for (const DurableEvent& e : run.events)
    std::cout << " [" << e.frame << " " << toString(e.what) << " " << toString(e.module) << "]";
  std::cout << "; " << held.launched << " fits; ended " << r.trueErrorPx() << " px off\n";
  ASSERT_GE(second_at, 0) << "no refinement ran in the background after the first refit";
  ASSERT_GT(run.events.size(), events_before_second);
  // after the second bump: no refinement of the world before is taken, a new change is named
  // and re-learned
  const DurableEvent& next = run.events[events_before_second];
  EXPECT_NE(next.what, DurableAction::Refined) << "the dropped refinement was taken: " << next.detail;
  int detected = 0, refits = 0;
  for (std::size_t i = events_before_second; i < run.events.size(); ++i) {
    // named within three frames, plus the frames of the fit that tells a new change from the
    // module seen from new poses (15 here; a pose refit takes 0.1-1 ms)
    if (run.events[i].what == DurableAction::Detected && detected == 0) {
      EXPECT_LE(run.events[i].frame - second_at, 2 + held.frames) << "named late";
    }
    detected += run.events[i].what == DurableAction::Detected;
    refits += run.events[i].what == DurableAction::Refit;
    EXPECT_NE(run.events[i].what, DurableAction::Failed) << run.events[i].detail;
  }
  EXPECT_EQ(detected, 1);
  EXPECT_GE(refits, 1);
  EXPECT_EQ(run.hold_speedups, 0);
  EXPECT_EQ(run.holds_stopped, run.holds);
  expectEndedOnTarget(run, r, "twice bumped");
}

// The same on a thread of their own (the default launcher), the loop at 1 kHz while a fit runs:
// how many frames a fit spans depends on the machine, and the outcome must not.
TEST(LiveDurable, FitsOnAThreadOfTheirOwnEndOnTheTarget) {
  LiveDurableRig r(3);
  const LiveServoOptions o = liveOptions(r.learned.dof());
  LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o, {true, {}}), r.qt);
  const auto* durable = dynamic_cast<const DurableController*>(&servo.controller());
  const LiveRun run = runLive(r, servo, 400, 30, bump(), -1, [&] {
    if (durable->fitting()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  std::cout << "held " << run.fit_frames << " frames in " << run.holds << " holds, refined during " << run.refining_frames
            << " frames of the task; ended " << r.trueErrorPx() << " px off\n";
  int refits = 0;
  for (const DurableEvent& e : run.events) {
    refits += e.what == DurableAction::Refit;
    EXPECT_NE(e.what, DurableAction::Failed) << e.detail;
  }
  EXPECT_GE(refits, 1);
  EXPECT_EQ(run.hold_speedups, 0);
  expectEndedOnTarget(run, r, "on a thread");
}

TEST(LiveDurable, WithoutItTheSameBumpLeavesTheTaskPixelsOff) {
  LiveDurableRig r(3);
  const LiveServoOptions o = liveOptions(r.learned.dof());
  LiveServo servo(r.learned, r.targetPixels(), o);
  const LiveRun run = runLive(r, servo, 400, 30);
  std::cout << "ended " << r.trueErrorPx() << " px off in the bumped world, " << run.last_error_px
            << " px from the stale model's pixels, at " << run.last_speed << " rad/s\n";
  // it settles (the two cameras pull it to one compromise), in the wrong place
  EXPECT_LT(run.last_speed, 0.01) << "rad/s (the speed limit is " << kSpeed << ")";
  EXPECT_GT(r.trueErrorPx(), 5.0);
}

TEST(LiveDurable, AStopOfItsOwnHoldsForEveryLaterFrame) {
  LiveDurableRig r(3);
  const LiveServoOptions o = liveOptions(r.learned.dof());
  LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o), r.qt);
  double t = 0;
  for (int k = 0; k < 5; ++k, t += kDt) ASSERT_FALSE(servo.step({t, r.world->joints(), r.world->observe()}, t).stop);
  // the marker is gone: the robot holds still (features_lost), and after 20 frames the durable
  // controller stops for good
  std::string reason;
  for (int k = 0; k < 20; ++k, t += kDt) {
    const LiveCommand& c = servo.step({t, r.world->joints(), {}}, t);
    EXPECT_TRUE(c.stop) << "frame " << k;
    reason = c.reason;
  }
  EXPECT_EQ(reason, "marker_lost");
  const DurableController& law = dynamic_cast<const DurableController&>(servo.controller());
  ASSERT_FALSE(law.log().events.empty());
  EXPECT_EQ(law.log().events.back().what, DurableAction::Lost);
  EXPECT_FALSE(law.log().events.back().module.has_value()) << "lost while servoing: nothing was being re-learned";
  const LiveCommand& c = servo.step({t, r.world->joints(), r.world->observe()}, t);
  EXPECT_TRUE(c.stop);
  EXPECT_EQ(std::string(c.reason), "marker_lost") << "the marker back does not restart the robot";
  EXPECT_EQ(c.qdot.cwiseAbs().maxCoeff(), 0.0);
}

// The arm at rest when the camera is bumped, and in a protective stop: it cannot follow the
// excitation the controller asks for. The controller stops the robot for good, with a reason,
// max_stalled_frames frames after it began asking, and never asks past the limits meanwhile.
TEST(LiveDurable, AnArmThatDoesNotFollowTheExcitationStopsIt) {
  LiveDurableRig r(3);
  const LiveServoOptions o = liveOptions(r.learned.dof());
  LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o), r.qt);
  const int bump_at = 150;
  const LiveRun run = runLive(r, servo, 260, bump_at, bump(), bump_at);
  for (const DurableEvent& e : run.events) std::cout << " [" << e.frame << " " << toString(e.what) << "]";
  std::cout << "\n";
  ASSERT_GE(run.detected_frame, 0);
  EXPECT_LE(run.detected_frame - bump_at, 2);
  const DurableEvent* stalled = nullptr;
  for (const DurableEvent& e : run.events) {
    if (!stalled && e.what == DurableAction::Stalled) stalled = &e;
    EXPECT_NE(e.what, DurableAction::Refit) << "a frozen arm gives one view: nothing to re-learn from";
  }
  ASSERT_NE(stalled, nullptr) << "the excitation was never timed out";
  EXPECT_EQ(stalled->module, DurableModule::CameraPose) << "the module it was asking to move for";
  const int asked = liveDurableOptions().max_stalled_frames;
  EXPECT_GE(stalled->frame - run.detected_frame, asked - 1);
  EXPECT_LE(stalled->frame - run.detected_frame, asked + 2);
  EXPECT_EQ(run.last_reason, "arm_stalled") << "the stop holds to the last frame";
  EXPECT_EQ(run.last_speed, 0.0);
  EXPECT_EQ(run.limit_violations, 0);
}

TEST(LiveDurable, NewCamerasAndFeaturesNeedARelearningController) {
  LiveDurableRig r(3);
  LiveServoOptions o = liveOptions(r.learned.dof());
  o.new_cameras = {{"cam2", 640, 480}};
  EXPECT_THROW(LiveServo(r.learned, r.targetPixels(), o), std::invalid_argument);
  o.new_cameras.clear();
  o.new_features = 8;
  EXPECT_THROW(LiveServo(r.learned, r.targetPixels(), o), std::invalid_argument);
  // with one, a detection of the new camera is a frame like any other, not a bad one
  o.new_cameras = {{"cam2", 640, 480}};
  LiveServo servo(r.learned, r.targetPixels(), o, durableLaw(r.learned, o), r.qt);
  std::vector<Observation> obs = r.world->observe();
  obs.push_back({2, 13, 320, 240});
  EXPECT_NE(std::string(servo.step({0, r.world->joints(), obs}, 0).reason), "bad_frame");
  obs.push_back({3, 0, 320, 240});  // a camera nobody named
  EXPECT_EQ(std::string(servo.step({0.1, r.world->joints(), obs}, 0.1).reason), "bad_frame");
}

}  // namespace
}  // namespace dvs::test
