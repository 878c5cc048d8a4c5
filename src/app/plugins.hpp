// What this dvs was built with: the worlds and controllers of the plugins, behind the core's
// WorldFactory and ControllerRegistry (dvs/runner.hpp, dvs/controllers.hpp).
#pragma once

#include <string>

#include "dvs/runner.hpp"

namespace dvs::app {

/// Every controller: the core's, the ViSP plugin's (or the same names as unavailable, with
/// the reason, when it was not built).
ControllerRegistry appControllers();

/// World factory for `backend`: "mujoco" (the MuJoCo plugin; throws when not built or when it
/// cannot start), "model" (the model-only world) or "auto" (MuJoCo when it starts, else the
/// model world, saying so on stderr unless quiet).
WorldFactory appWorldFactory(const std::string& backend, bool quiet);

}  // namespace dvs::app
