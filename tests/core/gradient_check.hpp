// The gradient a least-squares problem (src/dvs/lsq.hpp) accumulates, checked against central
// differences of its cost (jacobian_checker.hpp). The Huber threshold is set far above every
// residual, so the cost is the plain sum of squares and smooth.
#pragma once

#include <cmath>
#include <string>

#include "dvs/lsq.hpp"
#include "jacobian_checker.hpp"

namespace dvs::test {

/// gtest predicate: the cost of p as a function R^n -> R^1 has the accumulated gradient at x.
inline ::testing::AssertionResult costGradientMatches(const std::string& what, const LsqProblem& p,
                                                      const Eigen::VectorXd& x) {
  const double delta = 1e9;
  Accumulator acc(p.numParams(), delta, false);
  p.evaluate(x, acc);
  auto f = [&](const Eigen::VectorXd& y, Eigen::VectorXd& c) {
    c.resize(1);
    c[0] = evaluateCost(p, y, delta);
    return std::isfinite(c[0]);
  };
  return jacobianMatches(what, f, x, Eigen::MatrixXd(acc.gradient.transpose()));
}

}  // namespace dvs::test
