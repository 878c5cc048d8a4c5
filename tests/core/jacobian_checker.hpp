// The project's one Jacobian checker: compares an analytic Jacobian with central finite
// differences and reports the worst entry.
//
// For f: R^n -> R^m and an analytic J (m x n), column k of the numeric Jacobian is
//   N(:, k) = (f(x + h_k e_k) - f(x - h_k e_k)) / (2 h_k),   h_k = step * max(1, |x_k|).
// Entry (i, k) passes when
//   |J_ik - N_ik| <= relative_tolerance * max(|J_ik|, |N_ik|) + noise_ik,
// where noise_ik = noise_factor * eps * max(1, |f_i(x)|) / h_k is the round-off floor of the
// central difference (eps = 2.2e-16): an entry that should be zero is compared with the noise
// that the difference itself carries, every other entry relatively. The truncation error of the
// central difference is O(h^2 f''') and, for h = 1e-6 and functions of unit-scale curvature, far
// below the relative tolerance of 1e-6.
//
// The report names the worst entry (largest ratio of error to its allowance), with the analytic
// and numeric values and its relative error, so a failure says where to look.
//
// Usage (gtest):
//   auto f = [&](const Eigen::VectorXd& x, Eigen::VectorXd& y) { ...; return ok; };
//   EXPECT_TRUE(dvs::test::jacobianMatches("d(uv)/dq", f, x0, J_analytic));
// With DVS_JACOBIAN_REPORT set in the environment, every check prints its report to stderr.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <sstream>
#include <string>

namespace dvs::test {

/// y = f(x); returns false when f is undefined at x (e.g. a point behind a camera).
using VectorFunction = std::function<bool(const Eigen::VectorXd& x, Eigen::VectorXd& y)>;

struct JacobianCheckOptions {
  double step = 1e-6;                 ///< relative finite-difference step (see h_k above)
  double relative_tolerance = 1e-6;   ///< allowed relative error of a non-negligible entry
  double noise_factor = 200;          ///< multiples of eps * |f| / h allowed as absolute error (the
                                      ///< model's pixel Jacobians measured <= 41)
};

struct JacobianCheckResult {
  bool ok = false;
  std::string error;                  ///< set when the check could not run (sizes, f undefined)
  int row = -1, col = -1;             ///< the worst entry
  double analytic = 0, numeric = 0;   ///< its values
  double relative_error = 0;          ///< |J - N| / max(|J|, |N|) at the worst entry
  double ratio = 0;                   ///< |J - N| / allowance at the worst entry (<= 1 passes)
  double max_relative_error = 0;      ///< over entries with |N| or |J| above their noise floor
  Eigen::MatrixXd numeric_jacobian;

  std::string report(const std::string& what) const {
    std::ostringstream s;
    s.precision(10);
    s << what << ": ";
    if (!error.empty()) {
      s << error;
      return s.str();
    }
    s << (ok ? "matches" : "MISMATCH") << "; worst entry (" << row << ", " << col << "): analytic " << analytic
      << ", numeric " << numeric << ", relative error " << relative_error << ", error/allowance " << ratio
      << "; worst relative error of non-negligible entries " << max_relative_error;
    return s.str();
  }
};

/// Central-difference Jacobian of f at x; false when f is undefined at a perturbed point.
inline bool numericJacobian(const VectorFunction& f, const Eigen::VectorXd& x, double step, Eigen::MatrixXd& N,
                            Eigen::VectorXd* f0 = nullptr, Eigen::VectorXd* h_out = nullptr) {
  Eigen::VectorXd y0;
  if (!f(x, y0)) return false;
  N.resize(y0.size(), x.size());
  Eigen::VectorXd h(x.size());
  Eigen::VectorXd xp = x, yp, ym;
  for (int k = 0; k < x.size(); ++k) {
    h[k] = step * std::max(1.0, std::abs(x[k]));
    xp[k] = x[k] + h[k];
    const bool okp = f(xp, yp);
    xp[k] = x[k] - h[k];
    const bool okm = f(xp, ym);
    xp[k] = x[k];
    if (!okp || !okm || yp.size() != y0.size() || ym.size() != y0.size()) return false;
    // Divide by the step actually taken (x + h may not be representable exactly).
    N.col(k) = (yp - ym) / ((x[k] + h[k]) - (x[k] - h[k]));
  }
  if (f0) *f0 = y0;
  if (h_out) *h_out = h;
  return true;
}

/// Compares the analytic Jacobian J of f at x with central differences (see file comment).
inline JacobianCheckResult checkJacobian(const VectorFunction& f, const Eigen::VectorXd& x,
                                         const Eigen::MatrixXd& J, const JacobianCheckOptions& o = {}) {
  JacobianCheckResult r;
  Eigen::VectorXd y0, h;
  if (!numericJacobian(f, x, o.step, r.numeric_jacobian, &y0, &h)) {
    r.error = "the function is undefined at x or at a perturbed point";
    return r;
  }
  const Eigen::MatrixXd& N = r.numeric_jacobian;
  if (J.rows() != N.rows() || J.cols() != N.cols()) {
    std::ostringstream s;
    s << "analytic Jacobian is " << J.rows() << " x " << J.cols() << ", expected " << N.rows() << " x " << N.cols();
    r.error = s.str();
    return r;
  }
  if (!J.allFinite()) {
    r.error = "analytic Jacobian is not finite";
    return r;
  }
  const double eps = std::numeric_limits<double>::epsilon();
  r.ok = true;
  r.ratio = -1;
  for (int k = 0; k < J.cols(); ++k) {
    for (int i = 0; i < J.rows(); ++i) {
      const double a = J(i, k), n = N(i, k);
      const double err = std::abs(a - n);
      const double mag = std::max(std::abs(a), std::abs(n));
      const double noise = o.noise_factor * eps * std::max(1.0, std::abs(y0[i])) / h[k];
      const double allowance = o.relative_tolerance * mag + noise;
      const double ratio = err / allowance;
      const double rel = mag > 0 ? err / mag : 0.0;
      if (mag > noise) r.max_relative_error = std::max(r.max_relative_error, rel);
      if (!(ratio <= 1.0)) r.ok = false;
      if (ratio > r.ratio || std::isnan(ratio)) {
        r.ratio = ratio;
        r.row = i;
        r.col = k;
        r.analytic = a;
        r.numeric = n;
        r.relative_error = rel;
      }
    }
  }
  if (J.size() == 0) r.ratio = 0;
  return r;
}

/// gtest predicate: passes when checkJacobian passes; the message is the check's report.
inline ::testing::AssertionResult jacobianMatches(const std::string& what, const VectorFunction& f,
                                                  const Eigen::VectorXd& x, const Eigen::MatrixXd& J,
                                                  const JacobianCheckOptions& o = {}) {
  const JacobianCheckResult r = checkJacobian(f, x, J, o);
  if (std::getenv("DVS_JACOBIAN_REPORT")) std::fprintf(stderr, "%s\n", r.report(what).c_str());
  if (r.ok) return ::testing::AssertionSuccess() << r.report(what);
  return ::testing::AssertionFailure() << r.report(what);
}

}  // namespace dvs::test
