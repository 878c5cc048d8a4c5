#include "dvs/infer.hpp"

#include <Eigen/Cholesky>
#include <cmath>

#include "dvs/lsq.hpp"

namespace dvs {
namespace {

// Whether m has the observation's camera and feature (a camera added to the world, a new
// marker's corners: not its business).
bool knows(const Model& m, const Observation& o) {
  return o.camera >= 0 && o.camera < m.numCameras() && o.feature >= 0 && o.feature < m.numFeatures();
}

// Robust Gauss-Newton of a few parameters (joints, a pose) on the shared Levenberg-Marquardt
// loop; `eval` fills r (2) and, when asked, J (2 x p) for one observation and returns false if
// it is not usable. All scratch is in ws: a servo loop that keeps ws allocates nothing.
template <typename Eval>
struct InferSteps {
  InferSteps(int np, int n, const InferOptions& opt, InferWorkspace& w, Eval& e)
      : p(np), nobs(n), o(opt), ws(w), eval(e) {}
  int p, nobs;
  const InferOptions& o;
  InferWorkspace& ws;
  Eval& eval;
  int used = 0;  ///< usable observations at x
  Vec2 r;

  // Huber cost of the observations at xx; with build, H = sum w J^T J and g = sum w J^T r.
  double costAt(const Eigen::VectorXd& xx, bool build, int& n_used) {
    double c = 0;
    n_used = 0;
    if (build) {
      ws.H.setZero();
      ws.g.setZero();
    }
    for (int i = 0; i < nobs; ++i) {
      if (!eval(xx, i, r, ws.J, build)) continue;
      ++n_used;
      const double w = huber(r.squaredNorm(), o.huber_px, c);
      if (build)
        for (int a = 0; a < p; ++a) {
          ws.g[a] += w * (ws.J(0, a) * r[0] + ws.J(1, a) * r[1]);
          for (int b = 0; b <= a; ++b) ws.H(a, b) += w * (ws.J(0, a) * ws.J(0, b) + ws.J(1, a) * ws.J(1, b));
        }
    }
    if (build) ws.H.template triangularView<Eigen::StrictlyUpper>() = ws.H.transpose();
    return c;
  }
  double linearize() { return costAt(ws.x, true, used); }
  bool propose(double lambda) {
    ws.A = ws.H;
    ws.A.diagonal().array() += lambda * (ws.H.diagonal().array() + 1e-9);
    ws.ldlt.compute(ws.A);
    ws.step = ws.ldlt.solve(ws.g);
    ws.step = -ws.step;
    if (!ws.step.allFinite()) return false;
    ws.xn = ws.x + ws.step;
    return true;
  }
  // a step that loses observations (behind a camera) is refused
  double trialCost() {
    int n_used;
    const double c = costAt(ws.xn, false, n_used);
    return n_used >= used ? c : HUGE_VAL;
  }
  void accept() { ws.x = ws.xn; }
  double stepNorm() const { return ws.step.norm(); }
  double xNorm() const { return ws.x.norm(); }
};

template <typename Eval>
void robustLm(int p, const Eigen::VectorXd& x0, int nobs, const InferOptions& o, InferWorkspace& ws,
              InferResult& res, Eval&& eval) {
  ws.H.resize(p, p);
  ws.A.resize(p, p);
  ws.g.resize(p);
  ws.step.resize(p);
  ws.J.resize(2, p);
  ws.x = x0;
  InferSteps<Eval> steps(p, nobs, o, ws, eval);
  LmSettings s;
  s.max_iterations = o.max_iterations;
  s.max_tries = 10;
  s.lambda0 = 1e-3;
  s.lambda_min = 1e-12;
  s.xtol_abs = o.tolerance;
  const LmOutcome out = levenbergMarquardt(steps, s, [](int, double) {});
  // mean pixel error at the result
  double se = 0;
  int used = 0;
  Vec2 r;
  for (int i = 0; i < nobs; ++i)
    if (eval(ws.x, i, r, ws.J, false)) {
      se += r.norm();
      ++used;
    }
  res.q = ws.x;
  res.used = used;
  res.mean_px = used ? se / used : HUGE_VAL;
  res.iterations = out.iterations;
  res.ok = used * 2 >= p && std::isfinite(res.mean_px);
}

}  // namespace

void jointsFromImage(const Model& m, const std::vector<Observation>& obs, const Eigen::VectorXd& q0,
                     InferWorkspace& ws, InferResult& out, const InferOptions& o) {
  if (static_cast<int>(ws.model.frames.size()) != m.dof() + 1) ws.model.resize(m);
  ws.last_valid = false;  // the cached forward() belongs to the previous call
  auto eval = [&](const Eigen::VectorXd& q, int i, Vec2& r, Eigen::Matrix<double, 2, Eigen::Dynamic>& J, bool jac) {
    if (!ws.last_valid || ws.last.size() != q.size() || ws.last != q) {
      forward(m, q, ws.model);
      ws.last = q;
      ws.last_valid = true;
    }
    const Observation& ob = obs[i];
    if (!knows(m, ob)) return false;
    Vec2 uv;
    if (jac) {
      if (!projectWithJointJacobian(m, ws.model, ob.camera, ob.feature, uv, J)) return false;
    } else if (!project(m, ws.model, ob.camera, ob.feature, uv)) {
      return false;
    }
    r << uv.x() - ob.u, uv.y() - ob.v;
    return true;
  };
  robustLm(m.dof(), q0, static_cast<int>(obs.size()), o, ws, out, eval);
}

InferResult jointsFromImage(const Model& m, const std::vector<Observation>& obs, const Eigen::VectorXd& q0,
                            const InferOptions& o) {
  InferWorkspace ws;
  InferResult r;
  jointsFromImage(m, obs, q0, ws, r, o);
  return r;
}

InferResult poseFromImage(const Model& m, const std::vector<Observation>& obs, const Vec6& wTe0,
                          const InferOptions& o) {
  std::vector<Iso3> cTw(m.numCameras());
  for (int c = 0; c < m.numCameras(); ++c) cTw[c] = poseToIso(m.cameras[c].extrinsics);
  auto eval = [&](const Eigen::VectorXd& x, int i, Vec2& r, Eigen::Matrix<double, 2, Eigen::Dynamic>& J, bool jac) {
    const Observation& ob = obs[i];
    if (!knows(m, ob)) return false;
    const Vec6 pz = x;
    const Mat3 R = rotationFromVector(pz.tail<3>());
    const Vec3 RF = R * m.features.col(ob.feature);
    Vec2 uv;
    Mat23 G;
    if (!projectPoint(m.cameras[ob.camera], cTw[ob.camera], RF + pz.head<3>(), uv, &G)) return false;
    if (jac) J = poseJacobian(G, RF, leftJacobianSO3(pz.tail<3>()));
    r << uv.x() - ob.u, uv.y() - ob.v;
    return true;
  };
  InferWorkspace ws;
  InferResult res;
  robustLm(6, Eigen::VectorXd(wTe0), static_cast<int>(obs.size()), o, ws, res, eval);
  return res;
}

InferResult jointsFromPose(const Model& m, const Vec6& wTe, const Eigen::VectorXd& q0, const InferOptions& o) {
  // the pose error is measured on the model's features (metric, no units to balance)
  const Iso3 target = poseToIso(wTe);
  Workspace ws(m);
  Eigen::VectorXd last;
  const int nf = m.numFeatures();
  InferOptions oo = o;
  oo.huber_px = 1e9;  // plain least squares
  auto eval = [&](const Eigen::VectorXd& q, int i, Vec2& r, Eigen::Matrix<double, 2, Eigen::Dynamic>& J, bool jac) {
    if (last.size() != q.size() || last != q) {
      forward(m, q, ws);
      last = q;
    }
    // residual rows: feature i/3's coordinates, two at a time (x,y) and (z, 0)
    const int j = i / 2, half = i % 2;
    const Vec3 p = ws.p_w.col(j), t = target * m.features.col(j);
    const Vec3 e = p - t;
    if (half == 0) r << e.x(), e.y();
    else r << e.z(), 0.0;
    if (jac) {
      for (int k = 0; k < m.dof(); ++k) {
        const Iso3& F = ws.frames[k];
        const Vec3 z = F.linear().col(2);
        const Vec3 d = z.cross(p - F.translation());
        if (half == 0) J.col(k) << d.x(), d.y();
        else J.col(k) << d.z(), 0.0;
      }
    }
    return true;
  };
  InferWorkspace iws;
  InferResult r;
  robustLm(m.dof(), q0, 2 * nf, oo, iws, r, eval);
  r.mean_px = 0;  // a pose fit: report the RMS feature distance instead (model length units)
  forward(m, r.q, ws);
  double se = 0;
  for (int j = 0; j < nf; ++j) se += (ws.p_w.col(j) - target * m.features.col(j)).squaredNorm();
  r.mean_px = std::sqrt(se / nf);
  r.ok = std::isfinite(r.mean_px);
  return r;
}

}  // namespace dvs
