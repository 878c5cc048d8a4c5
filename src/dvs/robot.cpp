#include "dvs/robot.hpp"

#include <sys/stat.h>

#include "dvs/yaml_util.hpp"

namespace dvs {
namespace {

constexpr double kDeg = kRadPerDeg;

bool isFile(const std::string& p) {
  struct stat st {};
  return !p.empty() && ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

}  // namespace

RobotDescription parseRobot(const YAML::Node& node, const std::string& file) {
  using namespace yaml;
  const Ctx top{file, ""};
  requireMap(top, node, {"name", "source", "base", "flange_radius", "links"});
  RobotDescription r;
  r.name = asName(top.key("name"), required(top, node, "name"));
  r.source = optString(top, node, "source", "");
  if (node["base"]) {
    const Eigen::VectorXd b = asVector(top.key("base"), node["base"], 6);
    r.base.head<3>() = b.head<3>();
    // the file gives the mount orientation as XYZ Euler angles in degrees (easier to write)
    const Mat3 R = (Eigen::AngleAxisd(b[3] * kDeg, Vec3::UnitX()) * Eigen::AngleAxisd(b[4] * kDeg, Vec3::UnitY()) *
                    Eigen::AngleAxisd(b[5] * kDeg, Vec3::UnitZ()))
                       .toRotationMatrix();
    r.base.tail<3>() = vectorFromRotation(R);
  }
  r.flange_radius = optDouble(top, node, "flange_radius", 0.04);
  const Ctx lc = top.key("links");
  const YAML::Node links = required(top, node, "links");
  if (!links.IsSequence() || links.size() == 0) fail(lc, links, "expected a non-empty list of links for 'links'");
  const int n = static_cast<int>(links.size());
  r.dh_nominal.resize(n, 4);
  r.dh_deviation = DhTable::Zero(n, 4);
  r.lower.resize(n);
  r.upper.resize(n);
  r.max_velocity.resize(n);
  r.home.resize(n);
  r.link_radius.resize(n);
  for (int i = 0; i < n; ++i) {
    const Ctx c = lc.index(i);
    const YAML::Node l = links[i];
    requireMap(c, l,
               {"d", "a", "alpha_deg", "theta_offset_deg", "lower_deg", "upper_deg", "max_velocity_deg", "home_deg",
                "radius", "deviation", "name"});
    r.dh_nominal(i, 0) = optDouble(c, l, "theta_offset_deg", 0.0) * kDeg;
    r.dh_nominal(i, 1) = asDouble(c.key("d"), required(c, l, "d"));
    r.dh_nominal(i, 2) = asDouble(c.key("a"), required(c, l, "a"));
    r.dh_nominal(i, 3) = asDouble(c.key("alpha_deg"), required(c, l, "alpha_deg")) * kDeg;
    r.lower[i] = asDouble(c.key("lower_deg"), required(c, l, "lower_deg")) * kDeg;
    r.upper[i] = asDouble(c.key("upper_deg"), required(c, l, "upper_deg")) * kDeg;
    if (!(r.lower[i] < r.upper[i])) fail(c, l, "'" + c.path + "': lower_deg must be below upper_deg");
    r.max_velocity[i] = optDouble(c, l, "max_velocity_deg", 180.0) * kDeg;
    if (!(r.max_velocity[i] > 0)) fail(c, l, "'" + c.key("max_velocity_deg").path + "' must be positive");
    r.home[i] = optDouble(c, l, "home_deg", 0.0) * kDeg;
    if (r.home[i] < r.lower[i] || r.home[i] > r.upper[i])
      fail(c, l["home_deg"] ? l["home_deg"] : l, "'" + c.key("home_deg").path + "' is outside the joint limits");
    r.link_radius[i] = optDouble(c, l, "radius", 0.04);
    if (!(r.link_radius[i] > 0)) fail(c, l, "'" + c.key("radius").path + "' must be positive");
    if (l["deviation"]) {
      const Ctx dc = c.key("deviation");
      const YAML::Node dv = l["deviation"];
      requireMap(dc, dv, {"theta_offset_deg", "d", "a", "alpha_deg"});
      r.dh_deviation(i, 0) = optDouble(dc, dv, "theta_offset_deg", 0.0) * kDeg;
      r.dh_deviation(i, 1) = optDouble(dc, dv, "d", 0.0);
      r.dh_deviation(i, 2) = optDouble(dc, dv, "a", 0.0);
      r.dh_deviation(i, 3) = optDouble(dc, dv, "alpha_deg", 0.0) * kDeg;
    }
  }
  return r;
}

RobotDescription loadRobot(const std::string& path) { return parseRobot(yaml::loadFile(path), path); }

std::vector<std::string> robotPathCandidates(const std::string& ref, const std::string& scenarios_dir) {
  std::vector<std::string> candidates;
  if (ref.empty()) return candidates;
  const bool has_ext = ref.size() > 5 && ref.compare(ref.size() - 5, 5, ".yaml") == 0;
  if (ref[0] == '/') {
    candidates.push_back(ref);
    if (!has_ext) candidates.push_back(ref + ".yaml");
  } else {
    // a bare name is a robot under robots/; anything with a folder is relative to scenarios_dir
    if (ref.find('/') == std::string::npos) {
      candidates.push_back(scenarios_dir + "/robots/" + ref + (has_ext ? "" : ".yaml"));
    } else {
      candidates.push_back(scenarios_dir + "/" + ref);
      if (!has_ext) candidates.push_back(scenarios_dir + "/" + ref + ".yaml");
    }
  }
  return candidates;
}

std::string resolveRobotPath(const std::string& ref, const std::string& scenarios_dir) {
  for (const auto& c : robotPathCandidates(ref, scenarios_dir))
    if (isFile(c)) return c;
  return "";
}

}  // namespace dvs
