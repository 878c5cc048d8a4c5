// The servo controllers a run can use, in one registry: each entry says what it needs (a
// learned model, a calibrated one) and how to make it. The core registers the controllers that
// need no plugin (learned-inference, broyden); plugins add theirs (plugins/visp:
// learned-jacobian, calibrated-visp). A controller whose plugin was not built is registered as
// unavailable, with the reason, so that a scenario naming it is refused with that reason.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "dvs/model.hpp"
#include "dvs/servo.hpp"

namespace dvs {

/// Which model a controller predicts a target given as joints with (its own view of the world).
enum class ControllerModel { None, Learned, Calibrated };

/// What a controller is made from.
struct ControllerContext {
  const Model* learned = nullptr;     ///< the learned model (null when learning failed)
  const Model* calibrated = nullptr;  ///< the calibrated baseline's model
  int dof = 0;
  double gain = 3.0;                  ///< lambda (1/s)
  double noise_px = 0.3;              ///< the learned model's usual error (its held-out mean): a change detector's scale
  std::uint64_t seed = 1;             ///< for controllers that draw (excitation motions)
  /// The learned model's forecast error over the noise floor (dvs learn's expected_ratio); NaN
  /// when not known.
  double learned_ratio = std::numeric_limits<double>::quiet_NaN();
  /// The features are AprilTag corners numbered as the detector numbers them (tag k's are
  /// 4k .. 4k+3, tagCornerSquares), new features too: re-learning keeps each tag square.
  bool tag_corners = false;
};

struct ControllerInfo {
  std::string name;
  std::string description;
  ControllerModel model = ControllerModel::None;  ///< the model it needs and predicts targets with
  /// Makes the controller; empty when unavailable (then `unavailable` says why).
  std::function<std::unique_ptr<Controller>(const ControllerContext&)> make;
  std::string unavailable;
};

class ControllerRegistry {
 public:
  /// Adds or replaces the entry of that name.
  void add(ControllerInfo info);
  /// The entry, or null.
  const ControllerInfo* find(const std::string& name) const;
  /// Names in registration order.
  std::vector<std::string> names() const;
  /// Makes a controller. Throws std::invalid_argument for an unknown name and
  /// std::runtime_error for an unavailable one or one whose model is missing.
  std::unique_ptr<Controller> make(const std::string& name, const ControllerContext& ctx) const;

 private:
  std::vector<ControllerInfo> entries_;
};

/// learned-inference and broyden.
void addCoreControllers(ControllerRegistry& r);

/// Registers `names` as unavailable with `reason` (e.g. "needs the ViSP plugin, which this dvs
/// was built without").
void addUnavailableControllers(ControllerRegistry& r, const std::vector<std::string>& names, const std::string& reason,
                               ControllerModel model);

}  // namespace dvs
