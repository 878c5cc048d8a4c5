// Servo a robot with the learned model's feature Jacobian inside ViSP's vpServo, through a
// joint-velocity interface that you implement for your robot.
//
// Here the "robot" is simulated (a dvs::ModelWorld); on a real arm, velocity() sends the
// command to the controller box and joints()/detect() read the encoders and the cameras.
#include <cstdio>
#include <random>

#include <dvs/evaluate.hpp>
#include <dvs/learn.hpp>
#include <dvs/model_world.hpp>
#include <dvs/synth.hpp>
#include <dvs_visp/visp_controllers.hpp>

// What the servo loop needs from your robot.
struct VelocityRobot {
  dvs::ModelWorld& sim;
  Eigen::VectorXd joints() const { return sim.joints(); }
  std::vector<dvs::Observation> detect() { return sim.observe(); }
  void velocity(const Eigen::VectorXd& qdot, double dt) { sim.setJoints(sim.joints() + dt * qdot); }
};

int main() {
  dvs::SynthOptions so;
  so.noise_px = 0.2;
  std::mt19937_64 rng(11);
  const dvs::Model truth = dvs::synthModel(so, rng);
  const Eigen::VectorXd home = dvs::synthHome(truth, so);
  dvs::LearnOptions lo;
  const dvs::Model learned = dvs::learn(dvs::synthDataset(truth, home, so, 50, rng), lo);

  dvs::ModelWorldOptions wo;
  wo.noise_px = so.noise_px;
  dvs::ModelWorld sim(truth, {}, home, wo);
  VelocityRobot robot{sim};

  // The target: what the cameras see at some configuration (taught once, by hand).
  Eigen::VectorXd q_goal = home + 0.15 * Eigen::VectorXd::Ones(home.size());
  sim.setJoints(q_goal);
  const std::vector<dvs::Observation> goal = robot.detect();
  sim.setJoints(home);

  auto controller = dvs::visp::makeLearnedJacobianController(learned, /*gain=*/3.0);
  dvs::FeatureTable current, target;
  current.resize(learned.numCameras(), learned.numFeatures());
  target.resize(learned.numCameras(), learned.numFeatures());
  target.fill(goal);
  Eigen::VectorXd q, qdot(home.size());
  std::vector<dvs::Observation> seen;
  dvs::ControlInput in;
  in.q = &q;
  in.current = &current;
  in.target = &target;
  in.current_obs = &seen;
  in.target_obs = &goal;
  in.dt = 0.1;
  controller->reset(in);
  double error = 0;
  for (int step = 0; step < 100; ++step) {
    q = robot.joints();
    seen = robot.detect();
    current.fill(seen);
    error = dvs::meanFeatureError(current, target);
    if (step % 10 == 0) std::printf("step %3d: mean feature error %.3f px\n", step, error);
    if (error < 0.5) break;
    if (const std::string why = controller->step(in, qdot); !why.empty()) {
      std::printf("controller stopped: %s\n", why.c_str());
      return 1;
    }
    robot.velocity(qdot, in.dt);
  }
  std::printf("final error %.3f px\n", error);
  return error < 1.0 ? 0 : 1;
}
