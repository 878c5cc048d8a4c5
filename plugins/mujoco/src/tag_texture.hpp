// Internal: writes AprilTag bitmaps into a MuJoCo cube texture and states where they land.
#pragma once

#include <cstdint>
#include <string>

#include "dvs/geometry.hpp"
#include "dvs/scenario.hpp"

namespace dvs::sim {

/// Fills a cube texture of six size x size faces (MuJoCo order: +x, -x, +y, -y, +z, -z;
/// rows as MuJoCo stores them) with white, and draws tag ids[k] on faces[k], its black
/// border square tag_size wide on a face cube_size wide. rgb has 6 * size * size * 3 bytes.
void drawMarkerTexture(const MarkerSpec& marker, int size, std::uint8_t* rgb);

}  // namespace dvs::sim
