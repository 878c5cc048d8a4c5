// Robust nonlinear least squares used by the learning stages and inference.
//
// A problem evaluates, at a parameter vector x, residual blocks r_k (each a few rows) with
// their Jacobians w.r.t. a few entries of x, and hands them to an Accumulator. The cost is
//   C(x) = sum_k rho(|r_k|^2),  rho = Huber with threshold delta (rho(s) = s for s <= delta^2,
//          2 delta sqrt(s) - delta^2 beyond),
// so a block is one observation (its Euclidean pixel error is what the Huber loss sees).
// Two minimisers share the problem: NLopt's L-BFGS on the analytic gradient (with Jacobi
// scaling of the variables) and a Levenberg-Marquardt polish on the IRLS normal equations.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace dvs {

/// Collects robust cost, gradient and (optionally) the Gauss-Newton matrix.
///
/// The matrix is kept as its lower triangle. With block_start >= 0 (and the parameters from
/// block_start on in whole blocks of block_size that no residual couples, as stage A's poses),
/// only what is not zero is stored: `normal` holds the first block_start columns (n rows) and
/// `blocks` the diagonal blocks side by side (block_size x (n - block_start)); a residual that
/// couples two blocks throws std::logic_error.
class Accumulator {
 public:
  Accumulator(int num_params, double huber_delta, bool want_normal, int block_start = -1, int block_size = 6);
  void reset();
  /// Adds a block: residual r (d rows) and its Jacobian J (d x k) w.r.t. x[idx[0..k-1]];
  /// entries with idx < 0 are skipped (fixed parameters). weight multiplies the block's cost.
  void add(const double* r, int d, const double* J_colmajor, const int* idx, int k, double weight = 1.0,
           bool robust = true);
  /// Mirrors the lower triangle of `normal` (and of each diagonal block) into the upper one:
  /// call once every block is added.
  void finish();
  /// Entry (i, i) of the Gauss-Newton matrix.
  double diagonal(int i) const;
  /// Whether the matrix is stored by blocks (block_start valid for num_params).
  bool blocked() const { return block_start >= 0; }
  double cost = 0;
  Eigen::VectorXd gradient;  ///< dC/dx
  Eigen::MatrixXd normal;    ///< sum w J^T J (only when want_normal): its lower triangle until finish()
  Eigen::MatrixXd blocks;    ///< when blocked(): the diagonal blocks past block_start, lower triangles
  double huber_delta;
  bool want_normal;
  int block_start = -1, block_size = 6;
};

class LsqProblem {
 public:
  virtual ~LsqProblem() = default;
  virtual int numParams() const = 0;
  /// Evaluates every residual block at x into acc (acc is reset by the caller).
  virtual void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const = 0;
};

struct MinimizeOptions {
  int max_iterations = 500;
  double huber_delta = 2.0;
  double ftol_rel = 1e-13;
  double xtol_rel = 1e-12;
  /// When >= 0, the parameters from schur_start on form independent blocks of schur_block
  /// entries (no residual couples two blocks, as stage A's per-sample poses): the Gauss-Newton
  /// matrix is stored by blocks (Accumulator), and Levenberg-Marquardt solves its damped normal
  /// equations by the Schur complement onto the parameters before them: O(blocks) in time and
  /// memory instead of O(params^3) and O(params^2).
  int schur_start = -1;
  int schur_block = 6;
  /// Called every few iterations with (iteration, cost); may be empty.
  std::function<void(int, double)> progress;
};

struct MinimizeResult {
  double cost_before = 0, cost_after = 0;
  int iterations = 0;
  std::string status;
};

/// NLopt L-BFGS (LD_LBFGS) on the analytic gradient; x is updated in place.
MinimizeResult minimizeLbfgs(const LsqProblem& p, Eigen::VectorXd& x, const MinimizeOptions& o);

/// Levenberg-Marquardt on the IRLS normal equations; x is updated in place.
MinimizeResult minimizeLm(const LsqProblem& p, Eigen::VectorXd& x, const MinimizeOptions& o);

/// Cost at x.
double evaluateCost(const LsqProblem& p, const Eigen::VectorXd& x, double huber_delta);

}  // namespace dvs
