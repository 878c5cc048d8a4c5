// Use the MuJoCo world as a test bench: a simulated arm with AprilTag markers, rendered
// off-screen and detected like real images; collect babbling samples, learn, and compare the
// learned model with the simulator's true one.
//
//   mujoco_test_bench SCENARIO.yaml      (e.g. share/durablevs/scenarios/ur5.yaml)
#include <cstdio>
#include <exception>
#include <random>

#include <dvs/evaluate.hpp>
#include <dvs/learn.hpp>
#include <dvs/runner.hpp>
#include <dvs/scenario.hpp>
#include <dvs_mujoco/mujoco_world.hpp>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SCENARIO.yaml\n", argv[0]);
    return 2;
  }
  try {
    const dvs::Scenario sc = dvs::loadScenario(argv[1]);
    dvs::sim::MujocoWorld world(sc.world);  // MuJoCo + OSMesa + AprilTag
    std::printf("%s: %d joints, %d features, %zu cameras\n", sc.name.c_str(), world.dof(), world.numFeatures(),
                world.cameras().size());

    std::mt19937_64 rng(sc.seed);
    dvs::BabbleOptions babble;
    babble.samples = 50;
    const dvs::Dataset train = dvs::collectBabble(world, babble, rng);
    babble.samples = 50;
    const dvs::Dataset test = dvs::collectBabble(world, babble, rng);

    dvs::LearnOptions lo;
    const dvs::Model learned = dvs::learn(train, lo);
    const double err = dvs::evaluate(learned, test).overall.mean;
    const double floor = dvs::evaluate(world.truth(), test).overall.mean;  // the detector's noise
    std::printf("held-out error: learned %.3f px, true model %.3f px (ratio %.2f)\n", err, floor, err / floor);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
