// A robot from its URDF: the serial chain from the root link to a named flange link becomes a
// standard DH description (robot.hpp), so the simulated world, the true model and the
// calibrated baseline's nominal kinematics all come from the same file.
//
// URDF joint i moves its child by  parentTchild(q) = origin(xyz, rpy) * Rot(axis, q),  with
// R(rpy) = Rz(yaw) Ry(pitch) Rx(roll); fixed joints are folded into the next origin. Joints
// other than revolute, continuous and fixed are refused.
//
// The DH frames (FORMATS.md, standard DH) are built from the joint axes at q = 0 as lines:
// z_{i-1} along joint i's axis, x_i along the common normal of z_{i-1} and z_i (for parallel
// axes: through the previous origin; for collinear ones: x_{i-1}), frame 0 on joint 1's axis
// nearest the root origin with x_0 the root x made perpendicular. The last DH frame is the
// flange link's frame itself, so the flange's z axis must lie along the last joint's axis
// (as on UR's tool0 or Franka's link8). The base pose is wTroot * rootT0.
// The conversion checks itself: DH and URDF forward kinematics must agree to 1e-9 m at a few
// configurations, else std::logic_error.
#pragma once

#include <string>

#include "dvs/robot.hpp"

namespace dvs {

/// Reads `path` and converts the chain root -> `flange` (a link name). `context` ("FILE:LINE:
/// key" of the reference, for messages) prefixes every error. Joint limits come from the URDF
/// (continuous joints: +-2 pi; velocity limit: <limit velocity>, else 1 rad/s); home is q = 0
/// clamped into the limits; no deviation (the true robot is the file's). The returned
/// description's `urdf` says where it came from (path, flange, the chain's joint names).
/// Throws FormatError: malformed XML ("PATH:LINE: ..."), no such link, a joint type that is not
/// supported, a flange whose z axis is not along the last joint axis, a chain without joints.
RobotDescription robotFromUrdf(const std::string& path, const std::string& flange, const std::string& context);

}  // namespace dvs
