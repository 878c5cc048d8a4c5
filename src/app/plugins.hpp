// What this dvs was built with: the worlds and controllers of the plugins, behind the core's
// WorldFactory and ControllerRegistry (dvs/runner.hpp, dvs/controllers.hpp).
#pragma once

#include <string>

#include "dvs/net.hpp"
#include "dvs/runner.hpp"

namespace dvs::app {

/// Every controller: the core's, the ViSP plugin's (or the same names as unavailable, with
/// the reason, when it was not built).
ControllerRegistry appControllers();

/// World factory for `backend`: "mujoco" (the MuJoCo plugin; throws when not built or when it
/// cannot start), "model" (the model-only world) or "auto" (MuJoCo when it starts, else the
/// model world, saying so on stderr unless quiet).
WorldFactory appWorldFactory(const std::string& backend, bool quiet);

/// The torch plugin's dvs::torchnet::trainNet (one of the paper's networks), from its module
/// libdurablevs_torch.so, opened on the first call: beside an installed dvs's libraries
/// (lib/durablevs), else where the build put it. Throws std::runtime_error saying where it looked
/// when the module cannot be opened, and when this dvs was built without libtorch.
PixelNet trainNetWithTorch(const Dataset& d, const NetOptions& o, NetSummary* summary);

}  // namespace dvs::app
