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

// Gauss-Newton on the rotation-only PoE, R_k = prod_i exp(omega_i (q_k,i - q_ref,i)) R_ref, with
// numeric derivatives (small problem).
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
  // Central differences: a perturbation of x moves one axis or the reference rotation, so each
  // sample's product keeps its factors before that axis, and every product is formed left to
  // right as for the residual itself.
  void evaluate(const Eigen::VectorXd& x, Accumulator& acc) const override {
    const int P = numParams();
    std::vector<int> idx(P);
    std::iota(idx.begin(), idx.end(), 0);
    Eigen::Matrix3Xd om;
    Mat3 Rref;
    unpack(x, om, Rref);
    constexpr double h = 1e-6;
    const int Pj = acc.want_gradient ? P : 0;  // the perturbations (none for the cost alone)
    // per parameter a: the axis (a < 3n) or the reference rotation at x + h e_a and x - h e_a
    std::vector<Vec3> om_p(Pj), om_m(Pj);
    std::vector<Mat3> R_p(Pj), R_m(Pj);
    Eigen::VectorXd xp = x;
    for (int a = 0; a < Pj; ++a) {
      xp[a] = x[a] + h;
      if (a < 3 * n_) om_p[a] = xp.segment<3>(a / 3 * 3).normalized();
      else R_p[a] = expSO3(xp.segment<3>(3 * n_)) * base_;
      xp[a] = x[a] - h;
      if (a < 3 * n_) om_m[a] = xp.segment<3>(a / 3 * 3).normalized();
      else R_m[a] = expSO3(xp.segment<3>(3 * n_)) * base_;
      xp[a] = x[a];
    }
    std::vector<Mat3> E(n_), pre(n_ + 1);  // pre[i]: the product of the factors before axis i
    Eigen::Matrix<double, 9, Eigen::Dynamic> J(9, P);
    for (std::size_t k = 0; k < dq_.size(); ++k) {
      const Eigen::VectorXd& q = dq_[k];
      pre[0] = Mat3::Identity();
      for (int i = 0; i < n_; ++i) {
        E[i] = expSO3(om.col(i) * q[i]);
        pre[i + 1] = pre[i] * E[i];
      }
      // each product is evaluated before its difference with R_k
      const Mat3 PRk = pre[n_] * Rref;
      const Mat3 res = PRk - R_[k];
      if (!acc.want_gradient) {  // the cost alone
        acc.add(res.data(), 9, nullptr, nullptr, 0, 1.0, false);
        continue;
      }
      // the product with axis i's factor replaced by F
      auto withAxis = [&](int i, const Mat3& F) {
        Mat3 Pm = pre[i] * F;
        for (int l = i + 1; l < n_; ++l) Pm = Pm * E[l];
        const Mat3 PR = Pm * Rref;
        return Mat3(PR - R_[k]);
      };
      for (int a = 0; a < P; ++a) {
        Mat3 Ep, Em;
        if (a < 3 * n_) {
          const int i = a / 3;
          Ep = withAxis(i, expSO3(om_p[a] * q[i]));
          Em = withAxis(i, expSO3(om_m[a] * q[i]));
        } else {
          const Mat3 Pp = pre[n_] * R_p[a], Pm = pre[n_] * R_m[a];
          Ep = Pp - R_[k];
          Em = Pm - R_[k];
        }
        const Mat3 D = (Ep - Em) / (2 * h);
        J.col(a) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(D.data());
      }
      acc.add(res.data(), 9, J.data(), idx.data(), P, 1.0, false);
    }
  }
  Mat3 base_ = Mat3::Identity();

 private:
  const std::vector<Eigen::VectorXd>& dq_;
  const std::vector<Mat3>& R_;
  int n_;
};

}  // namespace

namespace {

// dq_k = q_k - q_ref over the factorisation's samples
std::vector<Eigen::VectorXd> jointOffsets(const Dataset& d, const Factorization& f, const Eigen::VectorXd& q_ref) {
  std::vector<Eigen::VectorXd> dq(f.samples.size());
  for (std::size_t a = 0; a < dq.size(); ++a) dq[a] = d.samples[f.samples[a]].q - q_ref;
  return dq;
}

}  // namespace

bool fitPoeRotations(const Dataset& d, const Factorization& f, PoeFit& out, std::string* why) {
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
  const std::vector<Eigen::VectorXd> dq = jointOffsets(d, f, out.q_ref);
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
  return true;
}

bool fitPoeTranslations(const Dataset& d, const Factorization& f, double cx, double cy, PoeFit& out,
                        std::string* why, double fixed_focal) {
  const int n = d.dof;
  const int K = static_cast<int>(f.samples.size());
  if (out.omega.cols() != n || out.q_ref.size() != n) return fail(why, "the joint axes are not fitted yet");
  const std::vector<Eigen::VectorXd> dq = jointOffsets(d, f, out.q_ref);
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

bool fitPoe(const Dataset& d, const Factorization& f, double cx, double cy, PoeFit& out, std::string* why,
            double fixed_focal) {
  return fitPoeRotations(d, f, out, why) && fitPoeTranslations(d, f, cx, cy, out, why, fixed_focal);
}

}  // namespace dvs::init
