// The paper's data-efficiency experiment (Table II and the error-versus-samples figure): the
// neural baselines NN1-NN4, the ablations DVS-NoFull and DVS-OnlyFull, and DVS, trained on the
// same samples of each environment and judged by FORMATS.md's metric on the same held-out
// samples, beside the noise floor (the true model's error on them).
//
// A scenario with a top-level `paper:` section (dvs run scenarios/paper.yaml):
//   name: paper
//   seed: 1
//   paper:
//     environments:                       # simulated worlds (a scenario file's world) or datasets
//       - {name: ur5, scenario: ur5.yaml}
//       - {name: my-robot, train: train.jsonl, test: test.jsonl, truth: truth.json}  # truth optional
//     samples: [50, 75, 100]              # training samples per cell
//     test_samples: 100                   # held out (simulated worlds)
//     seeds: 5                            # seeds seed, seed+1, ...
//     methods: [nn1, nn2, nn3, nn4, dvs-nofull, dvs-onlyfull, dvs]
//     efficiency: {environment: ur5, samples: [10, 20, 50, 100, 200], seeds: 1}   # optional
//     table3: true                        # dvs bench's timings (the app measures them)
//     fig3d: servo_vs_visp.yaml           # optional: a servo scenario run as Fig. 3d
//     adaptation: adaptation.yaml         # optional: Fig. 3a-c, a `dvs adapt` file (adaptation.hpp)
//     net: {max_steps: 2000, patience: 200, learning_rates: [...], weight_decays: [...], validation_fraction: 0.2}
//     learn: {max_iterations: 400}
//     workers: 2                          # methods trained at once (threads); the numbers do not change
//     search_first_seed_only: true        # networks: lr x weight-decay search on the first seed, reused after
// Relative paths are resolved against the scenario's folder. Errors are FormatErrors
// "FILE:LINE: ..." naming the key.
#pragma once

#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "dvs/learn.hpp"
#include "dvs/net.hpp"
#include "dvs/runner.hpp"
#include "dvs/scenario.hpp"
#include "dvs/world.hpp"

namespace dvs {

struct PaperEnvironment {
  std::string name;
  bool simulated = true;
  WorldSpec world;                 ///< simulated: the world of `scenario`
  double babble_rad = 0.3;         ///< simulated: the scenario's collect.babble_rad
  std::string train, test, truth;  ///< recorded: dataset files (truth: a model file, may be empty)
};

struct PaperSpec {
  std::string path, name, description;
  unsigned seed = 1;
  std::vector<PaperEnvironment> environments;
  std::vector<int> samples{50, 75, 100};
  int test_samples = 100;
  int seeds = 5;
  std::vector<std::string> methods{"nn1", "nn2", "nn3", "nn4", "dvs-nofull", "dvs-onlyfull", "dvs"};
  std::string efficiency_environment;  ///< empty: no efficiency figure
  std::vector<int> efficiency_samples{10, 20, 50, 100, 200};
  int efficiency_seeds = 1;
  bool table3 = true;
  int workers = 2;                     ///< methods trained at once (threads; results do not depend on it)
  /// Networks: the learning-rate x weight-decay search runs on the first seed of each
  /// (environment, samples, method); later seeds reuse its choice and only early-stop on
  /// their own validation split (false: search on every seed).
  bool search_first_seed_only = true;
  std::string fig3d, adaptation;       ///< scenario files (resolved), empty: not run
  NetOptions net;
  LearnOptions learn;
};

/// Every method name the experiment knows, in the paper's order.
const std::vector<std::string>& paperMethods();

/// True when the YAML file has a top-level `paper:` key (dvs run dispatches on it).
bool isPaperScenario(const std::string& path);

/// Loads and validates a paper scenario. Throws FormatError "FILE:LINE: ..." naming the key.
PaperSpec loadPaperSpec(const std::string& path);

/// One measured cell: a method trained on `samples` samples of `environment` with `seed`.
struct PaperCell {
  std::string environment, method;
  int samples = 0;
  unsigned seed = 0;
  double test_mean_px = 0;   ///< NaN when the method failed (error says why)
  double floor_px = 0;       ///< the true model on the same held-out samples; NaN without a truth
  double train_mean_px = 0;
  double seconds = 0;        ///< training time
  std::string error;
};

struct PaperTables {
  std::vector<PaperCell> table2;      ///< environments x samples x methods x seeds
  std::vector<PaperCell> efficiency;  ///< the efficiency environment x efficiency samples x methods x seeds
  std::string backend;                ///< the simulated worlds' backend ("mujoco", "model")
  double seconds = 0;
};

struct PaperHooks {
  /// Builds a simulated world (required when an environment is simulated).
  WorldFactory make_world;
  /// Trains a network; empty: the networks fail with "built without the torch plugin".
  NetTrainer train_net;
  /// Progress lines (may be empty).
  std::function<void(const std::string&)> progress;
};

/// Runs Table II and the efficiency figure. Per environment and seed, one pool of training
/// samples (the first N are the N-sample training set, so larger sets contain smaller ones)
/// and one held-out set are collected (collectBabble); a simulated environment's seed k collects with
/// spec.seed + k; a recorded one draws its training samples from a seeded shuffle of `train`.
/// A method that throws is recorded with its error, not fatal.
PaperTables runPaperTables(const PaperSpec& spec, const PaperHooks& hooks);

}  // namespace dvs
