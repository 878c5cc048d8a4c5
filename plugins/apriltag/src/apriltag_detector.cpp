#include "dvs_apriltag/apriltag_detector.hpp"

#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagCircle21h7.h>
#include <apriltag/tagCircle49h12.h>
#include <apriltag/tagStandard41h12.h>
#include <apriltag/tagStandard52h13.h>

#include <map>
#include <stdexcept>
#include <string>

namespace dvs::apriltag {
namespace {

struct FamilyEntry {
  const char* name;
  apriltag_family_t* (*create)();
  void (*destroy)(apriltag_family_t*);
};

const FamilyEntry kFamilies[] = {
    {"tag36h11", tag36h11_create, tag36h11_destroy},
    {"tag25h9", tag25h9_create, tag25h9_destroy},
    {"tag16h5", tag16h5_create, tag16h5_destroy},
    {"tagStandard41h12", tagStandard41h12_create, tagStandard41h12_destroy},
    {"tagStandard52h13", tagStandard52h13_create, tagStandard52h13_destroy},
    {"tagCircle21h7", tagCircle21h7_create, tagCircle21h7_destroy},
    {"tagCircle49h12", tagCircle49h12_create, tagCircle49h12_destroy},
};

const FamilyEntry& findFamily(const std::string& name) {
  for (const FamilyEntry& f : kFamilies)
    if (name == f.name) return f;
  std::string known;
  for (const FamilyEntry& f : kFamilies) known += std::string(known.empty() ? "" : ", ") + f.name;
  throw std::invalid_argument("unknown tag family '" + name + "' (known: " + known + ")");
}

void checkIds(const std::vector<int>& ids, uint32_t ncodes, const char* family) {
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] < 0 || static_cast<uint32_t>(ids[i]) >= ncodes)
      throw std::invalid_argument(std::string(family) + " id " + std::to_string(ids[i]) + " is outside 0.." +
                                  std::to_string(ncodes - 1));
    for (std::size_t j = 0; j < i; ++j)
      if (ids[j] == ids[i]) throw std::invalid_argument("tag id " + std::to_string(ids[i]) + " is used twice");
  }
}

}  // namespace

const std::vector<std::string>& tagFamilies() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const FamilyEntry& f : kFamilies) v.push_back(f.name);
    return v;
  }();
  return names;
}

struct AprilTagDetector::Impl {
  // the family's name and destructor (FamilyEntry's own, which is file-local)
  const char* family_name = "";
  void (*destroy_family)(apriltag_family_t*) = nullptr;
  apriltag_family_t* family = nullptr;
  apriltag_detector_t* detector = nullptr;
  std::map<int, int> index_of_id;
  std::vector<std::uint8_t> grey;  // reused between calls
  std::map<int, int> seen;         // id -> count in the current image
  int max_hamming = 1;

  ~Impl() {
    if (detector) apriltag_detector_destroy(detector);
    if (family) destroy_family(family);
  }
};

AprilTagDetector::AprilTagDetector(std::vector<int> ids, const DetectorOptions& options) : impl_(new Impl) {
  const FamilyEntry& entry = findFamily(options.family);
  impl_->family_name = entry.name;
  impl_->destroy_family = entry.destroy;
  impl_->family = entry.create();
  impl_->detector = apriltag_detector_create();
  if (!impl_->family || !impl_->detector)
    throw std::runtime_error(std::string("apriltag: cannot create the ") + impl_->family_name + " detector");
  apriltag_detector_add_family_bits(impl_->detector, impl_->family, 2);
  impl_->detector->quad_decimate = options.quad_decimate;
  impl_->detector->refine_edges = options.refine_edges;
  impl_->detector->nthreads = options.threads;
  impl_->detector->quad_sigma = 0.0f;
  impl_->detector->decode_sharpening = 0.25;
  impl_->max_hamming = options.max_hamming;
  setIds(std::move(ids));
}

AprilTagDetector::~AprilTagDetector() = default;

void AprilTagDetector::setIds(std::vector<int> ids) {
  checkIds(ids, impl_->family->ncodes, impl_->family_name);
  ids_ = std::move(ids);
  impl_->index_of_id.clear();
  for (std::size_t k = 0; k < ids_.size(); ++k) impl_->index_of_id[ids_[k]] = static_cast<int>(k);
}

std::vector<Observation> AprilTagDetector::detect(const Image& img, int camera_index) {
  std::vector<Observation> out;
  if (img.width <= 0 || img.height <= 0) return out;
  if (img.rgb.size() != static_cast<std::size_t>(img.width) * img.height * 3)
    throw std::invalid_argument("apriltag: image buffer size does not match width x height x 3");
  const int stride = img.width;
  Impl& I = *impl_;
  I.grey.resize(static_cast<std::size_t>(img.width) * img.height);
  const std::uint8_t* p = img.rgb.data();
  for (std::size_t i = 0; i < I.grey.size(); ++i, p += 3)
    I.grey[i] = static_cast<std::uint8_t>((299 * p[0] + 587 * p[1] + 114 * p[2] + 500) / 1000);
  image_u8_t im{img.width, img.height, stride, I.grey.data()};
  zarray_t* dets = apriltag_detector_detect(I.detector, &im);
  I.seen.clear();
  for (int i = 0; i < zarray_size(dets); ++i) {
    apriltag_detection_t* d;
    zarray_get(dets, i, &d);
    ++I.seen[d->id];  // counted even when poorly decoded: a second sighting makes the id ambiguous
  }
  for (int i = 0; i < zarray_size(dets); ++i) {
    apriltag_detection_t* d;
    zarray_get(dets, i, &d);
    const auto it = I.index_of_id.find(d->id);
    if (it == I.index_of_id.end() || I.seen[d->id] != 1) continue;  // unknown, or ambiguous
    if (d->hamming > I.max_hamming) continue;
    for (int c = 0; c < 4; ++c) {
      // libapriltag: pixel k spans [k, k+1]; dataset: pixel k is centred on k
      out.push_back({camera_index, 4 * it->second + c, d->p[c][0] - 0.5, d->p[c][1] - 0.5});
    }
  }
  apriltag_detections_destroy(dets);
  return out;
}

std::vector<std::uint8_t> tagBitmap(const std::string& family, int id, int& total_width, int& width_at_border) {
  const FamilyEntry& e = findFamily(family);
  apriltag_family_t* f = e.create();
  if (id < 0 || static_cast<uint32_t>(id) >= f->ncodes) {
    const uint32_t n = f->ncodes;
    e.destroy(f);
    throw std::invalid_argument(family + " id " + std::to_string(id) + " is outside 0.." + std::to_string(n - 1));
  }
  image_u8_t* im = apriltag_to_image(f, id);
  total_width = f->total_width;
  width_at_border = f->width_at_border;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(im->width) * im->height);
  for (int y = 0; y < im->height; ++y)
    for (int x = 0; x < im->width; ++x) out[y * im->width + x] = im->buf[y * im->stride + x];
  image_u8_destroy(im);
  e.destroy(f);
  return out;
}

std::vector<std::uint8_t> tag36h11Bitmap(int id, int& total_width, int& width_at_border) {
  return tagBitmap("tag36h11", id, total_width, width_at_border);
}

}  // namespace dvs::apriltag
