// Helpers that several of the initialisation's sources (init_*.cpp) share; internal to them.
#pragma once

#include <cmath>
#include <string>

#include "dvs/geometry.hpp"

namespace dvs::init::detail {

/// Sets *why (when given) to `reason` and returns false: `return fail(why, "...");`.
inline bool fail(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}

/// A unit vector perpendicular to the unit vector z: the x axis (the y axis when z is within
/// about 25 degrees of x) with its component along z removed.
inline Vec3 perpendicularTo(const Vec3& z) {
  const Vec3 any = std::abs(z.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  return (any - any.dot(z) * z).normalized();
}

}  // namespace dvs::init::detail
