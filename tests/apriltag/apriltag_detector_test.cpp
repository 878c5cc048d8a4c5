// The AprilTag detector on drawn images: corner positions in the dataset pixel convention,
// corner order, unknown and duplicated ids, other tag families than tag36h11.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "dvs_apriltag/apriltag_detector.hpp"

namespace dvs::apriltag {
namespace {

// Draws tag `id` axis-aligned into a white image as a camera would see it: each pixel gets
// the area average of the bitmap over its square (8 x 8 supersampling), pixel k covering
// [k, k+1]. The bitmap's top-left corner is at (x0, y0) in those pixel-edge coordinates,
// `cell` pixels per bitmap cell. Returns the black-border square in the same coordinates.
struct Drawn {
  double left, top, right, bottom;
};
Drawn drawTag(Image& img, int id, double x0, double y0, double cell, const std::string& family = "tag36h11") {
  int total = 0, border = 0;
  const std::vector<std::uint8_t> bits = tagBitmap(family, id, total, border);
  const int ss = 8;
  const int c0 = static_cast<int>(std::floor(x0)), r0 = static_cast<int>(std::floor(y0));
  const int n = static_cast<int>(std::ceil(total * cell)) + 2;
  for (int r = r0; r < r0 + n; ++r)
    for (int c = c0; c < c0 + n; ++c) {
      double sum = 0;
      for (int i = 0; i < ss; ++i)
        for (int j = 0; j < ss; ++j) {
          const double x = (c + (j + 0.5) / ss - x0) / cell, y = (r + (i + 0.5) / ss - y0) / cell;
          const int bx = static_cast<int>(std::floor(x)), by = static_cast<int>(std::floor(y));
          sum += (bx >= 0 && by >= 0 && bx < total && by < total) ? bits[by * total + bx] : 255;
        }
      std::uint8_t* p = &img.rgb[(static_cast<std::size_t>(r) * img.width + c) * 3];
      p[0] = p[1] = p[2] = static_cast<std::uint8_t>(std::lround(sum / (ss * ss)));
    }
  const double off = (total - border) / 2 * cell;
  return {x0 + off, y0 + off, x0 + off + border * cell, y0 + off + border * cell};
}

Image white(int w, int h) {
  Image img;
  img.width = w;
  img.height = h;
  img.rgb.assign(static_cast<std::size_t>(w) * h * 3, 255);
  return img;
}

std::map<int, Observation> byFeature(const std::vector<Observation>& obs) {
  std::map<int, Observation> m;
  for (const auto& o : obs) m[o.feature] = o;
  return m;
}

TEST(Tag36h11, BitmapHasBlackBorderAndWhiteRing) {
  int total = 0, border = 0;
  const auto bits = tag36h11Bitmap(0, total, border);
  ASSERT_EQ(total, 10);
  ASSERT_EQ(border, 8);
  for (int i = 0; i < total; ++i) {
    EXPECT_EQ(bits[i], 255);                        // outer white ring
    EXPECT_EQ(bits[(total - 1) * total + i], 255);
    if (i >= 1 && i <= 8) {
      EXPECT_EQ(bits[1 * total + i], 0);            // black border square
      EXPECT_EQ(bits[8 * total + i], 0);
      EXPECT_EQ(bits[i * total + 1], 0);
    }
  }
  int t2, b2;
  EXPECT_NE(tag36h11Bitmap(1, t2, b2), bits);
  EXPECT_THROW(tag36h11Bitmap(587, t2, b2), std::invalid_argument);
  EXPECT_THROW(tag36h11Bitmap(-1, t2, b2), std::invalid_argument);
}

TEST(AprilTagDetector, CornersInDatasetConventionAndOrder) {
  // Tags at many sub-pixel positions and sizes: every corner within the detector's accuracy
  // and, over all of them, no bias (a half-pixel convention error would show as 0.5 px).
  AprilTagDetector det({17, 5});
  double sum_du = 0, sum_dv = 0, worst = 0;
  int n = 0;
  for (int k = 0; k < 10; ++k) {
    Image img = white(640, 480);
    const Drawn a = drawTag(img, 5, 100 + 0.13 * k, 80 + 0.071 * k, 7.6 - 0.2 * k);  // tag index 1
    const Drawn b = drawTag(img, 17, 400 + 0.29 * k, 250 + 0.11 * k, 5.3 + 0.1 * k);  // tag index 0
    const auto obs = det.detect(img, 3);
    ASSERT_EQ(obs.size(), 8u);
    for (const auto& o : obs) EXPECT_EQ(o.camera, 3);
    const auto f = byFeature(obs);
    // A point at x in pixel-edge coordinates (pixel k spans [k, k+1], libapriltag's and
    // OpenGL's convention) is x - 0.5 in the dataset convention, where pixel k is centred on
    // k. Corner order: bitmap bottom-left, bottom-right, top-right, top-left.
    for (const auto& [tag, d] : {std::pair<int, Drawn>{1, a}, {0, b}}) {
      const double l = d.left - 0.5, r = d.right - 0.5, t = d.top - 0.5, btm = d.bottom - 0.5;
      const double expected[4][2] = {{l, btm}, {r, btm}, {r, t}, {l, t}};
      for (int c = 0; c < 4; ++c) {
        SCOPED_TRACE("tag " + std::to_string(tag) + " corner " + std::to_string(c) + " k " + std::to_string(k));
        ASSERT_TRUE(f.count(4 * tag + c));
        const double du = f.at(4 * tag + c).u - expected[c][0], dv = f.at(4 * tag + c).v - expected[c][1];
        EXPECT_LT(std::hypot(du, dv), 0.4);
        worst = std::max(worst, std::hypot(du, dv));
        sum_du += du;
        sum_dv += dv;
        ++n;
      }
    }
  }
  // measured: -0.06 px in u and v on these area-sampled drawings (the detector's own small
  // bias on very sharp edges; on MuJoCo renders it is below 0.03 px, see tests/mujoco)
  EXPECT_LT(std::abs(sum_du / n), 0.1) << "mean signed u error";
  EXPECT_LT(std::abs(sum_dv / n), 0.1) << "mean signed v error";
  std::printf("[ info ] drawn tags: mean signed error u %+.3f v %+.3f px, worst %.3f px over %d corners\n", sum_du / n,
              sum_dv / n, worst, n);
}

TEST(AprilTagDetector, IgnoresUnknownIdsAndDropsDuplicates) {
  Image img = white(640, 480);
  drawTag(img, 3, 20, 20, 7);
  drawTag(img, 3, 300, 20, 7);    // the same tag twice: ambiguous, dropped
  drawTag(img, 9, 20, 250, 7);    // known
  drawTag(img, 200, 300, 250, 7); // not on this marker: ignored
  AprilTagDetector det({3, 9});
  const auto obs = det.detect(img, 0);
  ASSERT_EQ(obs.size(), 4u);
  for (const auto& o : obs) EXPECT_TRUE(o.feature >= 4 && o.feature < 8) << o.feature;
  // a new marker: id 200 becomes tag 0
  det.setIds({200});
  const auto obs2 = det.detect(img, 0);
  ASSERT_EQ(obs2.size(), 4u);
  for (const auto& o : obs2) EXPECT_LT(o.feature, 4);
}

TEST(AprilTagDetector, RejectsBadInput) {
  EXPECT_THROW(AprilTagDetector({1, 1}), std::invalid_argument);
  EXPECT_THROW(AprilTagDetector({700}), std::invalid_argument);
  AprilTagDetector det({0});
  Image img = white(64, 48);
  img.rgb.resize(10);
  EXPECT_THROW(det.detect(img, 0), std::invalid_argument);
  EXPECT_TRUE(det.detect(white(64, 48), 0).empty());
  EXPECT_TRUE(det.detect(Image{}, 0).empty());
}

}  // namespace
}  // namespace dvs::apriltag

