// dvs bench: the paper's Table III (speed of each module) on a 6-DoF, 12-feature, 2-camera
// model from dvs::synthModel.
//
// Each query is timed in batches (a batch runs long enough to be measured well, cycling
// through 64 synthesized samples), after a warm-up; the figure is the median over batches of
// the batch time divided by its size. Results feed a sink the compiler must keep.
//
// Queries (seconds per query):
//   forward_kinematics       wTe(q) = wTb A_1(q_1) ... A_n(q_n)
//   forward_camera_feature   all 12 x 2 pixels from a given wTe (structure + cameras)
//   forward_full             joints -> all 24 pixels (dvs::forward + dvs::project)
//   gradient_full            gradient of one sample's squared pixel loss w.r.t. all 86
//                            parameters and the joints (forward + projectWithJacobians)
//   gradient_kinematics      gradient w.r.t. base + DH of the kinematic stage's loss
//                            sum_j |wTe(q) F_j - p*_j|^2 (endEffectorPointJacobians)
//   gradient_camera_feature  gradient w.r.t. features, intrinsics and extrinsics of the pixel
//                            loss for a given wTe
//   infer_pose_from_image    dvs::poseFromImage from a start 2 cm / 0.05 rad off
//   infer_joints_from_pose   dvs::jointsFromPose from a start 0.05 rad per joint off
//   infer_joints_from_image  dvs::jointsFromImage from a start 0.05 rad per joint off
//   learn_50, learn_200      dvs::learn (method dvs) on 50 and 200 synthesized samples
//   learn_200_from_50        dvs::learnFrom: the 200 samples from the model of the 50 (a warm start)
//   refit_camera_pose_2      dvs::refit of a camera moved 1-3 cm, 1-3 deg, from 2 frames
//   refit_structure_5        dvs::refit of a new marker (12 new features) from 5 frames
//   refit_kinematics_10      dvs::refit of changed links + a tool adapter (kinematics and
//                            structure) from 10 frames
//   refit_kinematics_10_forecast  the same with its forecast at 60 configurations, as the
//                            durable controller refits (RefitForecast)
//   servo_control_step       (with the ViSP plugin) one learned-jacobian vpServo step
//   observe_ur5_two_cameras  (with the MuJoCo plugin) render + AprilTag detection, 2 cameras
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>
#include <vector>

#include "bench.hpp"
#include "commands.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/durable.hpp"
#include "dvs/infer.hpp"
#include "dvs/learn.hpp"
#include "dvs/live_servo.hpp"
#include "dvs/model.hpp"
#include "dvs/model_world.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"
#include "dvs/world_change.hpp"
#ifdef DVS_VISP_ENABLED
#include "dvs_visp/visp_controllers.hpp"
#endif
#ifdef DVS_MUJOCO_ENABLED
#include "dvs/scenario.hpp"
#include "dvs_mujoco/mujoco_world.hpp"
#endif

