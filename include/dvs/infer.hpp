// Inference in a learned model (paper section IV).
#pragma once

#include <Eigen/Cholesky>

#include "dvs/formats.hpp"

namespace dvs {

struct InferOptions {
  int max_iterations = 30;
  double huber_px = 3.0;     ///< robust loss threshold
  double tolerance = 1e-10;  ///< stop when the step is this small (radians)
};

struct InferResult {
  Eigen::VectorXd q;         ///< estimated joints (or pose as [t, r] for poseFromImage)
  double mean_px = 0;        ///< mean pixel error of the used observations at the result
  int used = 0;              ///< observations used
  int iterations = 0;
  bool ok = false;           ///< converged with enough observations
};

// Observations of a camera or feature the model lacks (a camera added to the world, a new
// marker's corners) are left out by every solver, like those predicted behind a camera.

/// End-effector pose wTe ([t, r]) from the detections, by PnP on the learned structure and
/// cameras (Levenberg-Marquardt from `wTe0`).
InferResult poseFromImage(const Model& m, const std::vector<Observation>& obs, const Vec6& wTe0,
                          const InferOptions& o = {});

/// Joints whose end-effector pose is wTe (damped least squares from q0).
InferResult jointsFromPose(const Model& m, const Vec6& wTe, const Eigen::VectorXd& q0, const InferOptions& o = {});

/// Joints that best explain the detections (minimises the robust pixel error over q from q0).
InferResult jointsFromImage(const Model& m, const std::vector<Observation>& obs, const Eigen::VectorXd& q0,
                            const InferOptions& o = {});

/// Scratch of the inference solvers, sized on first use and reused: a servo loop that keeps
/// one (and its InferResult) infers without allocating.
struct InferWorkspace {
  Workspace model;
  Eigen::MatrixXd H, A;
  Eigen::VectorXd g, step, x, xn, last;
  Eigen::Matrix<double, 2, Eigen::Dynamic> J;
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
  bool last_valid = false;  ///< `model` holds forward(last)
};

/// jointsFromImage in preallocated scratch; out.q is reused.
void jointsFromImage(const Model& m, const std::vector<Observation>& obs, const Eigen::VectorXd& q0,
                     InferWorkspace& ws, InferResult& out, const InferOptions& o = {});

}  // namespace dvs
