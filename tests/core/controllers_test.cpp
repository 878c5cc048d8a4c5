// The controller registry (dvs/controllers.hpp): one place that makes every controller by
// name, refusing unknown names, controllers whose plugin is missing, and model-based ones
// without a model.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "dvs/controllers.hpp"

namespace dvs {
namespace {

TEST(ControllerRegistry, RefusesUnknownUnavailableAndModelLessControllers) {
  ControllerRegistry r;
  addCoreControllers(r);
  addUnavailableControllers(r, {"learned-jacobian"}, "needs the ViSP plugin", ControllerModel::Learned);
  ControllerContext c;
  c.dof = 6;
  EXPECT_NE(r.make("broyden", c), nullptr);
  try {
    r.make("nope", c);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("known: learned-inference, broyden, learned-jacobian"), std::string::npos) << e.what();
  }
  EXPECT_THROW(r.make("learned-jacobian", c), std::runtime_error);
  EXPECT_THROW(r.make("learned-inference", c), std::runtime_error);  // no learned model given
}

}  // namespace
}  // namespace dvs