namespace {

using Clock = std::chrono::steady_clock;

/// Makes the compiler believe `v` is read, so the work producing it cannot be removed.
template <typename T>
inline void keep(const T& v) {
  asm volatile("" : : "r,m"(v) : "memory");
}

struct TimingPlan {
  double batch_seconds = 0.02;  ///< target duration of one batch
  int batches = 25;             ///< measured batches (median over them)
  int warmup_batches = 3;
};

/// Median seconds per call of f(i) (i counts calls, for cycling inputs).
template <typename F>
double medianSecondsPerCall(F&& f, const TimingPlan& p) {
  long i = 0;
  // Calibrate the batch size on single calls (which also warms up).
  const auto t0 = Clock::now();
  int calls = 0;
  while (calls < 3 || std::chrono::duration<double>(Clock::now() - t0).count() < 0.2 * p.batch_seconds) {
    f(i++);
    ++calls;
  }
  const double per_call = std::chrono::duration<double>(Clock::now() - t0).count() / calls;
  const long batch = std::max<long>(1, static_cast<long>(p.batch_seconds / std::max(per_call, 1e-9)));
  std::vector<double> per;
  per.reserve(p.batches);
  for (int b = 0; b < p.warmup_batches + p.batches; ++b) {
    const auto s = Clock::now();
    for (long k = 0; k < batch; ++k) f(i++);
    const double t = std::chrono::duration<double>(Clock::now() - s).count() / batch;
    if (b >= p.warmup_batches) per.push_back(t);
  }
  std::nth_element(per.begin(), per.begin() + per.size() / 2, per.end());
  return per[per.size() / 2];
}

struct BenchArgs {
  bool json = false;
  bool quick = false;
  std::uint64_t seed = 1;
};

using Row = dvs::app::BenchRow;

const Row kRows[] = {
    {"forward_kinematics", "forward kinematics", -1, -1},
    {"forward_camera_feature", "forward camera/feature", -1, -1},
    {"forward_full", "forward full model", 2.5e-3, 10e-6},
    {"gradient_full", "gradient full model", 16.1e-3, 50e-6},
    {"gradient_kinematics", "gradient kinematics", -1, -1},
    {"gradient_camera_feature", "gradient camera/feature", -1, -1},
    {"infer_pose_from_image", "infer pose from image", -1, -1},
    {"infer_joints_from_pose", "infer joints from pose", -1, -1},
    {"infer_joints_from_image", "infer joints from image", 102e-3, 2e-3},
    {"learn_50", "learn from 50 samples", -1, 0.5},
    {"learn_200", "learn from 200 samples", -1, 1.5},
    {"learn_200_from_50", "learn 200, warm start", -1, -1},
    {"refit_camera_pose_2", "refit camera pose, 2 frames", -1, 5e-3},
    {"refit_structure_5", "refit new marker, 5 frames", -1, 20e-3},
    {"refit_kinematics_10", "refit kinematics, 10 frames", -1, 0.2},
    {"refit_kinematics_10_forecast", "refit kinematics + forecast", -1, 0.2},
    {"servo_control_step", "servo control step (ViSP)", -1, -1},
    {"live_servo_step", "live servo frame (dvs servo)", -1, -1},
    {"live_durable_step", "live servo frame, --durable", -1, -1},
    {"live_durable_longest_frame_inline", "longest frame, refit inline", -1, -1},
    {"live_durable_longest_frame_background", "longest frame, refit beside", -1, -1},
    {"observe_ur5_two_cameras", "render + detect, 2 cameras", -1, -1},
};


}  // namespace

