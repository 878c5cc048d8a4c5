// The product-of-exponentials fit (init.hpp, 2.): joint axes from the rotations of a
// factorisation (linear, then Gauss-Newton), then the points on the axes and the focal length
// from the translations (one linear solve).
#include "dvs/init.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "dvs/lsq.hpp"
#include "dvs/init_detail.hpp"

namespace dvs::init {
using detail::fail;
namespace {

Mat3 expSO3(const Vec3& w) { return rotationFromVector(w); }

// Rotation of the PoE model at joints q: prod_i exp(omega_i (q_i - q_ref_i)) R_ref.
Mat3 poeRotation(const Eigen::Matrix3Xd& omega, const Eigen::VectorXd& dq, const Mat3& R_ref) {
  Mat3 P = Mat3::Identity();
  for (int i = 0; i < dq.size(); ++i) P = P * expSO3(omega.col(i) * dq[i]);
  return P * R_ref;
}

// Gauss-Newton on the rotation-only PoE with numeric derivatives (small problem).
class PoeRotationProblem : public LsqProblem {
 public:
  PoeRotationProblem(const std::vector<Eigen::VectorXd>& dq, const std::vector<Mat3>& R, int n)
      : dq_(dq), R_(R), n_(n) {}
  int numParams() const override { return 3 * n_ + 3; }
  void unpack(const Eigen::VectorXd& x, Eigen::Matrix3Xd& om, Mat3& Rref) const {
    om.resize(3, n_);
    for (int i = 0; i < n_; ++i) om.col(i) = x.segment<3>(3 * i).normalized();
    Rref = expSO3(x.segment<3>(3 * n_)) * base_;
  }
  Eigen::Matrix<double, 9, 1> residual(const Eigen::VectorXd& x, int k) const {
    Eigen::Matrix3Xd om;
    Mat3 Rref;
    unpack(x, om, Rref);
    const Mat3 E = poeRotation(om, dq_[k], Rref) - R_[k];
    return Eigen::Map<const Eigen::Matrix<double, 9, 1>>(E.data());
  }
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    const int P = numParams();
    std::vector<int> idx(P);
    std::iota(idx.begin(), idx.end(), 0);
    Eigen::Matrix<double, 9, Eigen::Dynamic> J(9, P);
    for (std::size_t k = 0; k < dq_.size(); ++k) {
      const Eigen::Matrix<double, 9, 1> r = residual(x, static_cast<int>(k));
      // central differences: a small problem, used once per start
      Eigen::VectorXd xp = x;
      for (int a = 0; a < P; ++a) {
        const double h = 1e-6;
        xp[a] = x[a] + h;
        const auto rp = residual(xp, static_cast<int>(k));
        xp[a] = x[a] - h;
        const auto rm = residual(xp, static_cast<int>(k));
        xp[a] = x[a];
        J.col(a) = (rp - rm) / (2 * h);
      }
      acc.add(r.data(), 9, J.data(), idx.data(), P, 1.0, false);
    }
  }
  Mat3 base_ = Mat3::Identity();

 private:
  const std::vector<Eigen::VectorXd>& dq_;
  const std::vector<Mat3>& R_;
  int n_;
};

}  // namespace

