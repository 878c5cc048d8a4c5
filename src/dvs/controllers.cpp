#include "dvs/controllers.hpp"

#include <stdexcept>

namespace dvs {

void ControllerRegistry::add(ControllerInfo info) {
  for (ControllerInfo& e : entries_)
    if (e.name == info.name) {
      e = std::move(info);
      return;
    }
  entries_.push_back(std::move(info));
}

const ControllerInfo* ControllerRegistry::find(const std::string& name) const {
  for (const ControllerInfo& e : entries_)
    if (e.name == name) return &e;
  return nullptr;
}

std::vector<std::string> ControllerRegistry::names() const {
  std::vector<std::string> n;
  for (const ControllerInfo& e : entries_) n.push_back(e.name);
  return n;
}

std::unique_ptr<Controller> ControllerRegistry::make(const std::string& name, const ControllerContext& ctx) const {
  const ControllerInfo* e = find(name);
  if (!e) {
    std::string known;
    for (const ControllerInfo& k : entries_) known += (known.empty() ? "" : ", ") + k.name;
    throw std::invalid_argument("unknown controller '" + name + "' (known: " + known + ")");
  }
  if (!e->make) throw std::runtime_error("controller '" + name + "' " + e->unavailable);
  if (e->model == ControllerModel::Learned && !ctx.learned)
    throw std::runtime_error("controller '" + name + "' needs a learned model");
  if (e->model == ControllerModel::Calibrated && !ctx.calibrated)
    throw std::runtime_error("controller '" + name + "' needs a calibrated model");
  return e->make(ctx);
}

void addCoreControllers(ControllerRegistry& r) {
  r.add({"learned-inference", "the paper's servo: joints inferred from the image in the learned model",
         ControllerModel::Learned,
         [](const ControllerContext& c) { return makeLearnedInferenceController(*c.learned, c.gain); }, ""});
  r.add({"broyden", "uncalibrated IBVS with a Broyden-updated Jacobian (no model)", ControllerModel::None,
         [](const ControllerContext& c) { return makeBroydenController(c.dof, c.gain); }, ""});
}

void addUnavailableControllers(ControllerRegistry& r, const std::vector<std::string>& names, const std::string& reason,
                               ControllerModel model) {
  for (const std::string& n : names) r.add({n, "", model, nullptr, reason});
}

}  // namespace dvs
