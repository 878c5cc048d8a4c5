// Online re-learning of one module of a learned model (paper section V-C): after a bumped
// camera, a new marker or a changed link, only that module is fitted to a few new samples;
// the modules that stay fixed keep the model's gauge.
#pragma once

#include <vector>

#include "dvs/formats.hpp"
#include "dvs/learn.hpp"

namespace dvs {

/// The modules of a model that refit() may change; the rest stays as it is.
struct RefitModules {
  std::vector<int> cameras;   ///< the poses (extrinsics) of these cameras (indices): a bump
  bool intrinsics = false;    ///< also the intrinsics of those cameras (a new or refocused one)
  bool structure = false;     ///< the features on the end effector
  bool kinematics = false;    ///< base pose and DH table
};

/// Online re-learning of one module: re-fits only the chosen modules of `m` to the samples of
/// `d` (after a bumped camera, a new marker or a changed link, a few new samples suffice),
/// starting from m, with learn()'s robust loss and outlier rejection; the model's gauge is
/// kept by the modules that stay fixed. Throws std::invalid_argument when nothing is chosen,
/// everything is (use learn()), d does not fit m's shape, or d has too few observations for
/// the chosen parameters (the message says how many are needed).
Model refit(const Model& m, const Dataset& d, const RefitModules& which, const LearnOptions& o,
            LearnSummary* summary = nullptr);

}  // namespace dvs
