// A live servo loop that stays right when the world changes: dvs::LiveServo (the safety of a
// real arm: speed and acceleration limits, bad frames refused) around the durable controller
// (dvs::makeDurableController), which notices a bumped camera from its own prediction error,
// holds the arm, re-learns that camera and finishes the task. `dvs servo --durable` is this
// loop on standard input and output.
//
// The world here is a dvs::ModelWorld (pixels from a known model plus noise) whose joints
// follow each command one frame late, as a real arm's do.
#include <cmath>
#include <cstdio>
#include <random>

#include <dvs/durable.hpp>
#include <dvs/learn.hpp>
#include <dvs/live_servo.hpp>
#include <dvs/model_world.hpp>
#include <dvs/synth.hpp>
#include <dvs/world_change.hpp>

int main() {
  // A UR5 seen by two cameras; learn from 50 babbling samples.
  dvs::SynthOptions so;
  so.noise_px = 0.2;
  std::mt19937_64 rng(5);
  const dvs::Model truth = dvs::synthModel(so, rng);
  const Eigen::VectorXd home = dvs::synthHome(truth, so);
  dvs::LearnOptions lo;
  const dvs::Model learned = dvs::learn(dvs::synthDataset(truth, home, so, 50, rng), lo);

  dvs::ModelWorldOptions wo;
  wo.noise_px = so.noise_px;
  dvs::ModelWorld world(truth, {}, home, wo);
  // The task: the joints qt, turned into the pixels the learned model predicts there.
  Eigen::VectorXd qt, q0;
  std::vector<dvs::Observation> at_target, at_start;
  if (!dvs::sampleVisibleConfiguration(world, home, 0.2, 12, rng, qt, at_target) ||
      !dvs::sampleVisibleConfiguration(world, home, 0.2, 12, rng, q0, at_start))
    return 1;
  world.setJoints(q0);

  dvs::LiveServoOptions o;
  o.gain = 1.0;
  o.max_speed = Eigen::VectorXd::Constant(learned.dof(), 0.3);  // rad/s
  o.max_accel = Eigen::VectorXd::Constant(learned.dof(), 1.0);  // rad/s^2
  dvs::DurableOptions d = dvs::liveDurableOptions();  // joints a frame late, one long task
  d.detector.noise_px = so.noise_px;
  // A real arm's loop keeps the fits in the background (the preset): every frame is answered
  // while they run, the arm held still. This simulated arm runs faster than any clock, so each
  // frame waits for its fits instead, and the run is the same on every machine.
  d.background_fits = false;
  auto law = dvs::makeDurableController(
      learned, [&](const dvs::Model& m) { return dvs::makeDlsController(m, o.gain, o.damping); }, d);
  const auto& durable = *law;
  dvs::LiveServo servo(learned, dvs::predictedObservations(learned, qt, at_target), o, std::move(law), qt);

  const double dt = 0.1;
  Eigen::VectorXd pending = Eigen::VectorXd::Zero(learned.dof());
  std::size_t events = 0;
  for (int frame = 0; frame < 300; ++frame) {
    if (frame == 40) {  // somebody knocks camera 1: 2 cm and 2 degrees
      dvs::WorldChange bump;
      bump.camera = 1;
      bump.translation_m = dvs::Vec3(0.02, 0, 0);
      bump.rotation_rad = dvs::Vec3(0, 0.035, 0);
      world.change(bump);
      std::printf("frame %d: camera 1 bumped\n", frame);
    }
    const dvs::LiveCommand& c = servo.step({frame * dt, world.joints(), world.observe()}, frame * dt);
    world.setJoints(world.joints() + pending * dt);  // the arm moves on the previous command
    pending = c.qdot;
    for (; events < durable.log().events.size(); ++events) {
      const dvs::DurableEvent& e = durable.log().events[events];
      std::printf("frame %d: %s %s: %s\n", frame, dvs::toString(e.what), dvs::toString(e.module), e.detail.c_str());
    }
  }

  // How far off the task ended, in the bumped world and without noise.
  const dvs::Model& now = world.truth();
  const auto reached = dvs::predictedObservations(now, world.joints(), at_target);
  const auto wanted = dvs::predictedObservations(now, qt, at_target);
  double off = 0;
  for (std::size_t i = 0; i < reached.size(); ++i) off += std::hypot(reached[i].u - wanted[i].u, reached[i].v - wanted[i].v);
  off /= static_cast<double>(reached.size());
  std::printf("ended %.3f px from the target in the bumped world\n", off);
  return off < 1.0 ? 0 : 1;
}
