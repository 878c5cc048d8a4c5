// learned-dls: image-based servoing with the learned model's feature Jacobian by damped least
// squares, the law of dvs servo (live_servo.hpp) as a Controller, so that a re-learning
// controller (durable.hpp) can wrap it without ViSP.
#include <algorithm>

#include <Eigen/Cholesky>

#include "dvs/servo.hpp"

namespace dvs {
namespace {

class DlsController final : public Controller {
 public:
  DlsController(const Model& m, double gain, double damping, int min_features)
      : model_(m), gain_(gain), damping_(damping), min_features_(min_features), ws_(model_) {
    const int n = m.dof(), rows = 2 * m.numCameras() * m.numFeatures();
    J_.setZero(rows, n);
    e_.setZero(rows);
    JtJ_.setZero(n, n);
    Jte_.setZero(n);
    ldlt_.compute(Eigen::MatrixXd::Identity(n, n));
    Jpix_.setZero(2, n);
  }
  std::string name() const override { return "learned-dls"; }
  std::string step(const ControlInput& in, Eigen::VectorXd& qdot) override {
    const FeatureTable& cur = *in.current;
    const FeatureTable& tgt = *in.target;
    // the model's cameras and features, as far as the tables reach (a world may have more)
    const int nc = std::min({model_.numCameras(), cur.cameras, tgt.cameras});
    const int m = std::min({model_.numFeatures(), cur.features, tgt.features});
    forward(model_, *in.q, ws_);
    int rows = 0;
    Vec2 uv;
    for (int c = 0; c < nc; ++c)
      for (int j = 0; j < m; ++j) {
        if (!cur.valid(c, j) || !tgt.valid(c, j)) continue;
        if (!projectWithJointJacobian(model_, ws_, c, j, uv, Jpix_)) continue;  // behind the camera in the model
        J_.middleRows(rows, 2) = Jpix_;
        e_.segment<2>(rows) = cur.at(c, j) - tgt.at(c, j);
        rows += 2;
      }
    if (rows < 2 * min_features_) return "features_lost";
    const auto J = J_.topRows(rows);
    JtJ_.noalias() = J.transpose() * J;
    JtJ_.diagonal().array() += damping_ * damping_;
    Jte_.noalias() = J.transpose() * e_.head(rows);
    ldlt_.compute(JtJ_);
    qdot.noalias() = ldlt_.solve(Jte_);
    qdot *= -gain_;
    if (!qdot.allFinite()) return "nan_command";
    return {};
  }

 private:
  Model model_;
  double gain_, damping_;
  int min_features_;
  Workspace ws_;
  Eigen::MatrixXd J_;  // 2 * cameras * features x dof
  Eigen::VectorXd e_;
  Eigen::MatrixXd JtJ_;
  Eigen::VectorXd Jte_;
  Eigen::LDLT<Eigen::MatrixXd> ldlt_;
  Eigen::Matrix<double, 2, Eigen::Dynamic> Jpix_;
};

}  // namespace

std::unique_ptr<Controller> makeDlsController(const Model& learned, double gain, double damping, int min_features) {
  return std::make_unique<DlsController>(learned, gain, damping, min_features);
}

}  // namespace dvs
