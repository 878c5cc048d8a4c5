#include "dvs/lsq.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <climits>
#include <cmath>
#include <stdexcept>
#include <nlopt.hpp>

namespace dvs {

Accumulator::Accumulator(int n, double delta, bool want, int bstart, int bsize)
    : gradient(Eigen::VectorXd::Zero(n)), huber_delta(delta), want_normal(want) {
  if (want && bstart >= 0 && bstart < n && bsize >= 1 && (n - bstart) % bsize == 0) {
    block_start = bstart;
    block_size = bsize;
    normal = Eigen::MatrixXd::Zero(n, bstart);
    blocks = Eigen::MatrixXd::Zero(bsize, n - bstart);
  } else if (want) {
    normal = Eigen::MatrixXd::Zero(n, n);
  }
}

void Accumulator::reset() {
  cost = 0;
  gradient.setZero();
  if (want_normal) {
    normal.setZero();
    blocks.setZero();
  }
}

double Accumulator::diagonal(int i) const {
  if (blocked() && i >= block_start) return blocks((i - block_start) % block_size, i - block_start);
  return normal(i, i);
}

void Accumulator::add(const double* r, int d, const double* J, const int* idx, int k, double weight, bool robust) {
  if (on_block) on_block(r, d, J, idx, k, robust);
  double s = 0;
  for (int i = 0; i < d; ++i) s += r[i] * r[i];
  double c = s, w = 1.0;  // rho(s), rho'(s)
  if (robust) {
    c = 0;
    w = huber(s, huber_delta, c);
  }
  cost += weight * c;
  if (!want_gradient) return;
  w *= weight;
  for (int a = 0; a < k; ++a) {
    const int ia = idx[a];
    if (ia < 0) continue;
    const double* Ja = J + a * d;
    double g = 0;
    for (int i = 0; i < d; ++i) g += Ja[i] * r[i];
    gradient[ia] += 2.0 * w * g;
  }
  if (!want_normal) return;
  // The lower triangle only (finish() mirrors it), a column of `normal` at a time: the rows of
  // one column are contiguous in memory (column-major), where a row would stride the matrix.
  // The free columns are taken in the order of their parameters, packed one residual row at a
  // time: the rows of column ib's lower triangle are then the columns from ib's place on, and a
  // run of consecutive parameters is a run of consecutive rows (a loop the compiler vectorises).
  // Every entry still gets exactly its one product, so the sums are the same to the bit.
  order_.clear();
  for (int a = 0; a < k; ++a)
    if (idx[a] >= 0) order_.push_back(a);
  std::sort(order_.begin(), order_.end(), [idx](int a, int b) { return idx[a] < idx[b]; });
  const std::size_t nk = order_.size();
  rows_.resize(nk);
  run_end_.resize(nk);
  packed_.resize(static_cast<std::size_t>(d) * nk);
  for (std::size_t p = 0; p < nk; ++p) {
    rows_[p] = idx[order_[p]];
    for (int i = 0; i < d; ++i) packed_[i * nk + p] = J[order_[p] * d + i];
  }
  for (std::size_t p = nk; p-- > 0;) {
    if (p + 1 < nk && rows_[p + 1] == rows_[p])
      throw std::logic_error("Accumulator: one parameter named twice in a residual's columns");
    run_end_[p] = p + 1 < nk && rows_[p + 1] == rows_[p] + 1 ? run_end_[p + 1] : p;
  }
  const std::ptrdiff_t nrows = normal.rows();
  const double* __restrict j0 = packed_.data();
  const double* __restrict j1 = d > 1 ? packed_.data() + nk : nullptr;
  for (std::size_t pb = 0; pb < nk; ++pb) {
    const int ib = rows_[pb];
    double* col;                  // row ia of column ib is col[ia - shift]
    int shift = 0, hi = INT_MAX;  // rows from ib (the lower triangle) up to hi are stored
    if (!blocked() || ib < block_start) {
      col = normal.data() + static_cast<std::ptrdiff_t>(ib) * nrows;
    } else {
      // a diagonal block: its column (ib - block_start) holds rows shift..shift+size-1
      shift = block_start + (ib - block_start) / block_size * block_size;
      col = blocks.data() + static_cast<std::ptrdiff_t>(ib - block_start) * block_size;
      hi = shift + block_size;
    }
    if (rows_[nk - 1] >= hi) throw std::logic_error("Accumulator: a residual couples two parameter blocks");
    for (std::size_t p = pb; p < nk; p = run_end_[p] + 1) {
      const std::size_t e = run_end_[p];
      double* __restrict out = col + (rows_[p] - shift) - static_cast<std::ptrdiff_t>(p);  // out[t], t in p..e
      if (d == 2) {
        const double b0 = j0[pb], b1 = j1[pb];
        for (std::size_t t = p; t <= e; ++t) out[t] += w * (j0[t] * b0 + j1[t] * b1);
      } else {
        for (std::size_t t = p; t <= e; ++t) {
          double h = 0;
          for (int i = 0; i < d; ++i) h += packed_[i * nk + t] * packed_[i * nk + pb];
          out[t] += w * h;
        }
      }
    }
  }
}

void Accumulator::finish() {
  if (!want_normal) return;
  if (!blocked()) {
    normal.triangularView<Eigen::StrictlyUpper>() = normal.transpose();
    return;
  }
  auto top = normal.topRows(block_start);
  top.triangularView<Eigen::StrictlyUpper>() = top.transpose();
  for (int c = 0; c < blocks.cols(); c += block_size) {
    auto D = blocks.middleCols(c, block_size);
    D.triangularView<Eigen::StrictlyUpper>() = D.transpose();
  }
}

double evaluateCost(const LsqProblem& p, const Eigen::VectorXd& x, double delta) {
  Accumulator acc(p.numParams(), delta, false);
  acc.want_gradient = false;
  p.evaluate(x, acc);
  return acc.cost;
}

namespace {

struct LbfgsContext {
  const LsqProblem* p;
  const Eigen::VectorXd* scale;
  Accumulator* acc;
  Eigen::VectorXd* x;
  const MinimizeOptions* o;
  int evals = 0;
  double best = 0;
};

double lbfgsObjective(unsigned n, const double* y, double* grad, void* data) {
  auto* c = static_cast<LbfgsContext*>(data);
  Eigen::Map<const Eigen::VectorXd> Y(y, n);
  *c->x = Y.cwiseProduct(*c->scale);
  c->acc->reset();
  c->p->evaluate(*c->x, *c->acc);
  if (grad) {
    Eigen::Map<Eigen::VectorXd> G(grad, n);
    G = c->acc->gradient.cwiseProduct(*c->scale);
  }
  ++c->evals;
  if (c->o->progress && c->evals % 25 == 0) c->o->progress(c->evals, c->acc->cost);
  const double f = c->acc->cost;
  return std::isfinite(f) ? f : HUGE_VAL;
}

}  // namespace

MinimizeResult minimizeLbfgs(const LsqProblem& p, Eigen::VectorXd& x, const MinimizeOptions& o) {
  const int n = p.numParams();
  MinimizeResult res;
  Accumulator full(n, o.huber_delta, true, o.schur_start, o.schur_block);
  p.evaluate(x, full);  // its diagonal only
  res.cost_before = full.cost;
  if (n == 0) {
    res.cost_after = full.cost;
    return res;
  }
  // Jacobi scaling: y = x / scale with scale_i = 1/sqrt(H_ii) makes the problem's curvature
  // about 1 in every variable.
  Eigen::VectorXd scale(n);
  Eigen::VectorXd hd(n);
  for (int i = 0; i < n; ++i) hd[i] = full.diagonal(i);
  const double hmax = hd.maxCoeff();
  for (int i = 0; i < n; ++i) {
    const double h = hd[i];
    scale[i] = 1.0 / std::sqrt(std::max(h, 1e-12 * std::max(hmax, 1e-300)) + 1e-300);
  }
  Accumulator acc(n, o.huber_delta, false);
  Eigen::VectorXd xw = x;
  LbfgsContext ctx{&p, &scale, &acc, &xw, &o};
  nlopt::opt opt(nlopt::LD_LBFGS, static_cast<unsigned>(n));
  opt.set_min_objective(lbfgsObjective, &ctx);
  opt.set_ftol_rel(o.ftol_rel);
  opt.set_xtol_rel(o.xtol_rel);
  opt.set_maxeval(o.max_iterations);
  opt.set_vector_storage(std::min(n, 20));
  std::vector<double> y(n);
  for (int i = 0; i < n; ++i) y[i] = x[i] / scale[i];
  double f = res.cost_before;
  try {
    const nlopt::result r = opt.optimize(y, f);
    res.status = "nlopt " + std::to_string(static_cast<int>(r));
  } catch (const nlopt::roundoff_limited&) {
    res.status = "roundoff-limited";
    f = opt.last_optimum_value();
  } catch (const std::exception& e) {
    res.status = std::string("stopped: ") + e.what();
    f = opt.last_optimum_value();
  }
  Eigen::VectorXd xn(n);
  for (int i = 0; i < n; ++i) xn[i] = y[i] * scale[i];
  const double fn = evaluateCost(p, xn, o.huber_delta);
  if (std::isfinite(fn) && fn <= res.cost_before) {
    x = xn;
    res.cost_after = fn;
  } else {
    res.cost_after = res.cost_before;
  }
  res.iterations = ctx.evals;
  return res;
}

namespace {

// Solves (N + diag(damp)) x = b, N the Gauss-Newton matrix of `acc` (its lower triangle is all
// that is read). When acc is blocked, by the Schur complement onto the parameters before the
// blocks: O(blocks) instead of O(params^3).
Eigen::VectorXd solveDamped(const Accumulator& acc, const Eigen::VectorXd& damp, const Eigen::VectorXd& b) {
  const int n = static_cast<int>(b.size());
  if (!acc.blocked()) {
    Eigen::MatrixXd A = acc.normal;
    A.diagonal() += damp;
    return A.ldlt().solve(b);
  }
  const int s0 = acc.block_start, bs = acc.block_size, nb = (n - s0) / bs;
  Eigen::MatrixXd S = acc.normal.topRows(s0);
  S.diagonal() += damp.head(s0);
  Eigen::VectorXd r = b.head(s0);
  std::vector<Eigen::MatrixXd> Y(nb);  // D_k^-1 C_k
  std::vector<Eigen::VectorXd> yb(nb); // D_k^-1 b_k
  Eigen::MatrixXd D(bs, bs);
  for (int k = 0; k < nb; ++k) {
    const int o = s0 + k * bs;
    D = acc.blocks.middleCols(k * bs, bs);
    D.diagonal() += damp.segment(o, bs);
    const Eigen::LDLT<Eigen::MatrixXd> l(D);
    const auto C = acc.normal.middleRows(o, bs);  // the block's rows of the first s0 columns
    Y[k] = l.solve(C);
    yb[k] = l.solve(b.segment(o, bs));
    S.noalias() -= C.transpose() * Y[k];
    r.noalias() -= C.transpose() * yb[k];
  }
  Eigen::VectorXd x(n);
  x.head(s0) = S.ldlt().solve(r);
  for (int k = 0; k < nb; ++k) x.segment(s0 + k * bs, bs) = yb[k] - Y[k] * x.head(s0);
  return x;
}


// minimizeLm's side of the loop: the Gauss-Newton matrix of an LsqProblem in an Accumulator
// (by blocks when the options say so), damped by its diagonal.
struct ProblemSteps {
  ProblemSteps(const LsqProblem& problem, Eigen::VectorXd& x0, const MinimizeOptions& o)
      : p(problem), x(x0), delta(o.huber_delta), acc(problem.numParams(), o.huber_delta, true, o.schur_start, o.schur_block),
        diag(problem.numParams()) {}
  double linearize() {
    acc.reset();
    p.evaluate(x, acc);  // the lower triangle is all solveDamped reads
    for (int i = 0; i < diag.size(); ++i) diag[i] = acc.diagonal(i);
    dmax = diag.size() ? diag.maxCoeff() : 0.0;
    if (linearizations++ == 0) cost_before = acc.cost;
    return acc.cost;
  }
  bool propose(double lambda) {
    const Eigen::VectorXd damp = lambda * (diag.array() + 1e-9 * (1.0 + dmax)).matrix();
    step = -0.5 * solveDamped(acc, damp, acc.gradient);  // the gradient is 2 J^T W r
    if (!step.allFinite()) return false;
    trial = x + step;
    return true;
  }
  double trialCost() const { return evaluateCost(p, trial, delta); }
  void accept() { x = trial; }
  double stepNorm() const { return step.norm(); }
  double xNorm() const { return x.norm(); }