namespace dvs::app {

std::string humanSeconds(double s) {
  char b[64];
  if (s < 1e-6)
    std::snprintf(b, sizeof b, "%.1f ns", s * 1e9);
  else if (s < 1e-3)
    std::snprintf(b, sizeof b, "%.2f us", s * 1e6);
  else if (s < 1)
    std::snprintf(b, sizeof b, "%.2f ms", s * 1e3);
  else
    std::snprintf(b, sizeof b, "%.2f s", s);
  return b;
}

const std::vector<BenchRow>& benchRows() {
  static const std::vector<BenchRow> rows(std::begin(kRows), std::end(kRows));
  return rows;
}

nlohmann::json measureBench(bool quick, std::uint64_t seed, bool talk) {
  BenchArgs a;
  a.quick = quick;
  a.seed = seed;
  TimingPlan plan;
  if (a.quick) {
    plan.batch_seconds = 0.002;
    plan.batches = 7;
    plan.warmup_batches = 1;
  }

  // The model and the inputs: 64 samples with their detections.
  SynthOptions o;
  o.robot = "ur5";
  o.cameras = 2;
  o.features = 12;
  o.noise_px = 0.3;
  o.drop_rate = 0;
  o.seed = a.seed;
  std::mt19937_64 rng(a.seed);
  const Model m = synthModel(o, rng);
  const Eigen::VectorXd home = synthHome(m, o);
  const Dataset data = synthDataset(m, home, o, 64, rng);
  const int S = static_cast<int>(data.samples.size());
  if (S == 0) throw std::runtime_error("bench: the synthesized dataset is empty");
  const int n = m.dof(), P = m.numParams(), C = m.numCameras(), M = m.numFeatures();

  std::vector<Workspace> ws_at(S, Workspace(m));  // forward() done for each sample
  std::vector<Iso3> wTe_at(S);
  Eigen::Matrix3Xd target_points(3, M * S);        // kinematic-stage targets
  for (int s = 0; s < S; ++s) {
    forward(m, data.samples[s].q, ws_at[s]);
    wTe_at[s] = endEffector(ws_at[s]);
    Workspace w(m);
    forward(m, data.samples[s].q.array() + 0.01, w);
    target_points.middleCols(M * s, M) = w.p_w;
  }
  // Starts for inference, seeded.
  std::normal_distribution<double> g(0, 1);
  std::vector<Eigen::VectorXd> q0_at(S);
  std::vector<Vec6> pose_at(S), pose0_at(S);
  for (int s = 0; s < S; ++s) {
    q0_at[s] = data.samples[s].q;
    for (int i = 0; i < n; ++i) q0_at[s][i] += 0.05 * g(rng);
    pose_at[s] = isoToPose(wTe_at[s]);
    pose0_at[s] = pose_at[s];
    for (int i = 0; i < 3; ++i) pose0_at[s][i] += 0.02 / std::sqrt(3.0) * g(rng);
    for (int i = 3; i < 6; ++i) pose0_at[s][i] += 0.05 / std::sqrt(3.0) * g(rng);
  }

  Workspace ws(m);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(P + n);
  Eigen::Matrix<double, 3, 6> pb;
  Eigen::Matrix<double, 3, Eigen::Dynamic> pdh(3, 4 * n);
  Eigen::Matrix3Xd p_w(3, M);
  double sink = 0;
  nlohmann::json out = nlohmann::json::object();
  auto record = [&](const char* key, double seconds) {
    out[key] = seconds;
    if (talk) std::cerr << "  " << key << ": " << humanSeconds(seconds) << "\n";
  };
  if (talk) std::cerr << "dvs bench: " << n << "-DoF " << o.robot << ", " << M << " features, " << C
                      << " cameras, " << P << " parameters; seed " << a.seed << (a.quick ? " (quick)" : "") << "\n";

  // The camera/feature gradient below re-derives the pixel Jacobian blocks from projectPoint;
  // check it once against projectWithJacobians so the benchmark cannot time wrong work.
  auto cameraFeatureGradient = [&](int s, bool check) {
    const Iso3& wTe = wTe_at[s];
    for (int j = 0; j < M; ++j) p_w.col(j) = wTe * m.features.col(j);
    for (const Observation& ob : data.samples[s].obs) {
      const Camera& cam = m.cameras[ob.camera];
      const Iso3& cTw = ws_at[s].cTw[ob.camera];
      Vec2 uv;
      Mat23 G;
      Eigen::Matrix<double, 2, 4> Gi;
      Vec3 X;
      if (!projectPoint(cam, cTw, p_w.col(ob.feature), uv, &G, &Gi, &X)) continue;
      const Vec2 r(uv[0] - ob.u, uv[1] - ob.v);
      const Mat23 dF = G * wTe.linear();
      const Mat26 dE = cameraPoseJacobian(G, cTw, X, ws_at[s].camJl[ob.camera]);
      if (check) {
        PixelJacobians J;
        Vec2 uv2;
        projectWithJacobians(m, ws_at[s], ob.camera, ob.feature, uv2, J);
        const double err = (J.dfeature - dF).norm() + (J.dintrinsics - Gi).norm() + (J.dextrinsics - dE).norm();
        if (!(err <= 1e-9 * (1 + J.dextrinsics.norm())))
          throw std::logic_error("bench: camera/feature gradient disagrees with projectWithJacobians");
      }
      grad.segment<3>(m.offsetFeature(ob.feature)) += dF.transpose() * r;
      grad.segment<4>(m.offsetCamera(ob.camera)) += Gi.transpose() * r;
      grad.segment<6>(m.offsetCamera(ob.camera) + 4) += dE.transpose() * r;
    }
  };
  for (int s = 0; s < std::min(S, 4); ++s) cameraFeatureGradient(s, true);

  record("forward_kinematics", medianSecondsPerCall(
                                   [&](long i) {
                                     const Eigen::VectorXd& q = data.samples[i % S].q;
                                     Iso3 T = poseToIso(m.base);
                                     for (int k = 0; k < n; ++k) {
                                       const auto r = m.dh.row(k);
                                       T = T * dhTransform(q[k] + r[0], r[1], r[2], r[3]);
                                     }
                                     keep(T);
                                     sink += T.translation().x();
                                   },
                                   plan));
  updateCameras(m, ws);
  record("forward_camera_feature", medianSecondsPerCall(
                                       [&](long i) {
                                         const Iso3& wTe = wTe_at[i % S];
                                         Vec2 uv;
                                         for (int j = 0; j < M; ++j) {
                                           const Vec3 p = wTe * m.features.col(j);
                                           for (int c = 0; c < C; ++c)
                                             if (projectPoint(m.cameras[c], ws.cTw[c], p, uv)) sink += uv[0] + uv[1];
                                         }
                                         keep(sink);
                                       },
                                       plan));
  record("forward_full", medianSecondsPerCall(
                             [&](long i) {
                               forward(m, data.samples[i % S].q, ws);
                               Vec2 uv;
                               for (int c = 0; c < C; ++c)
                                 for (int j = 0; j < M; ++j)
                                   if (project(m, ws, c, j, uv)) sink += uv[0] + uv[1];
                               keep(sink);
                             },
                             plan));
  record("gradient_full", medianSecondsPerCall(
                              [&](long i) {
                                const Sample& smp = data.samples[i % S];
                                forward(m, smp.q, ws);
                                grad.setZero();
                                Vec2 uv;
                                PixelJacobians& J = ws.J;
                                for (const Observation& ob : smp.obs) {
                                  if (!projectWithJacobians(m, ws, ob.camera, ob.feature, uv, J)) continue;
                                  const Vec2 r(uv[0] - ob.u, uv[1] - ob.v);
                                  grad.segment<6>(Model::offsetBase()) += J.dbase.transpose() * r;
                                  grad.segment(m.offsetDh(0), 4 * n) += J.ddh.transpose() * r;
                                  grad.segment<3>(m.offsetFeature(ob.feature)) += J.dfeature.transpose() * r;
                                  grad.segment<4>(m.offsetCamera(ob.camera)) += J.dintrinsics.transpose() * r;
                                  grad.segment<6>(m.offsetCamera(ob.camera) + 4) += J.dextrinsics.transpose() * r;
                                  grad.tail(n) += J.dq.transpose() * r;
                                }
                                keep(grad.data()[0]);
                                sink += grad[0];
                              },
                              plan));
  record("gradient_kinematics", medianSecondsPerCall(
                                    [&](long i) {
                                      const int s = static_cast<int>(i % S);
                                      forward(m, data.samples[s].q, ws);
                                      grad.head(6 + 4 * n).setZero();
                                      for (int j = 0; j < M; ++j) {
                                        const Vec3 r = ws.p_w.col(j) - target_points.col(M * s + j);
                                        endEffectorPointJacobians(m, ws, ws.p_w.col(j), pb, pdh);
                                        grad.head<6>() += pb.transpose() * r;
                                        grad.segment(6, 4 * n) += pdh.transpose() * r;
                                      }
                                      keep(grad.data()[0]);
                                      sink += grad[6];
                                    },
                                    plan));
  record("gradient_camera_feature", medianSecondsPerCall(
                                        [&](long i) {
                                          grad.setZero();
                                          cameraFeatureGradient(static_cast<int>(i % S), false);
                                          keep(grad.data()[0]);
                                          sink += grad[P - 1];
                                        },
                                        plan));
  int infer_ok = 0, infer_calls = 0;
  record("infer_pose_from_image", medianSecondsPerCall(
                                      [&](long i) {
                                        const int s = static_cast<int>(i % S);
                                        const InferResult r = poseFromImage(m, data.samples[s].obs, pose0_at[s]);
                                        sink += r.q[0];
                                      },
                                      plan));
  record("infer_joints_from_pose", medianSecondsPerCall(
                                       [&](long i) {
                                         const int s = static_cast<int>(i % S);
                                         const InferResult r = jointsFromPose(m, pose_at[s], q0_at[s]);
                                         sink += r.q[0];
                                       },
                                       plan));
  double joint_err_sum = 0;
  record("infer_joints_from_image", medianSecondsPerCall(
                                        [&](long i) {
                                          const int s = static_cast<int>(i % S);
                                          const InferResult r = jointsFromImage(m, data.samples[s].obs, q0_at[s]);
                                          sink += r.q[0];
                                          infer_ok += r.ok;
                                          ++infer_calls;
                                          joint_err_sum += (r.q - data.samples[s].q).cwiseAbs().maxCoeff();
                                        },
                                        plan));

  // learn_50, learn_200: the whole staged learning, on datasets drawn with their own seeds;
  // learn_200_from_50: the 200 samples learned from the model of the 50 (more samples collected)
  Model learned_50;
  for (const int count : {50, 200}) {
    SynthOptions lo = o;
    lo.drop_rate = 0.05;
    std::mt19937_64 lrng(a.seed + 1000 + count);
    const Dataset train = synthDataset(m, home, lo, count, lrng);
    const Dataset test = synthDataset(m, home, lo, 100, lrng);
    LearnOptions opts;
    opts.seed = a.seed;
    const int reps = a.quick ? 1 : 3;  // the median of 3: one run of learn_200 varies by 10-20% here
    std::vector<double> t;
    double learned_px = 0;
    for (int r = 0; r < reps; ++r) {
      const auto s = Clock::now();
      const Model learned = learn(train, opts);
      t.push_back(std::chrono::duration<double>(Clock::now() - s).count());
      learned_px = evaluate(learned, test).overall.mean;
    }
    std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
    record(count == 50 ? "learn_50" : "learn_200", t[t.size() / 2]);
    if (talk)
      std::cerr << "  (learned from " << count << " samples: " << learned_px << " px mean test error, true model "
                << evaluate(m, test).overall.mean << " px)\n";
    if (count == 50) {
      learned_50 = learn(train, opts);
      continue;
    }
    std::vector<double> w;
    for (int r = 0; r < reps; ++r) {
      const auto s = Clock::now();
      const Model warm = learnFrom(learned_50, train, opts);
      w.push_back(std::chrono::duration<double>(Clock::now() - s).count());
      learned_px = evaluate(warm, test).overall.mean;
    }
    std::nth_element(w.begin(), w.begin() + w.size() / 2, w.end());
    record("learn_200_from_50", w[w.size() / 2]);
    if (talk) std::cerr << "  (from the 50's model: " << learned_px << " px mean test error)\n";
  }
  // online refits of one module (issue 8), from the true model of the world before the change
  for (const auto& [key, kind, frames] : {std::make_tuple("refit_camera_pose_2", ChangeKind::camera_moved, 2),
                                          std::make_tuple("refit_structure_5", ChangeKind::marker_swapped, 5),
                                          std::make_tuple("refit_kinematics_10", ChangeKind::kinematics_changed, 10)}) {
    std::mt19937_64 crng(a.seed + 2000 + static_cast<int>(kind));
    const WorldChange change = randomChange(kind, m, home, crng);
    std::vector<char> present;
    const Model changed = applyChange(m, change, present);
    const Dataset fresh = synthDataset(changed, home, o, frames, crng, present);
    RefitModules which;
    if (kind == ChangeKind::camera_moved) which.cameras = {change.camera};
    if (kind == ChangeKind::kinematics_changed) which.kinematics = which.structure = true;
    LearnOptions opts;
    // the durable controller's refits also forecast their error where the task went (60 poses)
    RefitForecast where;
    if (kind == ChangeKind::kinematics_changed) {
      const Dataset poses = synthDataset(m, home, o, 60, crng);
      for (const Sample& x : poses.samples) where.at.push_back(x.q);
    }
    for (const bool forecast : {false, true}) {
      if (forecast && where.at.empty()) continue;
      std::vector<double> t;
      for (int r = 0; r < (a.quick ? 3 : 21); ++r) {
        LearnSummary sum;
        const auto s = Clock::now();
        const Model fixed = refit(m, fresh, which, opts, &sum, forecast ? where : RefitForecast{});
        t.push_back(std::chrono::duration<double>(Clock::now() - s).count());
        sink += fixed.cameras[0].fx + (forecast ? sum.expected_ratio : 0.0);
      }
      std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
      record((forecast ? std::string(key) + "_forecast" : std::string(key)).c_str(), t[t.size() / 2]);
    }
  }
  // one frame of dvs servo's loop (LiveServo: the frame's checks, the damped least-squares law,
  // the limits, the change detector), alone and with the durable controller watching (its
  // detector, its kept frames): frames of the unchanged world, so nothing is re-learned
  for (const bool durable : {false, true}) {
    LiveServoOptions lo;
    lo.max_speed = Eigen::VectorXd::Constant(m.dof(), 1.0);
    lo.max_accel = Eigen::VectorXd::Constant(m.dof(), 100.0);
    lo.change.noise_px = o.noise_px;
    std::unique_ptr<Controller> law;
    if (durable) {
      DurableOptions d = liveDurableOptions();
      d.detector.noise_px = o.noise_px;
      law = makeDurableController(m, [](const Model& mm) { return makeDlsController(mm, 1.0, 0.05); }, d);
    }
    LiveServo servo(m, data.samples[0].obs, lo, std::move(law));
    long frame = 0, stops = 0;
    record(durable ? "live_durable_step" : "live_servo_step",
           medianSecondsPerCall(
               [&](long i) {
                 const Sample& smp = data.samples[static_cast<std::size_t>(i % S)];
                 const double t = 0.01 * static_cast<double>(++frame);
                 const LiveCommand& c = servo.step({t, smp.q, smp.obs}, t);
                 stops += c.stop;
                 sink += c.qdot.size() ? c.qdot[0] : 0.0;
               },
               plan));
    if (stops > 0) throw std::logic_error(std::string("bench: the live servo stopped on frames of the unchanged world") +
                                          (durable ? " (--durable)" : "") + ": " + servo.last().reason);
  }
  // The longest frame of that loop around a re-learning: a camera of the model world of m bumped
  // by 2 cm and 2 degrees, the arm at a sample's joints (its target) following each command a
  // frame late, until the refit came; the durable controller's fits inline (the frame waits for
  // them) and in the background (the loop at 1 kHz while a fit runs, as a robot's would be).
  for (const bool background : {false, true}) {
    ModelWorldOptions wo;
    wo.noise_px = o.noise_px;
    wo.seed = a.seed;
    ModelWorld world(m, {}, home, wo);
    world.setJoints(data.samples[0].q);
    LiveServoOptions lo;
    lo.max_speed = Eigen::VectorXd::Constant(m.dof(), 0.3);
    lo.max_accel = Eigen::VectorXd::Constant(m.dof(), 1.0);
    lo.change.noise_px = o.noise_px;
    DurableOptions d = liveDurableOptions();
    d.detector.noise_px = o.noise_px;
    d.background_fits = background;
    std::unique_ptr<DurableController> law =
        makeDurableController(m, [](const Model& mm) { return makeDlsController(mm, 1.0, 0.05); }, d);
    const DurableController& durable = *law;
    LiveServo servo(m, world.observe(), lo, std::move(law));
    WorldChange bump;
    bump.camera = 0;
    bump.translation_m = Vec3(0.02, 0, 0);
    bump.rotation_rad = Vec3(0, 0.035, 0);
    const double dt = 0.1;
    Eigen::VectorXd pending = Eigen::VectorXd::Zero(m.dof());
    double longest = 0;
    bool refit = false;
    std::size_t seen = 0;  // the log's events looked at
    for (int k = 0; k < 5000 && !refit; ++k) {
      if (k == 10) world.change(bump);
      const LiveFrame f{k * dt, world.joints(), world.observe()};
      const auto s0 = Clock::now();
      const LiveCommand& c = servo.step(f, f.t);
      longest = std::max(longest, std::chrono::duration<double>(Clock::now() - s0).count());
      world.setJoints(world.joints() + pending * dt);
      pending = c.qdot;
      const std::vector<DurableEvent>& events = durable.log().events;
      for (; seen < events.size(); ++seen) refit = refit || events[seen].what == DurableAction::Refit;
      if (durable.fitting()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (!refit) throw std::logic_error("bench: the bumped camera was not re-learned in the live loop");
    record(background ? "live_durable_longest_frame_background" : "live_durable_longest_frame_inline", longest);
  }
#ifdef DVS_VISP_ENABLED
  record("servo_control_step", dvs::visp::benchControlStepSeconds(m, home, a.quick ? 200 : 2000));
#endif
#ifdef DVS_MUJOCO_ENABLED
  // one observation of the shipped UR5 scenario: render both 640x480 cameras (OSMesa) and
  // detect the AprilTags in each
  try {
    const dvs::Scenario sc = dvs::loadScenario(dvs::dataDir() + "/ur5.yaml");
    dvs::sim::MujocoWorld world(sc.world);
    const Eigen::VectorXd h = world.home();
    std::mt19937_64 wrng(a.seed + 7);
    std::normal_distribution<double> N(0.0, 0.05);
    std::vector<double> t;
    for (int r = 0; r < (a.quick ? 5 : 30); ++r) {
      Eigen::VectorXd q = h;
      for (int i = 0; i < q.size(); ++i) q[i] += N(wrng);
      world.setJoints(q);
      const auto s = Clock::now();
      const auto obs = world.observe();
      t.push_back(std::chrono::duration<double>(Clock::now() - s).count());
      sink += static_cast<double>(obs.size());
    }
    std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
    record("observe_ur5_two_cameras", t[t.size() / 2]);
  } catch (const std::exception& e) {
    std::cerr << "dvs bench: simulated world not measured: " << e.what() << "\n";
  }
#endif
  keep(sink);
  if (!std::isfinite(sink)) std::cerr << "dvs bench: warning: non-finite results\n";
  if (talk && infer_calls > 0)
    std::fprintf(stderr, "joints from image: %d of %d converged, mean max-joint error %.2g rad (start 0.05 rad off)\n",
                 infer_ok, infer_calls, joint_err_sum / infer_calls);
  return out;
}

}  // namespace dvs::app

namespace {

int runBench(const BenchArgs& a) {
  const nlohmann::json out = dvs::app::measureBench(a.quick, a.seed, !a.json);
  if (a.json) {
    std::cout << out.dump() << "\n";
    return 0;
  }
  std::printf("%-28s %14s %14s %14s\n", "query (Table III)", "dvs (median)", "paper PyTorch", "target");
  for (const Row& r : kRows) {
    if (!out.contains(r.key)) continue;
    const double s = out[r.key].get<double>();
    std::printf("%-28s %14s %14s %14s%s\n", r.label, dvs::app::humanSeconds(s).c_str(), r.paper_seconds > 0 ? dvs::app::humanSeconds(r.paper_seconds).c_str() : "",
                r.target_seconds > 0 ? ("< " + dvs::app::humanSeconds(r.target_seconds)).c_str() : "",
                r.target_seconds > 0 && s >= r.target_seconds ? "  MISSED" : "");
  }
  return 0;
}

dvs::app::CommandRegistrar bench_command("bench", "Speed of each module (the paper's Table III) on a 6-DoF, 12-feature, 2-camera model",
                               [](CLI::App& app) {
                                 auto a = std::make_shared<BenchArgs>();
                                 app.add_flag("--json", a->json, "print one JSON object (seconds per query)");
                                 app.add_flag("--quick", a->quick, "fewer, shorter repetitions (for tests)");
                                 app.add_option("--seed", a->seed, "random seed of the synthesized model and data")
                                     ->capture_default_str();
                                 return [a]() { return runBench(*a); };
                               });

}  // namespace
