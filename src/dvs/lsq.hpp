// Robust nonlinear least squares used by the learning stages and inference.
//
// A problem evaluates, at a parameter vector x, residual blocks r_k (each a few rows) with
// their Jacobians w.r.t. a few entries of x, and hands them to an Accumulator. The cost is
//   C(x) = sum_k rho(|r_k|^2),  rho = Huber with threshold delta (rho(s) = s for s <= delta^2,
//          2 delta sqrt(s) - delta^2 beyond),
// so a block is one observation (its Euclidean pixel error is what the Huber loss sees).
// Two minimisers share the problem: NLopt's L-BFGS on the analytic gradient (with Jacobi
// scaling of the variables) and a Levenberg-Marquardt polish on the IRLS normal equations.
// That polish and the allocation-free inference solvers (infer.cpp) run the one
// Levenberg-Marquardt loop below, `levenbergMarquardt`, with the one robust weight `huber`.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace dvs {

/// The Huber loss of a residual block whose squared norm is s: adds rho(s) to cost and returns
/// rho'(s), the block's weight in the Gauss-Newton equations (1 inside the threshold).
inline double huber(double s, double delta, double& cost) {
  if (s > delta * delta) {
    const double e = std::sqrt(s);
    cost += 2.0 * delta * e - delta * delta;
    return delta / e;
  }
  cost += s;
  return 1.0;
}

/// Why a Levenberg-Marquardt run stopped.
enum class LmStop {
  Converged,   ///< the last step lowered the cost by less than ftol_rel, or was shorter than xtol
  NoDecrease,  ///< no damping in max_tries made a step that lowers the cost
  Budget,      ///< max_iterations ran
};

const char* toString(LmStop s);

struct LmSettings {
  int max_iterations = 500;
  int max_tries = 12;          ///< damping increases (x10 each) per iteration before giving up
  double lambda0 = 1e-4;       ///< the first damping
  double lambda_min = 1e-9;    ///< after a good step the damping shrinks (x0.3), down to this
  double ftol_rel = 0;         ///< converged when a step lowers the cost by less than this fraction
  double xtol_abs = 0, xtol_rel = 0;  ///< converged when |step| < xtol_abs + xtol_rel |x|
};

struct LmOutcome {
  int iterations = 0;  ///< iterations run (the last one included)
  double cost = 0;     ///< cost at the final x
  LmStop stop = LmStop::Budget;
};

/// The Levenberg-Marquardt loop. `s` holds x and its linear algebra, and provides:
///   double linearize()        the normal equations at x; returns the cost at x
///   bool propose(double lam)  the step damped by lam, x + step kept as the trial; false when
///                             the step is not finite
///   double trialCost()        the cost at the trial (not finite, or +inf, to refuse it)
///   void accept()             x = the trial
///   double stepNorm(), xNorm()  |step| of the accepted trial, and |x|
/// on_iteration(iteration, cost) is called after every iteration. Allocates nothing itself.
template <class Steps, class OnIteration>
LmOutcome levenbergMarquardt(Steps& s, const LmSettings& o, OnIteration&& on_iteration) {
  LmOutcome out;
  double cost = s.linearize();
  double lambda = o.lambda0;
  int it = 0;
  for (; it < o.max_iterations; ++it) {
    bool improved = false, converged = false;
    for (int t = 0; t < o.max_tries; ++t) {
      if (!s.propose(lambda)) {
        lambda *= 10;
        continue;
      }
      const double c = s.trialCost();
      if (std::isfinite(c) && c < cost) {
        const double rel = (cost - c) / std::max(cost, 1e-300);
        s.accept();
        cost = c;
        lambda = std::max(lambda * 0.3, o.lambda_min);
        improved = true;
        converged = rel < o.ftol_rel || s.stepNorm() < o.xtol_abs + o.xtol_rel * s.xNorm();
        break;
      }
      lambda *= 10;
    }
    on_iteration(it, cost);
    if (!improved || converged) {
      ++it;  // this iteration counts
      out.stop = improved ? LmStop::Converged : LmStop::NoDecrease;
      break;
    }
    s.linearize();  // the cost there is the accepted trial's
  }
  out.iterations = it;
  out.cost = cost;
  return out;
}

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
  /// A parameter appears at most once in idx (std::logic_error otherwise).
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
  /// false: the cost alone (evaluateCost, a trial step's): add() reads neither J nor idx, and
  /// a problem may skip computing them (add with k = 0).
  bool want_gradient = true;
  int block_start = -1, block_size = 6;
  /// When set, add() first hands it each block as given (r, d, J, idx, k, robust), before any
  /// weight: how a caller sees a problem's residual rows one by one (the learner's forecast of
  /// its held-out error). Empty: nothing is called.
  std::function<void(const double* r, int d, const double* J, const int* idx, int k, bool robust)> on_block;

 private:
  // add()'s scratch: its free columns in parameter order, their parameters, the last place
  // of each place's run of consecutive parameters, and their Jacobian entries by residual row
  std::vector<int> order_, rows_;
  std::vector<std::size_t> run_end_;
  std::vector<double> packed_;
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