namespace dvs::apriltag {
namespace {

// Other tag families (dvs detect --family): found by a detector of their family only.
TEST(AprilTagDetector, OtherFamilies) {
  const auto& fams = tagFamilies();
  ASSERT_NE(std::find(fams.begin(), fams.end(), "tag25h9"), fams.end());
  for (const std::string family : {"tag25h9", "tag16h5", "tagStandard41h12"}) {
    SCOPED_TRACE(family);
    Image img = white(640, 480);
    const Drawn d = drawTag(img, 4, 200.3, 150.6, 12.0, family);
    DetectorOptions o;
    o.family = family;
    AprilTagDetector det({4}, o);
    const auto f = byFeature(det.detect(img, 0));
    ASSERT_EQ(f.size(), 4u);
    // tagStandard41h12's black square is inside its data ring: only check the corners lie on
    // the tag, in the detector's order (bottom-left first, counter-clockwise in the image)
    EXPECT_LT(f.at(0).u, f.at(1).u);
    EXPECT_GT(f.at(0).v, f.at(3).v);
    for (const auto& [k, ob] : f) {
      EXPECT_GT(ob.u, d.left - 13);
      EXPECT_LT(ob.u, d.right + 13);
    }
    if (family != "tagStandard41h12") {  // black border outermost, as tag36h11: corners on it
      const double l = d.left - 0.5, r = d.right - 0.5, t = d.top - 0.5, btm = d.bottom - 0.5;
      const double expected[4][2] = {{l, btm}, {r, btm}, {r, t}, {l, t}};
      for (int c = 0; c < 4; ++c) EXPECT_LT(std::hypot(f.at(c).u - expected[c][0], f.at(c).v - expected[c][1]), 0.4) << c;
    }
    AprilTagDetector other({4});  // tag36h11 sees nothing there
    EXPECT_TRUE(other.detect(img, 0).empty());
  }
  DetectorOptions bad;
  bad.family = "tag99h9";
  EXPECT_THROW(AprilTagDetector({0}, bad), std::invalid_argument);
  int t, b;
  EXPECT_THROW(tagBitmap("tag16h5", 30, t, b), std::invalid_argument);  // tag16h5 has 30 codes: 0..29
}

}  // namespace
}  // namespace dvs::apriltag
