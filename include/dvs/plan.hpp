// Where to look after a change: which of a set of reachable joint configurations to sample so
// that a few new samples determine the changed module best (optimal experimental design).
//
// A module the model knows (a camera's pose or intrinsics, the structure, the kinematics) is
// planned with the model's own Jacobians: greedily, the candidate whose pixels most reduce the
// module's prediction variance averaged over every candidate (I-optimality: the candidates
// stand for where the task goes); the first two samples are chosen together. A module the model
// does not have is planned through stand-ins: the old features for a new marker's (it sits
// about where the old one was: plan for the structure), the known cameras, poses and
// intrinsics, for a new camera (what determines a camera determines another one).
//
// Measured (dvs adapt, 20 seeds, UR5 and xArm 6, 40 candidates, 2026-12-24): from 2 planned
// samples a moved camera is 1.17-1.18x the floor where 2 random ones give 1.33-1.40x; a new
// camera 1.33-1.34x (random 1.69-1.93x).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "dvs/formats.hpp"
#include "dvs/refit.hpp"

namespace dvs {

/// What the new samples must determine.
struct PlanTarget {
  RefitModules modules;       ///< the modules to be re-learned (cameras, intrinsics, structure, kinematics)
  std::vector<int> features;  ///< the features that are seen, whose positions the structure frees (empty: all)
  bool new_camera = false;    ///< a camera the model lacks: planned as every known camera, poses and intrinsics
  bool new_features = false;  ///< a marker the model lacks: planned as the structure of the old features
};

/// The order in which to visit `candidates` (joint vectors of m.dof() entries): the first n of
/// the returned indices are the planned n samples, for every n (greedy, so nested). At most
/// `count` indices (all candidates when count < 0). Candidates where the model predicts no
/// feature of the module in an image come last, in their given order. Deterministic.
/// Throws std::invalid_argument when a candidate has the wrong size, the target names a camera
/// or feature the model does not have, or chooses no module.
/// `taken`: configurations already sampled for the module (their information is counted first,
/// so that the plan adds what they lack).
std::vector<int> planSamples(const Model& m, const std::vector<Eigen::VectorXd>& candidates, const PlanTarget& target,
                             int count = -1, const std::vector<Eigen::VectorXd>& taken = {});

}  // namespace dvs
