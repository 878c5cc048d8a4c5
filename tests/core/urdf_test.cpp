// A robot from its URDF (urdf.hpp): the shipped arm6.urdf has the UR5's link lengths laid
// out the way ur_description does, so its DH conversion must move the flange exactly as the
// published ur_kin DH table does, up to one fixed base transform; bad files are named.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "dvs/formats.hpp"
#include "dvs/robot.hpp"
#include "dvs/urdf.hpp"
#include "test_models.hpp"
#include "test_paths.hpp"

namespace fs = std::filesystem;

namespace dvs::test {
namespace {

const std::string kArm6 = std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/robots/arm6.urdf";

Iso3 dhForward(const Vec6& base, const DhTable& dh, const Eigen::VectorXd& q) {
  Iso3 T = poseToIso(base);
  for (int i = 0; i < dh.rows(); ++i) T = T * dhTransform(q[i] + dh(i, 0), dh(i, 1), dh(i, 2), dh(i, 3));
  return T;
}

TEST(Urdf, Arm6MovesLikeTheUr5DhTable) {
  const RobotDescription r = robotFromUrdf(kArm6, "tool0", "");
  ASSERT_EQ(r.dof(), 6);
  EXPECT_EQ(r.urdf.joints.front(), "shoulder_pan");
  EXPECT_EQ(r.urdf.joints.back(), "wrist_3");
  EXPECT_NEAR(r.upper[2], 3.1416, 1e-12);
  EXPECT_NEAR(r.max_velocity[5], 3.2, 1e-12);
  const DhTable ur5 = ur5Dh();  // ur_kin's table (test_models.hpp)
  std::mt19937_64 rng(3);
  const Eigen::VectorXd q0 = Eigen::VectorXd::Zero(6);
  const Iso3 M = dhForward(Vec6::Zero(), ur5, q0) * dhForward(r.base, r.dh_nominal, q0).inverse();
  double worst = 0;
  for (int k = 0; k < 20; ++k) {
    const Eigen::VectorXd q = randomJoints(6, 3.0, rng);
    const Iso3 a = dhForward(Vec6::Zero(), ur5, q), b = M * dhForward(r.base, r.dh_nominal, q);
    worst = std::max(worst, (a.translation() - b.translation()).norm() + (a.linear() - b.linear()).norm());
  }
  EXPECT_LT(worst, 1e-9) << "the converted table and ur_kin's differ by more than a fixed base transform";
  // |a| and |d| of the converted table are the UR5's lengths (signs and order may differ)
  std::vector<double> lengths;
  for (int i = 0; i < 6; ++i)
    for (int c : {1, 2})
      if (std::abs(r.dh_nominal(i, c)) > 1e-9) lengths.push_back(std::abs(r.dh_nominal(i, c)));
  std::sort(lengths.begin(), lengths.end());
  const std::vector<double> expect{0.0823, 0.089159, 0.09465, 0.10915, 0.39225, 0.425};
  ASSERT_EQ(lengths.size(), expect.size());
  for (std::size_t i = 0; i < expect.size(); ++i) EXPECT_NEAR(lengths[i], expect[i], 1e-9);
}

class UrdfBad : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(DVS_BINARY_DIR) / "test_scratch" / "urdf";
    fs::create_directories(dir_);
    std::ifstream in(kArm6);
    std::stringstream b;
    b << in.rdbuf();
    arm6_ = b.str();
  }
  /// The message robotFromUrdf gives for arm6.urdf with `from` replaced by `to`.
  std::string error(const std::string& from, const std::string& to, const std::string& flange = "tool0") {
    std::string text = arm6_;
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    const std::string p = (dir_ / "bad.urdf").string();
    std::ofstream(p) << text;
    try {
      robotFromUrdf(p, flange, "sc.yaml:4: world.robot.urdf");
    } catch (const FormatError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
  std::string arm6_;
};

TEST_F(UrdfBad, NamesTheKeyTheFileAndTheLine) {
  std::string e = error("</robot>", "");
  EXPECT_NE(e.find("sc.yaml:4: world.robot.urdf: "), std::string::npos) << e;
  EXPECT_NE(e.find("bad.urdf:"), std::string::npos) << e;
  EXPECT_NE(e.find("is never closed"), std::string::npos) << e;
  e = error("<joint name=\"elbow\" type=\"revolute\">", "<joint name=\"elbow\" type=\"prismatic\">");
  EXPECT_NE(e.find("joint 'elbow' is of type 'prismatic'"), std::string::npos) << e;
  EXPECT_NE(e.find("bad.urdf:28:"), std::string::npos) << e;
  e = error("<robot", "<robot", "tool9");
  EXPECT_NE(e.find("no link named 'tool9' for the flange"), std::string::npos) << e;
  e = error("rpy=\"-1.5707963267948966 0 0\"", "rpy=\"0 0 0\"");
  EXPECT_NE(e.find("must have its z axis along the last joint's axis ('wrist_3')"), std::string::npos) << e;
  e = error("<origin xyz=\"0 -0.1197 0.425\"", "<origin xyz=\"0 -0.1197 zero\"");
  EXPECT_NE(e.find("expected three numbers"), std::string::npos) << e;
  e = error("lower=\"-3.1416\" ", "");
  EXPECT_NE(e.find("revolute joint 'elbow' needs <limit lower=.. upper=..>"), std::string::npos) << e;
  EXPECT_THROW(robotFromUrdf((dir_ / "none.urdf").string(), "tool0", ""), FormatError);
}

}  // namespace
}  // namespace dvs::test
