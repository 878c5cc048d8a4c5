// Pictures for people: a camera image with its detected corners and their feature numbers.
#pragma once

#include <string>
#include <vector>

#include "dvs/world.hpp"

namespace dvs::sim {

/// Writes `img` as a PNG at `path` (atomically) with the observations of camera `camera`
/// drawn as small circles labelled with their feature index. Observations of other cameras
/// are skipped. Throws std::runtime_error naming the path when it cannot be written.
void writeAnnotatedPng(const std::string& path, const Image& img, const std::vector<Observation>& obs, int camera);

}  // namespace dvs::sim
