// dvs detect: a real rig's recording (images in one folder per camera, a joint log) turned
// into a dataset (FORMATS.md) by AprilTag detection and nearest-time-stamp matching.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "commands.hpp"
#include "dvs/formats.hpp"
#include "dvs/recording.hpp"
#include "report.hpp"
#include "tag_input.hpp"


namespace dvs::app {
namespace {

namespace fs = std::filesystem;

struct DetectArgs {
  std::vector<std::string> cameras;  // NAME=FOLDER or FOLDER
  std::string joints, out, overlay, summary, family = "tag36h11", map;
  std::vector<int> ids;
  int dof = 0, features = 0;
  double tolerance = 0.02, max_gap = 1.0;
  bool quiet = false;
};

struct CameraInput {
  std::string name, folder;
  std::vector<StampedImage> images;
  int width = 0, height = 0;
  // summary
  int matched = 0, with_detections = 0;
  long corners = 0;
  std::map<std::string, int> skipped;  // reason -> count
};

CameraInput parseCameraArg(const std::string& arg) {
  CameraInput c;
  const auto eq = arg.find('=');
  if (eq != std::string::npos) {
    c.name = arg.substr(0, eq);
    c.folder = arg.substr(eq + 1);
  } else {
    c.folder = arg;
    c.name = fs::path(arg).lexically_normal().filename().string();
    if (c.name.empty() || c.name == ".") c.name = fs::path(arg).lexically_normal().parent_path().filename().string();
  }
  if (c.name.empty() || c.folder.empty()) throw std::invalid_argument("--camera '" + arg + "': expected NAME=FOLDER or FOLDER");
  if (!isPlainName(c.name))  // it names a folder of --overlay
    throw std::invalid_argument("--camera '" + arg + "': camera name '" + c.name +
                                "' is not allowed (1 to 64 letters, digits, '_', '-', '.'; not starting with '.' or '-')");
  return c;
}

int runDetect(const DetectArgs& a) {
  if (a.cameras.empty()) throw std::invalid_argument("give at least one --camera NAME=FOLDER");
  if (a.ids.empty()) throw std::invalid_argument("give the tag ids on the marker (--ids 0,1,2)");
  if (!(a.tolerance >= 0)) throw std::invalid_argument("--tolerance must be >= 0 seconds");
  TagFeatures tags(a.family, a.ids, a.map, a.features);
  std::vector<std::string> inputs{a.joints};
  if (!a.map.empty()) inputs.push_back(a.map);
  checkOutputPath(a.out, inputs, "--out");
  if (!a.summary.empty()) checkOutputPath(a.summary, inputs, "--summary");
  checkDistinctOutputs({{"--out", a.out}, {"--summary", a.summary}});
  if (!a.overlay.empty()) checkOutputFolder(a.overlay, inputs, "--overlay");

  // everything is read and checked before any output is written
  std::vector<CameraInput> cams;
  for (const std::string& arg : a.cameras) {
    cams.push_back(parseCameraArg(arg));
    for (std::size_t i = 0; i + 1 < cams.size(); ++i)
      if (cams[i].name == cams.back().name) throw std::invalid_argument("--camera: two cameras named '" + cams.back().name + "'");
    cams.back().images = readImageStamps(cams.back().folder);
  }
  JointLogOptions lopt;
  lopt.dof = a.dof;
  lopt.max_gap = a.max_gap;
  const JointLog log = readJointLog(a.joints, lopt);

  // match every image to the nearest joint state; one image per camera and joint state
  const int nc = static_cast<int>(cams.size());
  std::vector<std::vector<int>> image_of(nc, std::vector<int>(log.size(), -1));  // [camera][entry] -> image
  int unmatched = 0;
  for (int c = 0; c < nc; ++c) {
    CameraInput& cam = cams[c];
    for (int i = 0; i < static_cast<int>(cam.images.size()); ++i) {
      const int e = nearestEntry(log, cam.images[i].t, a.tolerance);
      if (e < 0) {
        ++cam.skipped["no joint state within the tolerance"];
        ++unmatched;
        continue;
      }
      int& slot = image_of[c][e];
      if (slot >= 0) {
        ++cam.skipped["another image of this camera is nearer to the same joint state"];
        if (std::abs(cam.images[i].t - log.t[e]) >= std::abs(cam.images[slot].t - log.t[e])) continue;
      }
      slot = i;
    }
  }

  // the overlays are drawn in a temporary folder beside --overlay and moved in at the end
  std::optional<ScopedTemporary> overlay;
  if (!a.overlay.empty()) {
    overlay.emplace(temporaryPathFor(a.overlay));
    for (const CameraInput& cam : cams) fs::create_directories(fs::path(overlay->path()) / cam.name);
  }
  Dataset data;
  data.dof = log.dof;
  data.features = tags.features();
  // each tag's four corners, in the detector's order around it
  data.squares = dvs::tagCornerSquares(data.features);
  int empty_frames = 0;
  std::vector<Observation> obs;
  for (std::size_t e = 0; e < log.size(); ++e) {
    Sample s;
    bool any_image = false;
    for (int c = 0; c < nc; ++c) {
      const int i = image_of[c][e];
      if (i < 0) continue;
      any_image = true;
      CameraInput& cam = cams[c];
      const StampedImage& si = cam.images[i];
      const Image img = readImage(si.path);
      if (cam.width == 0) {
        cam.width = img.width;
        cam.height = img.height;
      } else if (img.width != cam.width || img.height != cam.height) {
        throw std::runtime_error(si.path + ": " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                 " pixels, but camera '" + cam.name + "' had " + std::to_string(cam.width) + "x" +
                                 std::to_string(cam.height) + " so far");
      }
      ++cam.matched;
      obs.clear();
      tags.detect(img, c, obs);
      if (!obs.empty()) ++cam.with_detections;
      cam.corners += static_cast<long>(obs.size());
      s.obs.insert(s.obs.end(), obs.begin(), obs.end());
      if (!a.overlay.empty()) {
        std::ostringstream cap;
        cap.precision(12);
        cap << cam.name << "  " << fs::path(si.path).filename().string() << "  t=" << si.t << "  joint log line "
            << log.line[e] << "  " << obs.size() << " corners";
        writeFileAtomic((fs::path(overlay->path()) / cam.name / (fs::path(si.path).stem().string() + ".png")).string(),
                        drawViewPng(img, obs, {}, c, cap.str()));
      }
    }
    if (!any_image) continue;
    if (s.obs.empty()) {
      ++empty_frames;
      continue;
    }
    s.q = log.q[e];
    s.t = log.t[e];
    data.samples.push_back(std::move(s));
  }
  for (CameraInput& cam : cams) {
    if (cam.width == 0) {  // nothing matched: the size still goes into the header
      const Image img = readImage(cam.images.front().path);
      cam.width = img.width;
      cam.height = img.height;
    }
    data.cameras.push_back({cam.name, cam.width, cam.height});
  }
  if (data.samples.empty())
    throw std::runtime_error("no image matched to a joint state of " + a.joints + " shows a " + a.family +
                             " tag of --ids: check --ids, --family and --tolerance (nothing written)");

  nlohmann::json summary;
  summary["samples"] = data.samples.size();
  summary["joint_states"] = log.size();
  summary["frames_without_detections"] = empty_frames;
  summary["images_without_joint_state"] = unmatched;
  for (const CameraInput& cam : cams) {
    nlohmann::json j{{"name", cam.name},          {"folder", cam.folder},       {"images", cam.images.size()},
                     {"matched", cam.matched},    {"with_detections", cam.with_detections},
                     {"corners", cam.corners},    {"width", cam.width},         {"height", cam.height}};
    j["skipped"] = nlohmann::json::object();
    for (const auto& [why, n] : cam.skipped) j["skipped"][why] = n;
    summary["cameras"].push_back(j);
  }
  writeDataset(a.out, data);
  if (!a.summary.empty()) writeFileAtomic(a.summary, summary.dump(2) + "\n");
  if (overlay) overlay->publishInto(a.overlay);
  if (!a.quiet) {
    std::fprintf(stderr, "dvs detect: %zu samples from %zu joint states (%d frames with no detection left out)\n",
                 data.samples.size(), log.size(), empty_frames);
    for (const CameraInput& cam : cams) {
      std::fprintf(stderr, "  camera '%s' (%s, %dx%d): %zu images, %d matched to a joint state, %d with tags, %ld corners (%.1f per image)\n",
                   cam.name.c_str(), cam.folder.c_str(), cam.width, cam.height, cam.images.size(), cam.matched,
                   cam.with_detections, cam.corners, cam.matched ? static_cast<double>(cam.corners) / cam.matched : 0.0);
      for (const auto& [why, n] : cam.skipped) std::fprintf(stderr, "    skipped %d: %s\n", n, why.c_str());
    }
    std::fprintf(stderr, "  wrote %s%s%s\n", a.out.c_str(), a.summary.empty() ? "" : (", " + a.summary).c_str(),
                 a.overlay.empty() ? "" : (", overlays in " + a.overlay).c_str());
  }
  return 0;
}

constexpr const char* kDetectFooter =
    "Turn a real rig's recording into a dataset: AprilTag corners detected in each camera's images, each\n"
    "image matched to the joint state with the nearest time stamp (within --tolerance).\n"
    "Images: PNG or JPEG, one folder per camera; time stamps from FOLDER/stamps.csv ('file,t') or from the\n"
    "file names (seconds, e.g. 1712345678.033.png). Joint log: CSV 't,q0,q1,...' (optional header) or\n"
    "JSON Lines {\"t\":..,\"q\":[..]}; seconds and radians. Tag index k = position of its id in --ids; by\n"
    "default corner c of tag k is feature 4k + c (corner order: tag bitmap bottom-left, bottom-right,\n"
    "top-right, top-left), as on the simulated marker. A bad image or joint log stops with a message naming\n"
    "the file and line, and nothing is written.\n"
    "Example: dvs detect --camera left=rec/left --camera right=rec/right --joints rec/joints.csv --ids 0,1,2 --out data.jsonl";

CommandRegistrar detect_command(
    "detect", "Turn a real rig's recording (images per camera, a joint log) into a dataset by AprilTag detection",
    [](CLI::App& sub) -> std::function<int()> {
      sub.footer(kDetectFooter);
      auto a = std::make_shared<DetectArgs>();
      sub.add_option("--camera,-c", a->cameras, "A camera's image folder, NAME=FOLDER or FOLDER (name = folder name); repeat per camera")
          ->required();
      sub.add_option("--joints,-j", a->joints, "Joint log (CSV or JSON Lines with time stamps)")->required();
      sub.add_option("--out,-o", a->out, "Dataset to write (JSON Lines)")->required();
      sub.add_option("--ids", a->ids, "Tag ids on the marker, in tag-index order (e.g. 0,1,2)")->delimiter(',')->required();
      sub.add_option("--family", a->family, "Tag family: tag36h11 (default), tag25h9, tag16h5, tagStandard41h12, ...");
      sub.add_option("--map", a->map,
                     "Which corners become which features: ID:CORNER=FEATURE,... (only these corners are kept;\n"
                     "default: corner c of the k-th id is feature 4k + c)");
      sub.add_option("--features", a->features, "Number of features in the dataset (default: as many as the map uses)");
      sub.add_option("--dof", a->dof, "Expected joint count (default: that of the joint log's first row)");
      sub.add_option("--tolerance", a->tolerance, "Largest time difference between an image and its joint state (s, default 0.02)");
      sub.add_option("--max-gap", a->max_gap, "Largest spacing of the joint log's stamps before it counts as a gap (s, default 1; 0: no check)");
      sub.add_option("--overlay", a->overlay, "Folder for one PNG per matched image with its detections drawn (FOLDER/CAMERA/NAME.png)");
      sub.add_option("--summary", a->summary, "Write what was found and skipped per camera as JSON here");
      sub.add_flag("--quiet,-q", a->quiet, "No summary on stderr");
      return [a] { return runDetect(*a); };
    });

}  // namespace
}  // namespace dvs::app
