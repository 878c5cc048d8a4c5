// A servo test bench shared by tests/core and tests/visp: a synthesized true model (two
// cameras, twelve features) driving a ModelWorld with seeded pixel noise, joint limits of
// +-pi around home and 1 rad/s velocity limits.
#pragma once

#include <memory>
#include <random>
#include <string>

#include "dvs/model_world.hpp"
#include "dvs/synth.hpp"

namespace dvs::test {

struct ServoRig {
  Model truth;
  Eigen::VectorXd home;
  std::unique_ptr<ModelWorld> world;
  ServoRig(const std::string& robot, double noise_px, std::uint64_t model_seed, std::uint64_t world_seed) {
    SynthOptions o;
    o.robot = robot;
    o.cameras = 2;
    o.features = 12;
    o.seed = model_seed;
    std::mt19937_64 rng(o.seed);
    truth = synthModel(o, rng);
    home = synthHome(truth, o);
    JointLimits lim;
    lim.lower = home.array() - M_PI;
    lim.upper = home.array() + M_PI;
    lim.max_velocity = Eigen::VectorXd::Constant(truth.dof(), 1.0);
    ModelWorldOptions wo;
    wo.noise_px = noise_px;
    wo.seed = world_seed;
    world = std::make_unique<ModelWorld>(truth, lim, home, wo);
  }
};

}  // namespace dvs::test
