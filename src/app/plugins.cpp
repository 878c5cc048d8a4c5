#include "plugins.hpp"

#include <iostream>
#include <stdexcept>

#if DVS_MUJOCO_ENABLED
#include "dvs_mujoco/events.hpp"
#include "dvs_mujoco/mujoco_world.hpp"
#endif
#if DVS_VISP_ENABLED
#include "dvs_visp/visp_controllers.hpp"
#endif

namespace dvs::app {

ControllerRegistry appControllers() {
  ControllerRegistry r;
#if DVS_VISP_ENABLED
  visp::addVispControllers(r);
#else
  addUnavailableControllers(r, {"learned-jacobian", "durable"}, "needs the ViSP plugin, which this dvs was built without",
                            ControllerModel::Learned);
  addUnavailableControllers(r, {"calibrated-visp"}, "needs the ViSP plugin, which this dvs was built without",
                            ControllerModel::Calibrated);
#endif
  addCoreControllers(r);
  return r;
}

namespace {

#if DVS_MUJOCO_ENABLED
SimWorld makeMujocoSimWorld(const WorldSpec& spec) {
  auto w = std::make_unique<sim::MujocoWorld>(spec);
  sim::MujocoWorld* p = w.get();
  SimWorld sw;
  sw.truth = [p] { return p->truth(); };
  sw.nominal = [p] { return p->nominal(); };
  sw.apply = [p](const EventSpec& e, int c) { sim::applyEvent(*p, e, c); };  // every EventKind
  sw.world = std::move(w);
  sw.backend = "mujoco";
  return sw;
}
#endif

}  // namespace

WorldFactory appWorldFactory(const std::string& backend, bool quiet) {
#if DVS_MUJOCO_ENABLED
  if (backend == "mujoco") return [](const WorldSpec& s, std::uint64_t) { return makeMujocoSimWorld(s); };
  if (backend == "auto")
    return [quiet](const WorldSpec& s, std::uint64_t seed) {
      try {
        return makeMujocoSimWorld(s);
      } catch (const std::exception& e) {
        if (!quiet) std::cerr << "dvs run: the MuJoCo world is not available (" << e.what() << "): using the model world\n";
        return makeModelSimWorld(s, seed);
      }
    };
#else
  if (backend == "mujoco") throw std::runtime_error("this dvs was built without the MuJoCo plugin (--world mujoco)");
#endif
  return makeModelSimWorld;
}

}  // namespace dvs::app
