// Synthetic cases for the core tests (dvs::synth): a true model with a training set, and
// with 100 held-out samples from the same seed; a learned model's test error over the floor.
#pragma once

#include <filesystem>
#include <random>
#include <string>
#include <unistd.h>

#include "dvs/evaluate.hpp"
#include "dvs/formats.hpp"
#include "dvs/synth.hpp"

namespace dvs::test {

/// A training set of `samples` from o (its robot, cameras, features, noise), drawn from o.seed;
/// truth receives the true model.
inline Dataset synthTraining(const SynthOptions& o, int samples, Model& truth) {
  std::mt19937_64 rng(o.seed);
  truth = synthModel(o, rng);
  return synthDataset(truth, synthHome(truth, o), o, samples, rng);
}

/// d as `dvs learn` reads it after `dvs synth` wrote it (pixels to 10 digits): written to a
/// scratch file named after `name` and read back.
inline Dataset asWritten(const Dataset& d, const std::string& name) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("dvs_" + name + "_" + std::to_string(::getpid()) + ".jsonl")).string();
  writeDataset(path, d);
  Dataset back = readDataset(path);
  std::filesystem::remove(path);
  return back;
}

/// The detections of d more than `px` from where the true model puts them: with pixel noise well
/// below `px`, the wrong ones synthDataset's outlier_rate made (at least 8 px off on each axis).
inline std::size_t wrongDetections(const Model& truth, const Dataset& d, double px = 5) {
  std::size_t n = 0;
  for (double e : observationErrors(truth, d)) n += e > px;
  return n;
}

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
  c.test = synthHeldOut(c.truth, home, o, 100, rng);
  return c;
}

/// Test error of `learned` over the noise floor (the true model's error on the same samples).
inline double ratioToFloor(const Model& learned, const Case& c) {
  return evaluate(learned, c.test).overall.mean / evaluate(c.truth, c.test).overall.mean;
}

}  // namespace dvs::test
