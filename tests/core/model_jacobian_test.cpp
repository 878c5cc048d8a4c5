// Every analytic Jacobian of src/dvs/model.hpp against central differences (the shared
// checker) at generic, zero and near-singular configurations, for 6- and 7-DoF arms with 1 to
// 4 cameras; plus an independent check of the joint and parameter Jacobians with Eigen's
// forward-mode AutoDiff on a templated re-implementation of FORMATS.md's model.
#include <gtest/gtest.h>

#include <functional>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "dvs/model.hpp"
#include "jacobian_checker.hpp"
#include "test_models.hpp"

namespace dvs::test {
namespace {

// ---------------------------------------------------------------------------------------------
// Cases

struct Case {
  std::string name;
  Model model;
  Eigen::VectorXd q;
};

std::string caseLabel(const Case& k, int c, int j) {
  return k.name + " camera " + std::to_string(c) + " feature " + std::to_string(j);
}

// The configurations: generic, zero (q = 0 and every rotation vector zero), near-singular.
std::vector<Case> allCases() {
  std::vector<Case> cases;
  std::mt19937_64 rng(20260612);
  auto add = [&](std::string name, Model m, Eigen::VectorXd q) {
    m.validate();
    cases.push_back({std::move(name), std::move(m), std::move(q)});
  };

  // Generic configurations, 6 and 7 DoF, 1..4 cameras.
  for (int cams = 1; cams <= 4; ++cams) {
    add("ur5 generic " + std::to_string(cams) + "cam", makeModel(ur5Dh(), cams, 4, 100 + cams),
        randomJoints(6, 2.5, rng));
    add("baxter generic " + std::to_string(cams) + "cam", makeModel(baxterDh(), cams, 4, 200 + cams),
        randomJoints(7, 2.5, rng));
  }
  add("random7 generic", makeModel(randomDh(7, rng), 2, 5, 300), randomJoints(7, 3.0, rng));
  add("random6 generic", makeModel(randomDh(6, rng), 3, 5, 301), randomJoints(6, 3.0, rng));

  // Zero: q = 0, base = 0, camera rotation vectors zero (the camera looks along world +z from
  // 2.5 m below, so the robot is in front of it).
  for (const auto& [name, dh] : {std::pair{"ur5", ur5Dh()}, std::pair{"baxter", baxterDh()}}) {
    Model m = makeModel(dh, 2, 4, 400);
    m.base.setZero();
    m.cameras[0].extrinsics << 0, 0, 2.5, 0, 0, 0;
    add(std::string(name) + " zero", m, Eigen::VectorXd::Zero(dh.rows()));
  }

  // Near-singular UR5 configurations.
  {
    const Model m = makeModel(ur5Dh(), 2, 4, 500);
    Eigen::VectorXd q(6);
    q << 0.4, -1.2, 1.5, -0.8, 0.0, 0.6;  // wrist singularity: q5 = 0 aligns axes 4 and 6
    add("ur5 wrist singular", m, q);
    q << 0.4, -0.3, 0.0, 0.5, 1.0, -0.2;  // elbow singularity: arm fully stretched (q3 = 0)
    add("ur5 stretched", m, q);
    q << 0.0, -M_PI / 2, 0.0, -M_PI / 2, 0.0, 0.0;  // stretched straight up and wrist singular
    add("ur5 upright", m, q);
  }
  {
    const Model m = makeModel(baxterDh(), 2, 4, 501);
    Eigen::VectorXd q = Eigen::VectorXd::Zero(7);
    q[1] = -M_PI / 2;  // cancels the pi/2 offset of joint 2: links in line, axes 1, 3, 5, 7 meet
    add("baxter stretched", m, q);
  }
  // Rotation vectors near pi (and just past it) in the base and a camera, and a tiny one.
  {
    Model m = makeModel(ur5Dh(), 2, 4, 600);
    m.base.tail<3>() = Vec3(1, 2, -0.5).normalized() * (M_PI - 1e-7);
    m.cameras[1].extrinsics = cameraAt(Vec3(-0.3, 1, 0.2).normalized() * (M_PI - 1e-7), Vec3(0, 0, 0.3), 2.5);
    add("ur5 rotation vectors near pi", m, randomJoints(6, 2.0, rng));
    m.base.tail<3>() = Vec3(0, 0, 1) * (M_PI + 1e-3);
    m.cameras[0].extrinsics = cameraAt(Vec3(1, 0, 0) * (M_PI + 1e-3), Vec3(0, 0, 0.3), 2.5);
    add("ur5 rotation vectors past pi", m, randomJoints(6, 2.0, rng));
    m.base.tail<3>() = Vec3(1e-9, -2e-9, 1e-9);
    m.cameras[0].extrinsics = cameraAt(Vec3(3e-9, 0, -1e-9), Vec3(0, 0, 0.3), 2.5);
    add("ur5 tiny rotation vectors", m, randomJoints(6, 2.0, rng));
  }
  // Lenses: Brown-Conrady distortion of a wide lens (barrel, a little decentring) and of a
  // pincushion one.
  for (int cams = 1; cams <= 3; cams += 2) {
    Model m = makeModel(ur5Dh(), cams, 4, 700 + cams);
    for (int c = 0; c < cams; ++c)
      m.cameras[c].distortion = c % 2 ? Eigen::Vector4d(0.12, -0.05, -0.0007, 0.0011)
                                      : Eigen::Vector4d(-0.28, 0.09, 0.0012, -0.0008);
    add("ur5 distorted " + std::to_string(cams) + "cam", m, randomJoints(6, 2.5, rng));
  }
  return cases;
}

// ---------------------------------------------------------------------------------------------
// Forward functions for the checker (they allocate freely; only the analytic side is fast).

bool pixelOf(const Model& m, const Eigen::VectorXd& q, int c, int j, Eigen::VectorXd& y) {
  Workspace w(m);
  forward(m, q, w);
  Vec2 uv;
  if (!project(m, w, c, j, uv)) return false;
  y = uv;
  return true;
}

// A pixel as a function of one parameter block, written into a copy of the model.
VectorFunction pixelOfBlock(const Model& m0, const Eigen::VectorXd& q, int c, int j,
                            std::function<void(Model&, const Eigen::VectorXd&)> set) {
  return [=](const Eigen::VectorXd& x, Eigen::VectorXd& y) {
    Model m = m0;
    set(m, x);
    return pixelOf(m, q, c, j, y);
  };
}

Eigen::VectorXd flatDh(const Model& m) {
  Eigen::VectorXd x(4 * m.dof());
  for (int i = 0; i < m.dof(); ++i) x.segment<4>(4 * i) = m.dh.row(i).transpose();
  return x;
}

Eigen::Vector4d intrinsicsOf(const Camera& k) { return {k.fx, k.fy, k.cx, k.cy}; }

// Calls fn(case, workspace after forward(), camera, feature) for every pair of every case;
// returns how many.
int forEachPair(const std::function<void(const Case&, const Workspace&, int, int)>& fn) {
  int n = 0;
  for (const Case& k : allCases()) {
    Workspace ws(k.model);
    forward(k.model, k.q, ws);
    for (int c = 0; c < k.model.numCameras(); ++c)
      for (int j = 0; j < k.model.numFeatures(); ++j, ++n) fn(k, ws, c, j);
  }
  return n;
}

// ---------------------------------------------------------------------------------------------

TEST(ModelJacobian, PixelJacobiansOfEveryBlock) {
  int checked = 0;
  for (const Case& k : allCases()) {
    const Model& m = k.model;
    Workspace ws(m);
    forward(m, k.q, ws);
    for (int c = 0; c < m.numCameras(); ++c) {
      for (int j = 0; j < m.numFeatures(); ++j) {
        const std::string label = caseLabel(k, c, j);
        SCOPED_TRACE(label);
        Vec2 uv;
        PixelJacobians J;
        J.resize(m.dof());
        ASSERT_TRUE(projectWithJacobians(m, ws, c, j, uv, J));
        Vec2 uv_plain;
        ASSERT_TRUE(project(m, ws, c, j, uv_plain));
        EXPECT_EQ(uv, uv_plain);

        auto of_q = [&](const Eigen::VectorXd& q, Eigen::VectorXd& y) { return pixelOf(m, q, c, j, y); };
        EXPECT_TRUE(jacobianMatches(label + " dq", of_q, k.q, J.dq));
        EXPECT_TRUE(jacobianMatches(label + " dbase",
                                    pixelOfBlock(m, k.q, c, j, [](Model& mm, const Eigen::VectorXd& x) { mm.base = x; }),
                                    m.base, J.dbase));
        EXPECT_TRUE(jacobianMatches(label + " ddh",
                                    pixelOfBlock(m, k.q, c, j,
                                                 [](Model& mm, const Eigen::VectorXd& x) {
                                                   for (int i = 0; i < mm.dof(); ++i)
                                                     mm.dh.row(i) = x.segment<4>(4 * i).transpose();
                                                 }),
                                    flatDh(m), J.ddh));
        EXPECT_TRUE(jacobianMatches(
            label + " dfeature",
            pixelOfBlock(m, k.q, c, j, [j](Model& mm, const Eigen::VectorXd& x) { mm.features.col(j) = x; }),
            m.features.col(j), J.dfeature));
        EXPECT_TRUE(jacobianMatches(label + " dintrinsics",
                                    pixelOfBlock(m, k.q, c, j,
                                                 [c](Model& mm, const Eigen::VectorXd& x) {
                                                   Camera& cam = mm.cameras[c];
                                                   cam.fx = x[0], cam.fy = x[1], cam.cx = x[2], cam.cy = x[3];
                                                 }),
                                    intrinsicsOf(m.cameras[c]), J.dintrinsics));
        EXPECT_TRUE(jacobianMatches(
            label + " dextrinsics",
            pixelOfBlock(m, k.q, c, j, [c](Model& mm, const Eigen::VectorXd& x) { mm.cameras[c].extrinsics = x; }),
            m.cameras[c].extrinsics, J.dextrinsics));
        EXPECT_TRUE(jacobianMatches(
            label + " ddistortion",
            pixelOfBlock(m, k.q, c, j, [c](Model& mm, const Eigen::VectorXd& x) { mm.cameras[c].distortion = x; }),
            m.cameras[c].distortion, J.ddistortion));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 100);
}

// The blocks, scattered at the Model's parameter offsets, form the Jacobian w.r.t. the whole
// parameter vector (checks the layout of toParams/fromParams and that other features and
// cameras do not influence the pixel).
TEST(ModelJacobian, FullParameterVector) {
  for (const Case& k : allCases()) {
    const Model& m = k.model;
    Workspace ws(m);
    forward(m, k.q, ws);
    for (int c = 0; c < m.numCameras(); ++c) {
      for (int j : {0, m.numFeatures() - 1}) {
        const std::string label = caseLabel(k, c, j);
        Vec2 uv;
        PixelJacobians J;
        ASSERT_TRUE(projectWithJacobians(m, ws, c, j, uv, J)) << label;
        Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2, m.numParams());
        A.middleCols<6>(Model::offsetBase()) = J.dbase;
        A.middleCols(m.offsetDh(0), 4 * m.dof()) = J.ddh;
        A.middleCols<3>(m.offsetFeature(j)) = J.dfeature;
        A.middleCols<4>(m.offsetCamera(c)) = J.dintrinsics;
        A.middleCols<6>(m.offsetCamera(c) + 4) = J.dextrinsics;
        A.middleCols<4>(m.offsetCamera(c) + 10) = J.ddistortion;
        auto of_params = [&](const Eigen::VectorXd& x, Eigen::VectorXd& y) {
          Model mm = m;
          mm.fromParams(x);
          return pixelOf(mm, k.q, c, j, y);
        };
        EXPECT_TRUE(jacobianMatches(label + " d/dparams", of_params, m.toParams(), A));
      }
    }
  }
}

// normalizedFromPixel inverts a lens: every projected feature of the distorted cases, and a grid
// over the whole image of a strong barrel lens, maps back to its ray (x, y) = (X/Z, Y/Z).
TEST(Lens, NormalizedFromPixelInvertsTheDistortion) {
  const int pairs = forEachPair([](const Case& k, const Workspace& ws, int c, int j) {
    Vec2 uv;
    Vec3 X;
    if (!projectPoint(k.model.cameras[c], ws.cTw[c], ws.p_w.col(j), uv, nullptr, nullptr, &X)) return;
    const Vec2 n = normalizedFromPixel(k.model.cameras[c], uv.x(), uv.y());
    EXPECT_LT((n - Vec2(X.x() / X.z(), X.y() / X.z())).norm(), 1e-10) << caseLabel(k, c, j);
  });
  EXPECT_GT(pairs, 100);
  Camera cam;
  cam.width = 640;
  cam.height = 480;
  cam.fx = cam.fy = 896;
  cam.cx = 319.5;
  cam.cy = 239.5;
  cam.distortion = Eigen::Vector4d(-0.2, 0.05, 0.0008, -0.0005);
  for (double x = -0.35; x <= 0.35; x += 0.05)
    for (double y = -0.27; y <= 0.27; y += 0.05) {
      Vec2 uv;
      ASSERT_TRUE(projectPoint(cam, Iso3::Identity(), Vec3(x, y, 1), uv));
      EXPECT_LT((normalizedFromPixel(cam, uv.x(), uv.y()) - Vec2(x, y)).norm(), 1e-10) << x << " " << y;
    }
}

TEST(ModelJacobian, JointJacobianOnlyAgreesAndMatches) {
  for (const Case& k : allCases()) {
    const Model& m = k.model;
    Workspace ws(m);
    forward(m, k.q, ws);
    Eigen::Matrix<double, 2, Eigen::Dynamic> dq(2, m.dof());
    for (int c = 0; c < m.numCameras(); ++c) {
      for (int j = 0; j < m.numFeatures(); ++j) {
        const std::string label = caseLabel(k, c, j);
        Vec2 uv, uv_full;
        ASSERT_TRUE(projectWithJointJacobian(m, ws, c, j, uv, dq)) << label;
        auto of_q = [&](const Eigen::VectorXd& q, Eigen::VectorXd& y) { return pixelOf(m, q, c, j, y); };
        EXPECT_TRUE(jacobianMatches(label + " projectWithJointJacobian", of_q, k.q, dq));
        PixelJacobians J;
        ASSERT_TRUE(projectWithJacobians(m, ws, c, j, uv_full, J));
        EXPECT_EQ(uv, uv_full) << label;
        EXPECT_LE((dq - J.dq).cwiseAbs().maxCoeff(), 1e-12 * (1 + J.dq.cwiseAbs().maxCoeff())) << label;
      }
    }
  }
}

// Spatial Jacobian: [v; w] where v is the velocity of the end-effector body's point that is at
// the world origin now. Numerically: that point is fixed in e, p_e = eTw(q0) * 0, and
//   f(q) = [wTe(q) p_e ; log(R_we(q) R_we(q0)^T)],   df/dq at q0 = [v; w].
// Flange Jacobian: the same with the flange origin, f(q) = [t_we(q); log(...)].
TEST(ModelJacobian, SpatialAndFlangeJacobians) {
  for (const Case& k : allCases()) {
    const Model& m = k.model;
    Workspace ws(m);
    forward(m, k.q, ws);
    const Iso3 wTe0 = endEffector(ws);
    const Vec3 p_e = wTe0.inverse() * Vec3::Zero();
    Eigen::Matrix<double, 6, Eigen::Dynamic> Js(6, m.dof()), Jf(6, m.dof());
    spatialJacobian(m, ws, Js);
    flangeJacobian(m, ws, Jf);
    auto pose_fn = [&](bool spatial) {
      return [&, spatial](const Eigen::VectorXd& q, Eigen::VectorXd& y) {
        Workspace w(m);
        forward(m, q, w);
        const Iso3& wTe = endEffector(w);
        y.resize(6);
        y.head<3>() = spatial ? Vec3(wTe * p_e) : Vec3(wTe.translation());
        y.tail<3>() = vectorFromRotation(wTe.linear() * wTe0.linear().transpose());
        return true;
      };
    };
    EXPECT_TRUE(jacobianMatches(k.name + " spatialJacobian", pose_fn(true), k.q, Js));
    EXPECT_TRUE(jacobianMatches(k.name + " flangeJacobian", pose_fn(false), k.q, Jf));
    // The two describe one rigid motion: v_flange = v_origin + w x t_we.
    const Vec3 t = wTe0.translation();
    for (int i = 0; i < m.dof(); ++i) {
      const Vec3 v0 = Js.block<3, 1>(0, i), w = Js.block<3, 1>(3, i);
      EXPECT_LE((Jf.block<3, 1>(0, i) - (v0 + w.cross(t))).norm(), 1e-12) << k.name;
    }
  }
}

// World point of a feature: d(wTe(q) F_j)/d(base) and d/d(DH) (the kinematic stage's Jacobians).
TEST(ModelJacobian, EndEffectorPointJacobians) {
  for (const Case& k : allCases()) {
    const Model& m = k.model;
    Workspace ws(m);
    forward(m, k.q, ws);
    for (int j = 0; j < m.numFeatures(); ++j) {
      const std::string label = k.name + " feature " + std::to_string(j);
      Eigen::Matrix<double, 3, 6> dbase;
      Eigen::Matrix<double, 3, Eigen::Dynamic> ddh(3, 4 * m.dof());
      endEffectorPointJacobians(m, ws, ws.p_w.col(j), dbase, ddh);
      auto point_of = [&](std::function<void(Model&, const Eigen::VectorXd&)> set) {
        return [&, set](const Eigen::VectorXd& x, Eigen::VectorXd& y) {
          Model mm = m;
          set(mm, x);
          Workspace w(mm);
          forward(mm, k.q, w);
          y = w.p_w.col(j);
          return true;
        };
      };
      EXPECT_TRUE(jacobianMatches(label + " point dbase",
                                  point_of([](Model& mm, const Eigen::VectorXd& x) { mm.base = x; }), m.base, dbase));
      EXPECT_TRUE(jacobianMatches(label + " point ddh", point_of([](Model& mm, const Eigen::VectorXd& x) {
                                    for (int i = 0; i < mm.dof(); ++i) mm.dh.row(i) = x.segment<4>(4 * i).transpose();
                                  }),
                                  flatDh(m), ddh));
    }
  }
}

// A feature behind a camera: every projection reports false and leaves its outputs untouched.
TEST(ModelJacobian, BehindTheCamera) {
  Model m = makeModel(ur5Dh(), 1, 2, 5);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  Workspace ws(m);
  forward(m, q, ws);
  // Turn the camera around: the same pose rotated by pi about its y axis looks away.
  const Iso3 cTw = poseToIso(m.cameras[0].extrinsics);
  m.cameras[0].extrinsics = isoToPose(Iso3(Eigen::AngleAxisd(M_PI, Vec3::UnitY())) * cTw);
  forward(m, q, ws);
  const Vec2 sentinel(-7, -9);
  Vec2 uv = sentinel;
  PixelJacobians J;
  J.resize(6);
  J.dq.setConstant(3.0);
  Eigen::Matrix<double, 2, Eigen::Dynamic> dq = Eigen::MatrixXd::Constant(2, 6, 5.0);
  for (int j = 0; j < 2; ++j) {
    EXPECT_FALSE(project(m, ws, 0, j, uv));
    EXPECT_FALSE(projectWithJacobians(m, ws, 0, j, uv, J));
    EXPECT_FALSE(projectWithJointJacobian(m, ws, 0, j, uv, dq));
  }
  EXPECT_EQ(uv, sentinel);
  EXPECT_TRUE((J.dq.array() == 3.0).all());
  EXPECT_TRUE((dq.array() == 5.0).all());
}

// Every detection that `ref` predicts at the joints qs, each of `others` (named) predicts too,
// at the same pixel to 1e-9 px, and none that `ref` does not; returns the pixels compared.
int expectSamePixels(const Model& ref, const std::vector<std::pair<std::string, const Model*>>& others,
                     const std::vector<Eigen::VectorXd>& qs) {
  Workspace wr(ref);
  std::vector<Workspace> wo;
  for (const auto& o : others) wo.emplace_back(*o.second);
  int compared = 0;
  for (const Eigen::VectorXd& q : qs) {
    forward(ref, q, wr);
    for (std::size_t k = 0; k < others.size(); ++k) forward(*others[k].second, q, wo[k]);
    for (int c = 0; c < ref.numCameras(); ++c)
      for (int j = 0; j < ref.numFeatures(); ++j) {
        Vec2 a, b;
        const bool seen = project(ref, wr, c, j, a);
        for (std::size_t k = 0; k < others.size(); ++k) {
          EXPECT_EQ(project(*others[k].second, wo[k], c, j, b), seen) << others[k].first << ", camera " << c;
          if (seen) {
            EXPECT_LT((b - a).norm(), 1e-9) << others[k].first << ", camera " << c << " feature " << j;
          }
        }
        compared += seen;
      }
  }
  return compared;
}

// An upside-down camera (both focal lengths negative, as a fit can leave one) turned upright
// predicts the same pixels, lens included: half a turn about the optical axis, the focal
// lengths and the tangential terms negated. A camera with one negative focal length is a
// mirror and is left as it is; so is a valid camera.
TEST(Model, AnUpsideDownCameraTurnedUprightPredictsTheSamePixels) {
  Model m = makeModel(ur5Dh(), 2, 6, 7);
  m.cameras[1].distortion << -0.2, 0.05, 0.003, -0.002;
  std::mt19937_64 rng(11);
  const std::vector<Eigen::VectorXd> qs = {randomJoints(6, 0.3, rng), randomJoints(6, 0.3, rng)};
  // the upside-down twin of each camera: the same pixels, with negative focal lengths
  Model down = m;
  for (Camera& k : down.cameras) {
    k.fx = -k.fx;
    k.fy = -k.fy;
    k.distortion.tail<2>() = -k.distortion.tail<2>();
    k.extrinsics = isoToPose(Iso3(Eigen::AngleAxisd(M_PI, Vec3::UnitZ())) * poseToIso(k.extrinsics));
  }
  Model up = down;
  for (Camera& k : up.cameras) EXPECT_TRUE(turnUpright(k));
  EXPECT_NO_THROW(up.validate());
  EXPECT_GT(expectSamePixels(m, {{"the upside-down twin", &down}, {"turned upright", &up}}, qs), 12);
  Camera mirror = m.cameras[0];
  mirror.fx = -mirror.fx;
  const Camera before = mirror;
  EXPECT_FALSE(turnUpright(mirror));
  EXPECT_EQ(mirror.extrinsics, before.extrinsics);
  EXPECT_EQ(mirror.fx, before.fx);
  Camera valid = m.cameras[0];
  EXPECT_FALSE(turnUpright(valid));
  EXPECT_EQ(valid.extrinsics, m.cameras[0].extrinsics);
}

// A model of the world's mirror image (every camera with one negative focal length, as a fit
// can end) reflected predicts the same pixels, lens included, with valid cameras. The mirror
// twin is built here from the model: every frame reflected through its xy plane (with
// S = diag(1, 1, -1), S A(q) S is the DH transform of (theta, -d, a, -alpha) at the same q), and
// camera 0's image x and camera 1's image y reflected with it. The twin predicts the model's
// pixels, and so does the twin reflected. A model with a valid camera and a mirrored one is
// left as it is.
TEST(Model, AMirroredModelReflectedPredictsTheSamePixels) {
  for (const int cams : {1, 2}) {
    Model m = makeModel(ur5Dh(), cams, 6, 17 + cams);
    m.cameras[0].distortion << -0.2, 0.05, 0.003, -0.002;
    // the mirror twin: the world reflected through every frame's xy plane, seen by cameras
    // whose image x (camera 0) or y (camera 1) is reflected with it
    const Mat3 S = Eigen::Vector3d(1, 1, -1).asDiagonal();
    Model twin = m;
    {
      Iso3 b = poseToIso(m.base);
      Iso3 r = Iso3::Identity();
      r.linear() = S * b.linear() * S;
      r.translation() = S * b.translation();
      twin.base = isoToPose(r);
    }
    for (int i = 0; i < m.dof(); ++i) {
      twin.dh(i, 1) = -m.dh(i, 1);
      twin.dh(i, 3) = -m.dh(i, 3);
    }
    twin.features = S * m.features;
    for (int c = 0; c < cams; ++c) {
      Camera& k = twin.cameras[c];
      const Mat3 C = c == 0 ? Mat3(Eigen::Vector3d(-1, 1, 1).asDiagonal()) : Mat3(Eigen::Vector3d(1, -1, 1).asDiagonal());
      const Iso3 e = poseToIso(m.cameras[c].extrinsics);
      Iso3 r = Iso3::Identity();
      r.linear() = C * e.linear() * S;
      r.translation() = C * e.translation();
      k.extrinsics = isoToPose(r);
      if (c == 0) {
        k.fx = -k.fx;
        k.distortion[3] = -k.distortion[3];
      } else {
        k.fy = -k.fy;
        k.distortion[2] = -k.distortion[2];
      }
    }
    Model back = twin;
    ASSERT_TRUE(reflectMirroredModel(back)) << cams << " cameras";
    EXPECT_NO_THROW(back.validate());
    std::mt19937_64 rng(5);
    const std::vector<Eigen::VectorXd> qs = {randomJoints(6, 0.3, rng), randomJoints(6, 0.3, rng),
                                             randomJoints(6, 0.3, rng)};
    EXPECT_GT(expectSamePixels(m, {{"the mirror twin", &twin}, {"reflected", &back}}, qs), 6 * cams);
  }
  Model mixed = makeModel(ur5Dh(), 2, 4, 3);
  mixed.cameras[1].fx = -mixed.cameras[1].fx;
  const Model before = mixed;
  EXPECT_FALSE(reflectMirroredModel(mixed));
  EXPECT_EQ(mixed.toParams(), before.toParams());
}

// ---------------------------------------------------------------------------------------------
// Independent check with Eigen's AutoDiff: the model of FORMATS.md written again, generically
// in the scalar, from the parameter vector layout of model.hpp.

template <typename T>
using M4 = Eigen::Matrix<T, 4, 4>;

template <typename T>
M4<T> poseMatrix(const T* p) {  // [t, r] -> 4x4, Rodrigues (r != 0)
  const T th = sqrt(p[3] * p[3] + p[4] * p[4] + p[5] * p[5]);
  const T kx = p[3] / th, ky = p[4] / th, kz = p[5] / th;
  Eigen::Matrix<T, 3, 3> K;
  K << T(0), -kz, ky, kz, T(0), -kx, -ky, kx, T(0);
  const Eigen::Matrix<T, 3, 3> R = Eigen::Matrix<T, 3, 3>::Identity() + sin(th) * K + (T(1) - cos(th)) * (K * K);
  M4<T> A = M4<T>::Identity();
  A.template topLeftCorner<3, 3>() = R;
  A(0, 3) = p[0], A(1, 3) = p[1], A(2, 3) = p[2];
  return A;
}

template <typename T>
M4<T> dhMatrix(const T& t, const T& d, const T& a, const T& alpha) {  // FORMATS.md's matrix
  const T ct = cos(t), st = sin(t), ca = cos(alpha), sa = sin(alpha);
  M4<T> A;
  A << ct, -st * ca, st * sa, a * ct,  //
      st, ct * ca, -ct * sa, a * st,   //
      T(0), sa, ca, d,                 //
      T(0), T(0), T(0), T(1);
  return A;
}

// Pixel of feature j in camera c, from x = [params, q].
template <typename T>
Eigen::Matrix<T, 2, 1> pixelT(const Model& shape, const std::vector<T>& x, int c, int j) {
  const int n = shape.dof(), np = shape.numParams();
  M4<T> wTe = poseMatrix(&x[0]);
  for (int i = 0; i < n; ++i) {
    const int o = shape.offsetDh(i);
    wTe = (wTe * dhMatrix<T>(x[np + i] + x[o], x[o + 1], x[o + 2], x[o + 3])).eval();
  }
  const int of = shape.offsetFeature(j), oc = shape.offsetCamera(c);
  Eigen::Matrix<T, 4, 1> F(x[of], x[of + 1], x[of + 2], T(1));
  const Eigen::Matrix<T, 4, 1> X = poseMatrix(&x[oc + 4]) * (wTe * F);
  // Brown-Conrady, as OpenCV writes it
  const T xn = X[0] / X[2], yn = X[1] / X[2], r2 = xn * xn + yn * yn;
  const T k1 = x[oc + 10], k2 = x[oc + 11], p1 = x[oc + 12], p2 = x[oc + 13];
  const T radial = T(1) + k1 * r2 + k2 * r2 * r2;
  const T xd = xn * radial + T(2) * p1 * xn * yn + p2 * (r2 + T(2) * xn * xn);
  const T yd = yn * radial + p1 * (r2 + T(2) * yn * yn) + T(2) * p2 * xn * yn;
  Eigen::Matrix<T, 2, 1> uv;
  uv << x[oc] * xd + x[oc + 2], x[oc + 1] * yd + x[oc + 3];
  return uv;
}

TEST(ModelJacobian, AgreesWithEigenAutoDiff) {
  using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
  int checked = 0;
  for (const Case& k : allCases()) {
    const Model& m = k.model;
    bool all_rotations_nonzero = m.base.tail<3>().norm() > 1e-6;
    for (const Camera& cam : m.cameras) all_rotations_nonzero &= cam.extrinsics.tail<3>().norm() > 1e-6;
    if (!all_rotations_nonzero) continue;  // the generic Rodrigues formula divides by |r|
    const int np = m.numParams(), n = m.dof();
    const Eigen::VectorXd p = m.toParams();
    std::vector<AD> x(np + n);
    for (int i = 0; i < np + n; ++i)
      x[i] = AD(i < np ? p[i] : k.q[i - np], np + n, i);  // value, derivative size, index
    Workspace ws(m);
    forward(m, k.q, ws);
    for (int c = 0; c < m.numCameras(); ++c) {
      for (int j = 0; j < m.numFeatures(); ++j) {
        const std::string label = caseLabel(k, c, j);
        const Eigen::Matrix<AD, 2, 1> uvT = pixelT(m, x, c, j);
        Eigen::MatrixXd D(2, np + n);
        D.row(0) = uvT[0].derivatives().transpose();
        D.row(1) = uvT[1].derivatives().transpose();
        Vec2 uv;
        PixelJacobians J;
        ASSERT_TRUE(projectWithJacobians(m, ws, c, j, uv, J)) << label;
        EXPECT_NEAR(uv[0], uvT[0].value(), 1e-9) << label;
        EXPECT_NEAR(uv[1], uvT[1].value(), 1e-9) << label;
        Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2, np + n);
        A.middleCols<6>(0) = J.dbase;
        A.middleCols(m.offsetDh(0), 4 * n) = J.ddh;
        A.middleCols<3>(m.offsetFeature(j)) = J.dfeature;
        A.middleCols<4>(m.offsetCamera(c)) = J.dintrinsics;
        A.middleCols<6>(m.offsetCamera(c) + 4) = J.dextrinsics;
        A.middleCols<4>(m.offsetCamera(c) + 10) = J.ddistortion;
        A.rightCols(n) = J.dq;
        // Both sides are exact derivatives evaluated in double: they differ by rounding only,
        // relative to the largest entry of each row (pixels per unit, ~1e3).
        for (int r = 0; r < 2; ++r) {
          const double scale = D.row(r).cwiseAbs().maxCoeff();
          const double worst = (A.row(r) - D.row(r)).cwiseAbs().maxCoeff();
          EXPECT_LE(worst, 1e-10 * scale) << label << " row " << r << "\nanalytic " << A.row(r) << "\nautodiff "
                                          << D.row(r);
        }
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 80);
}

}  // namespace
}  // namespace dvs::test
