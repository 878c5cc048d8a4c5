// A synthetic case for the core tests: a true model, a training set and 100 held-out samples
// from the same seed (dvs::synth), and a learned model's test error over the noise floor.
#pragma once

#include <random>

#include "dvs/evaluate.hpp"
#include "dvs/synth.hpp"

namespace dvs::test {

struct Case {
  Model truth;
  Dataset train, test;
};

/// o's robot, cameras and features; `train_samples` to learn from and 100 held out (without
/// outliers), all drawn from o.seed.
inline Case makeCase(SynthOptions o, int train_samples) {
  std::mt19937_64 rng(o.seed);
  Case c;
  c.truth = synthModel(o, rng);
  const Eigen::VectorXd home = synthHome(c.truth, o);
  c.train = synthDataset(c.truth, home, o, train_samples, rng);
  SynthOptions t = o;
  t.outlier_rate = 0;
  c.test = synthDataset(c.truth, home, t, 100, rng);
  return c;
}

/// Test error of `learned` over the noise floor (the true model's error on the same samples).
inline double ratioToFloor(const Model& learned, const Case& c) {
  return evaluate(learned, c.test).overall.mean / evaluate(c.truth, c.test).overall.mean;
}

}  // namespace dvs::test
