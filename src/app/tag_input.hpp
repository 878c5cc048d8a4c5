// Tag detection as the real-rig commands (detect, servo) use it: image files read with
// OpenCV, AprilTag corners mapped to dataset features by the user's --ids / --map options.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "dvs/world.hpp"

namespace dvs::app {

/// (tag index k, corner c) -> feature, or -1 when that corner is not used.
struct CornerMap {
  std::vector<std::array<int, 4>> feature;  ///< per tag index (position of the id in --ids)
  int features = 0;                         ///< features in the dataset
};

/// Parses "ID:CORNER=FEATURE,..." (corner 0..3 in the detector's order); an empty spec gives
/// the default, corner c of tag index k is feature 4k + c. `features` > 0 sets the feature
/// count (at least what the map uses). Throws std::invalid_argument naming the bad entry.
CornerMap parseCornerMap(const std::string& spec, const std::vector<int>& ids, int features);

/// Reads a PNG or JPEG file as RGB. Throws std::runtime_error naming the file when it cannot.
Image readImage(const std::string& path);

/// An AprilTag detector (plugins/apriltag) whose corners come out as mapped features.
class TagFeatures {
 public:
  /// Throws std::invalid_argument for a bad family, ids or map; std::runtime_error when dvs
  /// was built without the AprilTag plugin.
  TagFeatures(const std::string& family, const std::vector<int>& ids, const std::string& map, int features);
  ~TagFeatures();
  /// Appends the mapped detections of `img` as camera `camera` to `out`; returns how many.
  int detect(const Image& img, int camera, std::vector<Observation>& out);
  int features() const { return map_.features; }

 private:
  CornerMap map_;
  std::unique_ptr<Detector> detector_;
};

}  // namespace dvs::app
