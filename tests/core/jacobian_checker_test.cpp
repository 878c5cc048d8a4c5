// The Jacobian checker passes a correct Jacobian and fails every kind of wrong one.
#include "jacobian_checker.hpp"

#include <gtest/gtest.h>

#include "test_models.hpp"

namespace dvs::test {
namespace {

// f(x) = [sin(x0) x1, exp(0.3 x1 x2), x0^2 + x2^3, 1000 x0 / (2 + x2)] (a scaled entry, like pixels).
bool smooth(const Eigen::VectorXd& x, Eigen::VectorXd& y) {
  y.resize(4);
  y << std::sin(x[0]) * x[1], std::exp(0.3 * x[1] * x[2]), x[0] * x[0] + x[2] * x[2] * x[2], 1000 * x[0] / (2 + x[2]);
  return true;
}

Eigen::MatrixXd smoothJacobian(const Eigen::VectorXd& x) {
  Eigen::MatrixXd J(4, 3);
  const double e = std::exp(0.3 * x[1] * x[2]);
  J << std::cos(x[0]) * x[1], std::sin(x[0]), 0,  //
      0, 0.3 * x[2] * e, 0.3 * x[1] * e,          //
      2 * x[0], 0, 3 * x[2] * x[2],               //
      1000 / (2 + x[2]), 0, -1000 * x[0] / ((2 + x[2]) * (2 + x[2]));
  return J;
}

const Eigen::Vector3d kX(0.7, -1.3, 0.4);

TEST(JacobianChecker, PassesCorrectJacobian) {
  const JacobianCheckResult r = checkJacobian(smooth, kX, smoothJacobian(kX));
  EXPECT_TRUE(r.ok) << r.report("smooth");
  EXPECT_LT(r.max_relative_error, 1e-6);
  EXPECT_TRUE(r.error.empty());
}

TEST(JacobianChecker, FailsOnOneEntryPerturbedRelatively) {
  // A relative error of 1e-4 in one entry (well above the 1e-6 tolerance) is caught, and the
  // report names that entry.
  Eigen::MatrixXd J = smoothJacobian(kX);
  J(3, 2) *= 1 + 1e-4;
  const JacobianCheckResult r = checkJacobian(smooth, kX, J);
  EXPECT_FALSE(r.ok) << r.report("perturbed");
  EXPECT_EQ(r.row, 3);
  EXPECT_EQ(r.col, 2);
  EXPECT_NEAR(r.relative_error, 1e-4, 1e-5);
}

TEST(JacobianChecker, FailsOnAWrongZeroEntry) {
  // An entry that must be zero but is 1e-3 (small next to the 1000-scale entries) is caught.
  Eigen::MatrixXd J = smoothJacobian(kX);
  J(0, 2) = 1e-3;
  const JacobianCheckResult r = checkJacobian(smooth, kX, J);
  EXPECT_FALSE(r.ok) << r.report("wrong zero");
  EXPECT_EQ(r.row, 0);
  EXPECT_EQ(r.col, 2);
}

TEST(JacobianChecker, FailsOnSignFlipAndSwappedColumns) {
  Eigen::MatrixXd J = smoothJacobian(kX);
  J.col(1) = -J.col(1);
  EXPECT_FALSE(checkJacobian(smooth, kX, J).ok);
  J = smoothJacobian(kX);
  J.col(0).swap(J.col(2));
  EXPECT_FALSE(checkJacobian(smooth, kX, J).ok);
}

TEST(JacobianChecker, FailsOnWrongShapeAndUndefinedFunction) {
  const JacobianCheckResult shape = checkJacobian(smooth, kX, smoothJacobian(kX).transpose());
  EXPECT_FALSE(shape.ok);
  EXPECT_NE(shape.error.find("4 x 3"), std::string::npos) << shape.error;
  auto undefined = [](const Eigen::VectorXd& x, Eigen::VectorXd& y) {
    y = x;
    return x[0] < 0.7;  // undefined just right of the point
  };
  const JacobianCheckResult u = checkJacobian(undefined, kX, Eigen::MatrixXd::Identity(3, 3));
  EXPECT_FALSE(u.ok);
  EXPECT_FALSE(u.error.empty());
  Eigen::MatrixXd nan = smoothJacobian(kX);
  nan(1, 1) = std::nan("");
  EXPECT_FALSE(checkJacobian(smooth, kX, nan).ok);
}

// The same on a real pixel Jacobian of the model: a transposed 3x3 block inside d(uv)/d(base)
// is not a shape error but a wrong Jacobian, and is caught; so is a sign flip of the alpha column.
TEST(JacobianChecker, CatchesErrorsInModelJacobians) {
  const Model m0 = makeModel(ur5Dh(), 1, 3, 7);
  Eigen::VectorXd q(6);
  q << 0.3, -1.1, 1.4, -0.6, 0.9, 0.2;
  Workspace ws(m0);
  forward(m0, q, ws);
  Vec2 uv;
  PixelJacobians J;
  ASSERT_TRUE(projectWithJacobians(m0, ws, 0, 1, uv, J));

  auto of_base = [&](const Eigen::VectorXd& b, Eigen::VectorXd& y) {
    Model m = m0;
    m.base = b;
    Workspace w(m);
    forward(m, q, w);
    Vec2 p;
    if (!project(m, w, 0, 1, p)) return false;
    y = p;
    return true;
  };
  const Eigen::VectorXd base = m0.base;
  ASSERT_TRUE(jacobianMatches("dbase", of_base, base, J.dbase));

  // Treat the 2x6 block as [2x3 | 2x3] and transpose the 2x2 leading part of the rotation block.
  Eigen::MatrixXd wrong = J.dbase;
  std::swap(wrong(0, 4), wrong(1, 3));
  EXPECT_FALSE(jacobianMatches("dbase with swapped entries", of_base, base, wrong));

  // Rotation block computed without the left Jacobian (a classic mistake): wrong away from r = 0.
  wrong = J.dbase;
  wrong.rightCols<3>() = J.dbase.rightCols<3>() * leftJacobianSO3(base.tail<3>()).inverse();
  EXPECT_FALSE(jacobianMatches("dbase without Jl", of_base, base, wrong));

  auto of_q = [&](const Eigen::VectorXd& qq, Eigen::VectorXd& y) {
    Workspace w(m0);
    forward(m0, qq, w);
    Vec2 p;
    if (!project(m0, w, 0, 1, p)) return false;
    y = p;
    return true;
  };
  ASSERT_TRUE(jacobianMatches("dq", of_q, q, J.dq));
  wrong = J.dq;
  wrong.col(4) = -wrong.col(4);
  EXPECT_FALSE(jacobianMatches("dq with a sign flip", of_q, q, wrong));
  wrong = J.dq;
  wrong(1, 2) *= 1 + 2e-5;
  EXPECT_FALSE(jacobianMatches("dq with one entry off by 2e-5", of_q, q, wrong));
}

}  // namespace
}  // namespace dvs::test
