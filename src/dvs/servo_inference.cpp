// learned-inference (the paper's servo), kept apart from servo.cpp so that users of the loop
// alone do not pull in the inference code.
#include "dvs/infer.hpp"
#include "dvs/servo.hpp"

namespace dvs {
namespace {

class LearnedInferenceController final : public Controller {
 public:
  LearnedInferenceController(const Model& m, double gain) : model_(m), gain_(gain) {}
  std::string name() const override { return "learned-inference"; }
  void reset(const ControlInput& in) override {
    q_target_ = *in.q;
    q_current_ = *in.q;
    first_ = true;
  }
  /// A new target: infer its joints again.
  void targetChanged(const ControlInput&) override { first_ = true; }
  std::string step(const ControlInput& in, Eigen::VectorXd& qdot) override {
    InferOptions io;
    io.max_iterations = first_ ? 60 : 20;
    // The target is fixed: infer its joints once. The current pixels are inferred at every step
    // from the measured joints, and the command is the difference of the two inferences, so a
    // bias common to both (the model's error near the target) cancels. The scratch is kept, so
    // a step allocates nothing once sized.
    if (first_) {
      jointsFromImage(model_, *in.target_obs, *in.q, ws_, result_, io);
      if (!result_.ok || !result_.q.allFinite()) return "inference_failed_target";
      q_target_ = result_.q;
      first_ = false;
    }
    jointsFromImage(model_, *in.current_obs, *in.q, ws_, result_, io);
    if (!result_.ok || !result_.q.allFinite()) return "inference_failed_current";
    q_current_ = result_.q;
    qdot = q_target_ - q_current_;
    for (int i = 0; i < qdot.size(); ++i) qdot[i] = gain_ * wrapAngle(qdot[i]);
    return {};
  }

 private:
  Model model_;
  double gain_;
  Eigen::VectorXd q_target_, q_current_;
  InferWorkspace ws_;
  InferResult result_;
  bool first_ = true;
};

}  // namespace

std::unique_ptr<Controller> makeLearnedInferenceController(const Model& learned, double gain) {
  return std::make_unique<LearnedInferenceController>(learned, gain);
}

}  // namespace dvs