  const LsqProblem& p;
  Eigen::VectorXd& x;
  double delta;
  Accumulator acc;
  Eigen::VectorXd diag, step, trial;
  double dmax = 0;
  int linearizations = 0;
  double cost_before = 0;  ///< at the first linearization
};

}  // namespace

const char* toString(LmStop s) {
  switch (s) {
    case LmStop::Converged: return "lm: converged";
    case LmStop::NoDecrease: return "lm: no decrease";
    case LmStop::Budget: return "lm: iteration budget spent";
  }
  return "lm: ?";
}

MinimizeResult minimizeLm(const LsqProblem& p, Eigen::VectorXd& x, const MinimizeOptions& o) {
  MinimizeResult res;
  ProblemSteps steps(p, x, o);
  if (p.numParams() == 0) {
    res.cost_before = res.cost_after = steps.linearize();
    res.status = toString(LmStop::Budget);
    return res;
  }
  LmSettings s;
  s.max_iterations = o.max_iterations;
  s.ftol_rel = o.ftol_rel;
  s.xtol_rel = o.xtol_rel;
  s.xtol_abs = o.xtol_rel * 1e-12;
  const LmOutcome out = levenbergMarquardt(steps, s, [&](int it, double cost) {
    if (o.progress) o.progress(it, cost);
  });
  res.cost_before = steps.cost_before;
  res.cost_after = out.cost;
  res.iterations = out.iterations;
  res.status = toString(out.stop);
  return res;
}

}  // namespace dvs
