#include "tag_input.hpp"

#include <algorithm>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#ifdef DVS_APRILTAG_ENABLED
#include "dvs_apriltag/apriltag_detector.hpp"
#endif

namespace dvs::app {
namespace {

std::vector<std::string> splitList(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep))
    if (!cur.empty()) out.push_back(cur);
  return out;
}

}  // namespace

CornerMap parseCornerMap(const std::string& spec, const std::vector<int>& ids, int features) {
  CornerMap m;
  m.feature.assign(ids.size(), {-1, -1, -1, -1});
  if (spec.empty()) {
    for (std::size_t k = 0; k < ids.size(); ++k)
      for (int c = 0; c < 4; ++c) m.feature[k][c] = static_cast<int>(4 * k) + c;
    m.features = static_cast<int>(4 * ids.size());
  } else {
    std::vector<char> used;
    for (const std::string& e : splitList(spec, ',')) {
      int id, corner, feature;
      char tail;
      if (std::sscanf(e.c_str(), "%d:%d=%d%c", &id, &corner, &feature, &tail) != 3 || corner < 0 || corner > 3 ||
          feature < 0)
        throw std::invalid_argument("--map: '" + e + "' is not ID:CORNER=FEATURE (corner 0..3, feature >= 0)");
      const auto k = std::find(ids.begin(), ids.end(), id) - ids.begin();
      if (k == static_cast<long>(ids.size()))
        throw std::invalid_argument("--map: '" + e + "': tag id " + std::to_string(id) + " is not among --ids");
      if (m.feature[k][corner] >= 0) throw std::invalid_argument("--map: '" + e + "': that corner is mapped twice");
      if (feature >= static_cast<int>(used.size())) used.resize(feature + 1, 0);
      if (used[feature]) throw std::invalid_argument("--map: '" + e + "': feature " + std::to_string(feature) + " is used twice");
      used[feature] = 1;
      m.feature[k][corner] = feature;
      m.features = std::max(m.features, feature + 1);
    }
    if (m.features == 0) throw std::invalid_argument("--map: no entries");
  }
  if (features > 0) {
    if (features < m.features)
      throw std::invalid_argument("--features " + std::to_string(features) + ": the corner map uses feature " +
                                  std::to_string(m.features - 1));
    m.features = features;
  }
  return m;
}


/// Reads an image file as RGB; throws naming the file when it cannot.
Image readImage(const std::string& path) {
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(path + ": cannot read this image (not a readable PNG or JPEG)");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  Image img;
  img.width = rgb.cols;
  img.height = rgb.rows;
  img.rgb.assign(rgb.data, rgb.data + static_cast<std::size_t>(rgb.total() * 3));
  return img;
}

TagFeatures::TagFeatures(const std::string& family, const std::vector<int>& ids, const std::string& map, int features)
    : map_(parseCornerMap(map, ids, features)) {
#ifdef DVS_APRILTAG_ENABLED
  apriltag::DetectorOptions o;
  o.family = family;
  detector_ = std::make_unique<apriltag::AprilTagDetector>(ids, o);
#else
  (void)family;
  throw std::runtime_error("dvs was built without the AprilTag plugin: tags cannot be detected in images");
#endif
}

TagFeatures::~TagFeatures() = default;

int TagFeatures::detect(const Image& img, int camera, std::vector<Observation>& out) {
  int n = 0;
  for (const Observation& o : detector_->detect(img, camera)) {
    const int f = map_.feature[o.feature / 4][o.feature % 4];
    if (f < 0) continue;
    out.push_back({camera, f, o.u, o.v});
    ++n;
  }
  return n;
}

}  // namespace dvs::app
