// Robot descriptions as data (scenarios/robots/NAME.yaml): the published (nominal, datasheet)
// DH table, the true robot's small per-link deviations from it, joint limits, maximum joint
// velocities, home configuration, simple link geometry and the mount pose in the world.
//
// File schema (angles in degrees, lengths in metres; every key is checked):
//   name: ur5
//   source: "ros-industrial ur_kin"          # optional, where the table comes from
//   base: [x, y, z, rx_deg, ry_deg, rz_deg]  # mount pose wTb (optional, default identity)
//   flange_radius: 0.04                      # optional, radius of the last link's geometry
//   links:                                   # one entry per joint, base to flange
//     - {d: 0.089159, a: 0, alpha_deg: 90, theta_offset_deg: 0,     # nominal standard DH
//        lower_deg: -360, upper_deg: 360, max_velocity_deg: 180, home_deg: 0,
//        radius: 0.06,                                             # capsule radius
//        deviation: {d: 0.002, a: -0.001, alpha_deg: 0.2, theta_offset_deg: -0.1}}  # optional
// The true DH row is nominal + deviation. Rows are [theta_offset, d, a, alpha] (radians,
// metres) as in FORMATS.md.
#pragma once

#include <string>
#include <vector>

#include "dvs/geometry.hpp"

namespace YAML {
class Node;
}

namespace dvs {

using DhTable = Eigen::Matrix<double, Eigen::Dynamic, 4>;

/// Where a description converted from a URDF came from (urdf.hpp); empty for a DH table.
struct UrdfSource {
  std::string path;                 ///< the URDF file
  std::string flange;               ///< the link the marker is mounted on
  std::vector<std::string> joints;  ///< the chain's moving joints, base to flange (DH joints 1..n)
  std::string context;              ///< "SCENARIO:LINE: key" of the reference, for messages
  bool empty() const { return path.empty(); }
};

struct RobotDescription {
  std::string name;
  std::string source;            ///< provenance of the nominal table
  DhTable dh_nominal;            ///< datasheet DH, rows [theta_offset, d, a, alpha]
  DhTable dh_deviation;          ///< true - nominal, same layout
  Eigen::VectorXd lower, upper;  ///< joint limits (radians)
  Eigen::VectorXd max_velocity;  ///< radians per second
  Eigen::VectorXd home;          ///< radians
  Eigen::VectorXd link_radius;   ///< capsule radius of link i (metres)
  double flange_radius = 0.04;   ///< radius of the flange disc (metres)
  Vec6 base = Vec6::Zero();      ///< mount pose wTb as [t, r] (metres, rotation vector)
  UrdfSource urdf;               ///< set when converted from a URDF (urdf.hpp)

  int dof() const { return static_cast<int>(dh_nominal.rows()); }
  /// The true robot's DH table: nominal + deviation.
  DhTable dhTrue() const { return dh_nominal + dh_deviation; }
};

/// Parses a robot description from a YAML node of `file` (for error messages).
/// Throws FormatError "FILE:LINE: ..." naming the key at fault.
RobotDescription parseRobot(const YAML::Node& node, const std::string& file);

/// Loads scenarios/robots/NAME.yaml or any path. Throws FormatError.
RobotDescription loadRobot(const std::string& path);

/// Resolves a robot reference from a scenario: a path (absolute, or relative to
/// `scenarios_dir` when it contains a "/", with or without ".yaml"), or a bare name looked up as
/// scenarios_dir/robots/NAME.yaml. Returns "" when nothing matches.
std::string resolveRobotPath(const std::string& ref, const std::string& scenarios_dir);
/// The paths resolveRobotPath tries for `ref`, in order.
std::vector<std::string> robotPathCandidates(const std::string& ref, const std::string& scenarios_dir);

}  // namespace dvs
