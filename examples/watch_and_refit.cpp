// Watch a learned model's own prediction error, notice a bumped camera, and re-learn only
// that camera's pose from the few frames seen since.
//
// The world here is a dvs::ModelWorld (pixels from a known model plus noise); a real robot
// implements dvs::World the same way.
#include <cstdio>
#include <random>

#include <dvs/adapt.hpp>
#include <dvs/evaluate.hpp>
#include <dvs/learn.hpp>
#include <dvs/model_world.hpp>
#include <dvs/refit.hpp>
#include <dvs/synth.hpp>

int main() {
  // A UR5 seen by two cameras; learn from 50 babbling samples.
  dvs::SynthOptions so;
  so.noise_px = 0.2;
  std::mt19937_64 rng(3);
  const dvs::Model truth = dvs::synthModel(so, rng);
  const Eigen::VectorXd home = dvs::synthHome(truth, so);
  dvs::LearnOptions lo;
  const dvs::Model learned = dvs::learn(dvs::synthDataset(truth, home, so, 50, rng), lo);
  const dvs::Dataset test = dvs::synthDataset(truth, home, so, 100, rng);

  dvs::ModelWorldOptions wo;
  wo.noise_px = so.noise_px;
  dvs::ModelWorld world(truth, {}, home, wo);
  dvs::ChangeDetectorOptions co;
  co.noise_px = dvs::evaluate(learned, test).overall.mean;
  dvs::ChangeDetector watch(learned, co);

  dvs::Dataset since_change;  // the frames since the detector fired
  since_change.dof = test.dof;
  since_change.features = test.features;
  since_change.cameras = test.cameras;
  std::normal_distribution<double> step(0.0, 0.1);
  for (int frame = 0; frame < 40; ++frame) {
    if (frame == 20) {  // somebody knocks camera 1: 2 cm and 2 degrees
      dvs::Model bumped = world.truth();
      bumped.cameras[1].extrinsics = dvs::bumpedExtrinsics(bumped.cameras[1].extrinsics, {0.02, 0, 0}, {0, 0.035, 0});
      world.setTruth(bumped);
    }
    Eigen::VectorXd q = home;
    for (int i = 0; i < q.size(); ++i) q[i] += step(rng);
    world.setJoints(q);
    const std::vector<dvs::Observation> obs = world.observe();
    if (since_change.samples.empty() && !watch.add(q, obs)) continue;
    if (since_change.samples.empty()) std::printf("frame %d: %s\n", frame, watch.describe().c_str());
    since_change.samples.push_back({q, obs, 0.0});
    if (since_change.samples.size() == 3) break;  // three frames pin a camera's 6 pose parameters
  }
  if (since_change.samples.empty()) {
    std::printf("no change noticed\n");
    return 1;
  }
  const dvs::Model repaired = dvs::refit(learned, since_change, watch.suggestion(), lo);

  // Judge both on new samples of the changed world.
  const dvs::Dataset after = dvs::synthDataset(world.truth(), home, so, 100, rng);
  const double floor = dvs::evaluate(world.truth(), after).overall.mean;
  const double before = dvs::evaluate(learned, after).overall.mean, now = dvs::evaluate(repaired, after).overall.mean;
  std::printf("after the bump: stale model %.2f px, refitted from %zu frames %.3f px (noise floor %.3f px)\n", before,
              since_change.samples.size(), now, floor);
  return now < 1.5 * floor ? 0 : 1;
}
