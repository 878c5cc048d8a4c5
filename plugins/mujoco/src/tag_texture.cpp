#include "tag_texture.hpp"

#include <cmath>
#include <stdexcept>
#include <vector>

#include "dvs_apriltag/apriltag_detector.hpp"

namespace dvs::sim {

namespace {

// Direction from the cube centre through texel (col, row) of cube-map face f (OpenGL cube
// map convention, which MuJoCo's cube textures follow; measured by the corner test).
Vec3 texelDirection(int f, double s, double t) {
  const double sc = 2 * s - 1, tc = 2 * t - 1;
  switch (f) {
    case 0: return {1, -tc, -sc};
    case 1: return {-1, -tc, sc};
    case 2: return {sc, 1, tc};
    case 3: return {sc, -1, -tc};
    case 4: return {sc, -tc, 1};
    default: return {-sc, -tc, -1};
  }
}

}  // namespace

void drawMarkerTexture(const MarkerSpec& marker, int size, std::uint8_t* rgb) {
  const std::size_t face_bytes = static_cast<std::size_t>(size) * size * 3;
  std::fill(rgb, rgb + 6 * face_bytes, 255);
  struct Tag {
    Vec3 n, right, up;
    std::vector<std::uint8_t> bits;
    int total = 0, border = 0;
  };
  std::vector<Tag> tags(marker.ids.size());
  for (std::size_t k = 0; k < tags.size(); ++k) {
    markerFaceAxes(marker.faces[k], tags[k].n, tags[k].right, tags[k].up);
    tags[k].bits = apriltag::tag36h11Bitmap(marker.ids[k], tags[k].total, tags[k].border);
  }
  const double half = marker.cube_size / 2;
  for (int f = 0; f < 6; ++f) {
    for (int row = 0; row < size; ++row) {
      for (int col = 0; col < size; ++col) {
        const Vec3 dir = texelDirection(f, (col + 0.5) / size, (row + 0.5) / size);
        const Vec3 p = dir * half;  // point on the face, cube frame
        for (const Tag& tg : tags) {
          if (p.dot(tg.n) < half * 0.999) continue;
          // tag coordinates: x right, y down from the tag's top-left, in cells of the bitmap
          const double cell = marker.tag_size / tg.border;
          const double x = p.dot(tg.right) / cell + tg.total / 2.0;
          const double y = -p.dot(tg.up) / cell + tg.total / 2.0;
          const int cx = static_cast<int>(std::floor(x)), cy = static_cast<int>(std::floor(y));
          std::uint8_t v = 255;
          if (cx >= 0 && cy >= 0 && cx < tg.total && cy < tg.total) v = tg.bits[cy * tg.total + cx];
          std::uint8_t* px = rgb + f * face_bytes + (static_cast<std::size_t>(row) * size + col) * 3;
          px[0] = px[1] = px[2] = v;
        }
      }
    }
  }
}

double drawnTagSize(const MarkerSpec& marker, int size) {
  // texel centres at (j + 1/2) t from the face's centre; the black ones are those within
  // tag_size / 2 of it (drawMarkerTexture), and the edge is the outer boundary of the last
  const double t = marker.cube_size / size, h = marker.tag_size / 2;
  const double black = std::ceil(h / t - 0.5);
  return 2 * black * t;
}

}  // namespace dvs::sim
