#include "dvs/learn_stages.hpp"

#include "util.hpp"

namespace dvs {
namespace detail {

void PoseProblem::evaluate(const Eigen::VectorXd& x, Accumulator& acc) const {
  const Vec6 pz = x;
  const Iso3 T = poseToIso(pz);
  const Mat3 Jl = leftJacobianSO3(pz.tail<3>());
  const int idx[6] = {0, 1, 2, 3, 4, 5};
  for (std::size_t o = 0; o < obs_.size(); ++o) {
    if (!active_[off_ + o]) continue;
    const Observation& ob = obs_[o];
    const Vec3 RF = T.linear() * m_.features.col(ob.feature);
    Vec2 uv;
    Mat23 G;
    if (!projectPoint(m_.cameras[ob.camera], cTw_[ob.camera], RF + T.translation(), uv, &G)) {
      const double r[2] = {kBehindCameraPx, kBehindCameraPx};
      acc.add(r, 2, nullptr, idx, 0);
      continue;
    }
    const double r[2] = {uv.x() - ob.u, uv.y() - ob.v};
    const Mat26 J = poseJacobian(G, RF, Jl);
    acc.add(r, 2, J.data(), idx, 6);
  }
}

void StageA::evaluate(const Eigen::VectorXd& x, Accumulator& acc) const {
  std::vector<Iso3> cTw(nc_);
  std::vector<Mat3> cJl(nc_);
  std::vector<Camera> cams(nc_);
  for (int c = 0; c < nc_; ++c) {
    cams[c].fx = x[10 * c];
    cams[c].fy = x[10 * c + 1];
    cams[c].cx = x[10 * c + 2];
    cams[c].cy = x[10 * c + 3];
    const Vec6 e = c == g_.ref_camera ? Vec6(shape_.cameras[c].extrinsics) : Vec6(x.segment<6>(10 * c + 4));
    cTw[c] = poseToIso(e);
    cJl[c] = leftJacobianSO3(e.tail<3>());
  }
  double J[2 * 19];
  int idx[19];
  for (std::size_t s = 0; s < samples_.size(); ++s) {
    const int k = samples_[s];
    const Vec6 pz = x.segment<6>(offP_ + 6 * s);
    const Iso3 T = poseToIso(pz);
    const Mat3 Jl = leftJacobianSO3(pz.tail<3>());
    const auto& obs = d_.samples[k].obs;
    for (std::size_t o = 0; o < obs.size(); ++o) {
      if (!active_[off_[k] + o]) continue;
      const Observation& ob = obs[o];
      const Vec3 F = x.segment<3>(offF_ + 3 * ob.feature);
      const Vec3 RF = T.linear() * F;
      const Vec3 p = RF + T.translation();
      Vec2 uv;
      if (!acc.want_gradient) {  // the cost alone: the same pixels, no Jacobian
        addPixelCost(acc, projectPoint(cams[ob.camera], cTw[ob.camera], p, uv), uv, ob);
        continue;
      }
      Mat23 G;
      Eigen::Matrix<double, 2, 4> Di;
      Vec3 X;
      if (!projectPoint(cams[ob.camera], cTw[ob.camera], p, uv, &G, &Di, &X)) {
        const double r[2] = {kBehindCameraPx, kBehindCameraPx};
        acc.add(r, 2, J, idx, 0);
        continue;
      }
      const double r[2] = {uv.x() - ob.u, uv.y() - ob.v};
      Eigen::Map<Eigen::Matrix<double, 2, 19>> Jm(J);
      int c = ob.camera;
      Jm.block<2, 4>(0, 0) = Di;
      Jm.block<2, 6>(0, 4) = cameraPoseJacobian(G, cTw[c], X, cJl[c]);
      Jm.block<2, 3>(0, 10) = G * T.linear();
      Jm.block<2, 6>(0, 13) = poseJacobian(G, RF, Jl);
      for (int a = 0; a < 4; ++a) idx[a] = 10 * c + a;
      for (int a = 0; a < 6; ++a) idx[4 + a] = c == g_.ref_camera ? -1 : 10 * c + 4 + a;
      for (int a = 0; a < 3; ++a) idx[10 + a] = offF_ + 3 * ob.feature + a;
      for (int a = 0; a < 6; ++a) idx[13 + a] = offP_ + 6 * static_cast<int>(s) + a;
      acc.add(r, 2, J, idx, 19);
    }
  }
  if (hold_focal_)  // 1 px of cost per 0.01 px of focal length: held, and the problem stays regular
    for (int c = 0; c < nc_; ++c)
      for (int a = 0; a < 2; ++a) {
        constexpr double kHold = 100;
        const Camera& k = shape_.cameras[c];
        const double r[1] = {kHold * (x[10 * c + a] - (a == 0 ? k.fx : k.fy))};
        const double Jh[1] = {kHold};
        const int ih[1] = {10 * c + a};
        acc.add(r, 1, Jh, ih, 1, 1.0, false);
      }
  Eigen::Matrix3Xd F(3, m_);
  for (int j = 0; j < m_; ++j) F.col(j) = x.segment<3>(offF_ + 3 * j);
  addScaleGauge(F, offF_, g_, acc, jbuf_, ibuf_);
}

void ChainProblem::addAxisPrior(const Free::AxisPrior& p, Accumulator& acc) const {
  // a function of its block's 4 entries alone (the link between the two axes): their columns by
  // central differences, on a handful of 4x4 transforms
  const int b = p.geometry.link;
  auto residuals = [&](const double* xb, double* r) {
    const int k = chain::axisResiduals(p.geometry.kind, chain_.link[b - 1] * chain::perturbation(xb), r);
    for (int i = 0; i < k; ++i) r[i] *= i == 1 && p.geometry.kind == chain::AxisGeometry::Intersecting ? p.w_length : p.w_angle;
    return k;
  };
  double r[2], rp[2], rm[2], J[8];
  const int k = residuals(kin_.data() + 4 * b, r);
  int idx[4];
  for (int a = 0; a < 4; ++a) {
    idx[a] = 4 * b + a;
    double xp[4], xm[4];
    for (int e = 0; e < 4; ++e) xp[e] = xm[e] = kin_[4 * b + e];
    const double h = 1e-7;
    xp[a] += h;
    xm[a] -= h;
    residuals(xp, rp);
    residuals(xm, rm);
    for (int i = 0; i < k; ++i) J[a * k + i] = (rp[i] - rm[i]) / (2 * h);
  }
  acc.add(r, k, J, idx, 4, 1.0, false);
}

void ChainProblem::addCameraPrior(int c, const Camera& k, Accumulator& acc) const {
  const Free::CameraPrior& p = free_.camera_prior;
  const int o = camOff_[c];
  if (p.aspect > 0) {
    const double w = p.noise_px / p.aspect;
    const double r = w * (k.fy / k.fx - 1);
    const double J[2] = {-w * k.fy / (k.fx * k.fx), w / k.fx};
    const int idx[2] = {o, o + 1};
    acc.add(&r, 1, J, idx, 2, 1.0, false);
  }
  // a 2-vector of independent residuals on two entries (a diagonal Jacobian)
  auto pair = [&](double w, double a, double b, int first) {
    const double r[2] = {w * a, w * b};
    const double J[4] = {w, 0, 0, w};
    const int idx[2] = {first, first + 1};
    acc.add(r, 2, J, idx, 2, 1.0, false);
  };
  if (p.principal > 0) {
    const Vec2 centre = imageCentre(k.width, k.height);
    pair(p.noise_px / (p.principal * k.width), k.cx - centre.x(), k.cy - centre.y(), o + 2);
  }
  if (p.tangential > 0 && lens(c)) pair(p.noise_px / p.tangential, k.distortion[2], k.distortion[3], o + 12);
}

void ChainProblem::evaluate(const Eigen::VectorXd& x, Accumulator& acc) const {
  kin_ = free_.kinematics ? Eigen::VectorXd(x.head(4 * n_)) : Eigen::VectorXd::Zero(4 * n_);
  const Eigen::Matrix3Xd F = features(x);
  const std::vector<Camera> cams = cameras(x);
  const int nc = static_cast<int>(cams.size());
  std::vector<Iso3> cTw(nc);
  std::vector<Mat3> camJl(nc);
  for (int c = 0; c < nc; ++c) {
    cTw[c] = poseToIso(cams[c].extrinsics);
    camJl[c] = leftJacobianSO3(cams[c].extrinsics.tail<3>());
  }
  const int K = 4 * n_ + 3 + 14;
  J_.resize(2 * K);
  Jp_.resize(3, 4 * n_);
  idx_.resize(K);
  if (targets_) {
    Eigen::Matrix<double, 3, Eigen::Dynamic> J3(3, K), J3w(3, weights_ ? K : 0);
    for (std::size_t s = 0; s < samples_.size(); ++s) {
      chain::forward(chain_, kin_.data(), d_.samples[samples_[s]].q, fr_);
      const Iso3& wTe = fr_.W.back();
      for (int j = 0; j < F.cols(); ++j) {
        const Vec3 p = wTe * F.col(j);
        Vec3 r = p - (*targets_)[s].col(j);
        if (weights_) r = (*weights_)[s] * r;
        if (!acc.want_gradient) {
          acc.add(r.data(), 3, nullptr, nullptr, 0, 1.0, false);
          continue;
        }
        chain::pointJacobian(fr_, p, Jp_);
        J3.leftCols(4 * n_) = Jp_;
        J3.middleCols<3>(4 * n_) = wTe.linear();
        columnIndices(j, -1);
        if (weights_) {
          J3w.leftCols(4 * n_ + 3).noalias() = (*weights_)[s] * J3.leftCols(4 * n_ + 3);
          acc.add(r.data(), 3, J3w.data(), idx_.data(), 4 * n_ + 3, 1.0, false);
          continue;
        }
        acc.add(r.data(), 3, J3.data(), idx_.data(), 4 * n_ + 3, 1.0, false);
      }
    }
    return;
  }
  Eigen::Map<Eigen::Matrix<double, 2, Eigen::Dynamic>> Jm(J_.data(), 2, K);
  for (std::size_t k = 0; k < d_.samples.size(); ++k) {
    const auto& obs = d_.samples[k].obs;
    if (obs.empty()) continue;
    chain::forward(chain_, kin_.data(), d_.samples[k].q, fr_);
    const Iso3& wTe = fr_.W.back();
    for (std::size_t o = 0; o < obs.size(); ++o) {
      if (!(*active_)[(*off_)[k] + o]) continue;
      const Observation& ob = obs[o];
      const int c = ob.camera;
      const Vec3 p = wTe * F.col(ob.feature);
      Vec2 uv;
      if (!acc.want_gradient) {  // the cost alone: the same pixels, no Jacobian
        addPixelCost(acc, projectPoint(cams[c], cTw[c], p, uv), uv, ob);
        continue;
      }
      Mat23 G;
      Eigen::Matrix<double, 2, 4> Di, Dd;
      Vec3 X;
      if (!projectPoint(cams[c], cTw[c], p, uv, &G, &Di, &X, lens(c) ? &Dd : nullptr)) {
        const double r[2] = {kBehindCameraPx, kBehindCameraPx};
        acc.add(r, 2, J_.data(), idx_.data(), 0);
        continue;
      }
      const double r[2] = {uv.x() - ob.u, uv.y() - ob.v};
      chain::pointJacobian(fr_, p, Jp_);
      Jm.leftCols(4 * n_) = G * Jp_;
      Jm.middleCols<3>(4 * n_) = G * wTe.linear();
      Jm.middleCols<4>(4 * n_ + 3) = Di;
      Jm.middleCols<6>(4 * n_ + 7) = cameraPoseJacobian(G, cTw[c], X, camJl[c]);
      if (lens(c)) Jm.middleCols<4>(4 * n_ + 13) = Dd;
      columnIndices(ob.feature, c);
      acc.add(r, 2, J_.data(), idx_.data(), lens(c) ? K : K - 4);
    }
  }
  if (gauge_scale_ && free_.structure) addScaleGauge(F, offF_, g_, acc, gj_, gi_);
  if (free_.kinematics)
    for (const Free::AxisPrior& p : free_.axis_priors) addAxisPrior(p, acc);
  if (free_.cameras && free_.camera_prior.any())
    for (int c = 0; c < nc; ++c) addCameraPrior(c, cams[c], acc);
  if (free_.structure && !d_.squares.empty()) {
    // every square tag stays square: a deviation of kTagSquareTolerance of its diagonal costs
    // as much as a pixel (stage A and StageC leave the squares out: a start's structure may be
    // far from square)
    square_first_.resize(F.cols());
    for (int j = 0; j < F.cols(); ++j) square_first_[j] = offF_ + 3 * j;
    addSquareTerms(d_.squares, F, square_first_, 1.0 / kTagSquareTolerance, acc);
  }
}

StageSummary runStage(const std::string& name, const LsqProblem& p, Eigen::VectorXd& x, const LearnOptions& o,
                      double delta, std::size_t nobs, const Reporter& rep, const StagePlan& plan) {
  const auto t0 = Clock::now();
  MinimizeOptions mo;
  mo.huber_delta = delta;
  mo.progress = [&](int it, double c) { rep.progress(name, it, c); };
  mo.schur_start = plan.schur_start;  // the layout of the Gauss-Newton matrix (both minimisers)
  StageSummary s;
  s.name = name;
  s.cost_before = evaluateCost(p, x, delta);
  double after = s.cost_before;
  if (plan.lbfgs_evaluations > 0) {
    mo.max_iterations = plan.lbfgs_evaluations;
    const MinimizeResult r1 = minimizeLbfgs(p, x, mo);
    s.iterations = r1.iterations;
    after = r1.cost_after;
  }
  if (plan.lm_iterations > 0) {
    MinimizeOptions lm = mo;
    lm.max_iterations = plan.lm_iterations;
    lm.ftol_rel = 1e-10;  // a smaller relative decrease changes no pixel
    const MinimizeResult r2 = minimizeLm(p, x, lm);
    s.iterations += r2.iterations;
    after = r2.cost_after;
  }
  const double per = nobs ? 1.0 / nobs : 1.0;
  s.cost_before *= per;
  s.cost_after = after * per;
  s.seconds = secondsSince(t0);
  rep.line(s.brief());
  return s;
}

}  // namespace detail
}  // namespace dvs