bool fitPoe(const Dataset& d, const Factorization& f, double cx, double cy, PoeFit& out, std::string* why,
            double fixed_focal) {
  const int n = d.dof;
  const int K = static_cast<int>(f.samples.size());
  if (K < n + 2) return fail(why, "too few samples placed for the kinematics");
  // reference sample: closest to the median joints
  Eigen::VectorXd med(n);
  for (int i = 0; i < n; ++i) {
    std::vector<double> v;
    for (int k : f.samples) v.push_back(d.samples[k].q[i]);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    med[i] = v[v.size() / 2];
  }
  int r = 0;
  double best = HUGE_VAL;
  for (int a = 0; a < K; ++a) {
    const double dist = (d.samples[f.samples[a]].q - med).norm();
    if (dist < best) {
      best = dist;
      r = a;
    }
  }
  out.q_ref = d.samples[f.samples[r]].q;
  std::vector<Eigen::VectorXd> dq(K);
  for (int a = 0; a < K; ++a) dq[a] = d.samples[f.samples[a]].q - out.q_ref;
  out.moving.assign(n, 0);
  std::vector<int> mov;
  for (int i = 0; i < n; ++i) {
    double ss = 0;
    for (int a = 0; a < K; ++a) ss += dq[a][i] * dq[a][i];
    if (std::sqrt(ss / K) > 1e-3) {
      out.moving[i] = 1;
      mov.push_back(i);
    }
  }
  // linear initial axes: log(R_k R_ref^T) ~ Omega dq_k
  const Mat3& Rr = f.R[r];
  Eigen::MatrixXd Dq(mov.size(), K), Wl(3, K);
  for (int a = 0; a < K; ++a) {
    for (std::size_t c = 0; c < mov.size(); ++c) Dq(c, a) = dq[a][mov[c]];
    Wl.col(a) = vectorFromRotation(f.R[a] * Rr.transpose());
  }
  const Eigen::MatrixXd Om = Wl * Dq.transpose() * (Dq * Dq.transpose()).inverse();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3 * n + 3);
  for (int i = 0; i < n; ++i) x.segment<3>(3 * i) = Vec3(0, 0, 1);
  for (std::size_t c = 0; c < mov.size(); ++c) {
    Vec3 w = Om.col(c);
    if (w.norm() < 1e-9) w = Vec3(0, 0, 1);
    x.segment<3>(3 * mov[c]) = w.normalized();
  }
  // a joint that never moves: its axis is arbitrary; any unit vector predicts the same
  PoeRotationProblem prob(dq, f.R, n);
  prob.base_ = Rr;
  MinimizeOptions mo;
  mo.max_iterations = 40;
  mo.ftol_rel = 1e-12;
  minimizeLm(prob, x, mo);
  prob.unpack(x, out.omega, out.R_ref);
  // translations: sum_i (P_{i-1} - P_i) p_i + P_n t_ref - e3 f / s_k = [(b_k - c)/s_k; 0]
  const int U = 3 * n + 3 + 1;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * K + n, U);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(3 * K + n);
  const Vec2 c(cx, cy);
  for (int a = 0; a < K; ++a) {
    Mat3 P = Mat3::Identity();
    for (int i = 0; i < n; ++i) {
      const Mat3 Pn = P * expSO3(out.omega.col(i) * dq[a][i]);
      A.block<3, 3>(3 * a, 3 * i) = P - Pn;
      P = Pn;
    }
    A.block<3, 3>(3 * a, 3 * n) = P;
    A(3 * a + 2, 3 * n + 3) = -1.0 / f.s[a];
    y.segment<2>(3 * a) = (f.b[a] - c) / f.s[a];
    if (fixed_focal > 0) {
      y[3 * a + 2] = fixed_focal / f.s[a];
      A(3 * a + 2, 3 * n + 3) = 0;
    }
  }
  // pin each axis point along its axis (the point on a line is free along it)
  const double reg = 1e-3 * std::sqrt(static_cast<double>(K));
  for (int i = 0; i < n; ++i) A.block<1, 3>(3 * K + i, 3 * i) = reg * out.omega.col(i).transpose();
  // joints that never move have no data: also pin their points to the origin softly
  const Eigen::VectorXd sol = A.colPivHouseholderQr().solve(y);
  out.point.resize(3, n);
  for (int i = 0; i < n; ++i) out.point.col(i) = sol.segment<3>(3 * i);
  out.t_ref = sol.segment<3>(3 * n);
  out.focal = fixed_focal > 0 ? fixed_focal : sol[3 * n + 3];
  const Eigen::VectorXd res = (A * sol - y).head(3 * K);
  // spread of the observed positions, for a relative misfit
  Eigen::Matrix3Xd T(3, K);
  for (int a = 0; a < K; ++a) T.col(a) << (f.b[a] - c) / f.s[a], out.focal / f.s[a];
  const double spread = std::sqrt((T.colwise() - T.rowwise().mean()).squaredNorm() / K);
  out.residual = std::sqrt(res.squaredNorm() / K) / std::max(spread, 1e-12);
  if (!(out.focal > 0) || !std::isfinite(out.focal)) return fail(why, "focal length from the kinematics is not positive");
  return true;
}

}  // namespace dvs::init
