// AprilTag detection behind dvs::Detector (libapriltag; decimation 1, edge refinement, one
// thread). Family tag36h11 by default; tag25h9, tag16h5, tagStandard41h12, tagStandard52h13,
// tagCircle21h7 and tagCircle49h12 on request (DetectorOptions::family).
//
// Tag id ids[k] is tag index k; its corners are features 4k + c, c in the detector's corner
// order: tag bitmap bottom-left, bottom-right, top-right, top-left (counter-clockwise as seen
// in the image). Unknown ids are ignored; an id seen more than once in one image is dropped.
// Pixels are returned in the dataset convention (FORMATS.md: the centre of the top-left
// pixel is (0, 0)); libapriltag's own convention (pixel k spans [k, k+1]) is converted here,
// and only here.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dvs/world.hpp"

namespace dvs::apriltag {

struct DetectorOptions {
  float quad_decimate = 1.0f;
  bool refine_edges = true;
  int threads = 1;
  int max_hamming = 1;  ///< reject decodes with more corrected bits than this (at most 2)
  std::string family = "tag36h11";  ///< one of tagFamilies()
};

/// The tag families this detector knows (libapriltag's names).
const std::vector<std::string>& tagFamilies();

class AprilTagDetector : public Detector {
 public:
  /// Throws std::invalid_argument for an unknown family, an id outside the family (tag36h11:
  /// 0..586) or a repeated id.
  explicit AprilTagDetector(std::vector<int> ids, const DetectorOptions& options = {});
  ~AprilTagDetector() override;
  AprilTagDetector(const AprilTagDetector&) = delete;
  AprilTagDetector& operator=(const AprilTagDetector&) = delete;

  /// Converts img to grey (BT.601 weights), detects tags, and returns the corners of known tags.
  std::vector<Observation> detect(const Image& img, int camera_index) override;
  /// Changes the id -> tag index map (a new marker on the flange).
  void setIds(std::vector<int> ids);
  const std::vector<int>& ids() const { return ids_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<int> ids_;
};

/// The tag36h11 bitmap of `id`: total_width x total_width cells (row 0 = top), 0 black,
/// 255 white, including the outer white ring. `width_at_border` receives the edge of the
/// black border square in cells (the tag size is measured across it). Throws
/// std::invalid_argument for a bad id.
std::vector<std::uint8_t> tag36h11Bitmap(int id, int& total_width, int& width_at_border);

/// The same for any family of tagFamilies(); throws std::invalid_argument for an unknown
/// family or an id outside it.
std::vector<std::uint8_t> tagBitmap(const std::string& family, int id, int& total_width, int& width_at_border);

}  // namespace dvs::apriltag
