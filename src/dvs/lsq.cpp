#include "dvs/lsq.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <nlopt.hpp>

namespace dvs {

Accumulator::Accumulator(int n, double delta, bool want)
    : gradient(Eigen::VectorXd::Zero(n)), huber_delta(delta), want_normal(want) {
  if (want) normal = Eigen::MatrixXd::Zero(n, n);
}

void Accumulator::reset() {
  cost = 0;
  gradient.setZero();
  if (want_normal) normal.setZero();
}

void Accumulator::add(const double* r, int d, const double* J, const int* idx, int k, double weight, bool robust) {
  double s = 0;
  for (int i = 0; i < d; ++i) s += r[i] * r[i];
  double w = 1.0;  // rho'(s)
  const double d2 = huber_delta * huber_delta;
  if (robust && s > d2) {
    const double e = std::sqrt(s);
    cost += weight * (2.0 * huber_delta * e - d2);
    w = huber_delta / e;
  } else {
    cost += weight * s;
  }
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
  for (int b = 0; b < k; ++b) {
    const int ib = idx[b];
    if (ib < 0) continue;
    double* col = normal.data() + static_cast<std::ptrdiff_t>(ib) * normal.rows();
    const double* Jb = J + b * d;
    if (d == 2) {
      const double b0 = w * Jb[0], b1 = w * Jb[1];
      for (int a = 0; a < k; ++a)
        if (idx[a] >= ib) col[idx[a]] += J[2 * a] * b0 + J[2 * a + 1] * b1;
    } else {
      for (int a = 0; a < k; ++a) {
        if (idx[a] < ib) continue;  // the upper triangle, or a fixed parameter (idx < 0)
        const double* Ja = J + a * d;
        double h = 0;
        for (int i = 0; i < d; ++i) h += Ja[i] * Jb[i];
        col[idx[a]] += w * h;
      }
    }
  }
}

void Accumulator::finish() {
  if (want_normal) normal.triangularView<Eigen::StrictlyUpper>() = normal.transpose();
}

double evaluateCost(const LsqProblem& p, const Eigen::VectorXd& x, double delta) {
  Accumulator acc(p.numParams(), delta, false);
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
  Accumulator full(n, o.huber_delta, true);
  p.evaluate(x, full);  // its diagonal only
  res.cost_before = full.cost;
  if (n == 0) {
    res.cost_after = full.cost;
    return res;
  }
  // Jacobi scaling: y = x / scale with scale_i = 1/sqrt(H_ii) makes the problem's curvature
  // about 1 in every variable.
  Eigen::VectorXd scale(n);
  const double hmax = full.normal.diagonal().maxCoeff();
  for (int i = 0; i < n; ++i) {
    const double h = full.normal(i, i);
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

// Solves A x = b for symmetric positive definite A, of which only the lower triangle is read
// (Accumulator fills no more); with s0 >= 0 the entries from s0 on form independent blocks of
// bs (A's off-diagonal blocks between them are zero): Schur complement.
Eigen::VectorXd solveNormal(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, int s0, int bs) {
  const int n = static_cast<int>(b.size());
  if (s0 < 0 || s0 >= n || bs < 1 || (n - s0) % bs != 0) return A.ldlt().solve(b);
  const int nb = (n - s0) / bs;
  Eigen::MatrixXd S = A.topLeftCorner(s0, s0);
  Eigen::VectorXd r = b.head(s0);
  std::vector<Eigen::MatrixXd> Y(nb);  // A_kk^-1 A_kc
  std::vector<Eigen::VectorXd> yb(nb); // A_kk^-1 b_k
  for (int k = 0; k < nb; ++k) {
    const int o = s0 + k * bs;
    const Eigen::LDLT<Eigen::MatrixXd> l(A.block(o, o, bs, bs));
    Y[k] = l.solve(A.block(o, 0, bs, s0));
    yb[k] = l.solve(b.segment(o, bs));
    S.noalias() -= A.block(o, 0, bs, s0).transpose() * Y[k];
    r.noalias() -= A.block(o, 0, bs, s0).transpose() * yb[k];
  }
  Eigen::VectorXd x(n);
  x.head(s0) = S.ldlt().solve(r);
  for (int k = 0; k < nb; ++k) x.segment(s0 + k * bs, bs) = yb[k] - Y[k] * x.head(s0);
  return x;
}

}  // namespace

MinimizeResult minimizeLm(const LsqProblem& p, Eigen::VectorXd& x, const MinimizeOptions& o) {
  const int n = p.numParams();
  MinimizeResult res;
  Accumulator acc(n, o.huber_delta, true);
  p.evaluate(x, acc);  // the lower triangle is all solveNormal reads
  res.cost_before = acc.cost;
  double cost = acc.cost;
  double lambda = 1e-4;
  Eigen::VectorXd xn(n);
  Eigen::MatrixXd A(n, n);
  int it = 0;
  bool converged = false;
  res.status = "lm: iteration budget spent";
  for (; it < o.max_iterations && n > 0; ++it) {
    const Eigen::VectorXd g = acc.gradient;  // = 2 J^T W r
    const Eigen::VectorXd d = acc.normal.diagonal();
    bool improved = false;
    for (int tries = 0; tries < 12; ++tries) {
      A = acc.normal;
      for (int i = 0; i < n; ++i) A(i, i) += lambda * (d[i] + 1e-9 * (1.0 + d.maxCoeff()));
      const Eigen::VectorXd step = -0.5 * solveNormal(A, g, o.schur_start, o.schur_block);
      if (!step.allFinite()) {
        lambda *= 10;
        continue;
      }
      xn = x + step;
      const double c = evaluateCost(p, xn, o.huber_delta);
      if (std::isfinite(c) && c < cost) {
        const double rel = (cost - c) / std::max(cost, 1e-300);
        x = xn;
        cost = c;
        lambda = std::max(lambda * 0.3, 1e-9);
        improved = true;
        converged = rel < o.ftol_rel || step.norm() < o.xtol_rel * (1e-12 + x.norm());
        break;
      }
      lambda *= 10;
    }
    if (o.progress) o.progress(it, cost);
    if (!improved || converged) {
      ++it;  // this iteration counts
      res.status = improved ? "lm: converged" : "lm: no decrease";
      break;
    }
    acc.reset();
    p.evaluate(x, acc);
  }
  res.cost_after = cost;
  res.iterations = it;
  return res;
}

}  // namespace dvs
