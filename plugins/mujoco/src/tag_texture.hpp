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

/// The black square's width as drawMarkerTexture draws it on faces of `size` texels: a texel is
/// black or white by its centre, so the square's edge falls on the texel boundary nearest
/// tag_size / 2 from the face's centre (0.075 m on a 0.09 m cube of 256 texels is drawn
/// 0.0752 m wide, 0.31% larger). The world's true model places the corners there.
double drawnTagSize(const MarkerSpec& marker, int size);

}  // namespace dvs::sim
