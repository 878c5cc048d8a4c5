// dvs servo: the live loop for a real robot stack. Frames (JSON Lines) on standard input,
// one joint-velocity command per frame (JSON Lines) on standard output; dvs::LiveServo does
// the control and the safety checks (with --durable around dvs::DurableController, which
// re-learns what changed), this file only reads, detects and writes.
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "options.hpp"
#include "dvs/durable.hpp"
#include "dvs/formats.hpp"
#include "dvs/json_file.hpp"
#include "dvs/live_servo.hpp"
#include "report.hpp"
#include "tag_input.hpp"

namespace dvs::app {
namespace {

using json = nlohmann::json;

struct ServoArgs {
  std::string model, target, family = "tag36h11", map, save_model;
  std::vector<int> ids, new_ids;
  std::vector<std::string> new_cameras;  ///< NAME:WIDTHxHEIGHT
  int new_features = 64;
  std::vector<double> max_speed{0.5}, max_accel{2.0};
  double gain = 0.5, period = 0.1, timeout = 1.0, max_age = 0, tolerance = 1.0;
  double noise_px = 0;  ///< 0: the model's forecast error (dvs learn), else 0.3
  int min_features = 4;
  bool no_change = false, quiet = false, durable = false;
  bool fit_inline = false;      ///< --durable: each frame waits for its fits (a replay)
  bool fit_background = false;  ///< --durable: the fits run beside the frames even from a file
};

/// Standard input is a regular file (`dvs servo < frames.jsonl`): recorded frames, a replay.
bool stdinIsAFile() {
  struct stat st {};
  return ::fstat(STDIN_FILENO, &st) == 0 && S_ISREG(st.st_mode);
}

/// "NAME:WIDTHxHEIGHT" -> a camera; throws std::invalid_argument naming the bad entry.
CameraInfo parseNewCamera(const std::string& spec) {
  const auto colon = spec.rfind(':');
  const auto x = colon == std::string::npos ? std::string::npos : spec.find('x', colon);
  CameraInfo c;
  if (colon != std::string::npos && colon > 0 && x != std::string::npos) {
    c.name = spec.substr(0, colon);
    try {
      std::size_t used_w = 0, used_h = 0;
      const std::string w = spec.substr(colon + 1, x - colon - 1), h = spec.substr(x + 1);
      c.width = std::stoi(w, &used_w);
      c.height = std::stoi(h, &used_h);
      if (used_w == w.size() && used_h == h.size() && c.width > 0 && c.height > 0 && c.width <= 20000 &&
          c.height <= 20000)
        return c;
    } catch (const std::exception&) {
    }
  }
  throw std::invalid_argument("--new-camera '" + spec + "': expected NAME:WIDTHxHEIGHT, e.g. cam2:640x480");
}

/// Reads the target: {"obs": [[camera, feature, u, v], ...]} (pixels), or {"q": [...]} (joints:
/// the model's predicted pixels of every feature inside each image; `q` receives them).
std::vector<Observation> readTarget(const std::string& path, const Model& m, Eigen::VectorXd& q_target) {
  const json j = readJsonFile(path, "target");
  std::vector<Observation> out;
  if (j.contains("obs")) {
    int k = 0;
    for (const json& o : j["obs"]) {
      const std::string key = "obs[" + std::to_string(k++) + "]";
      if (!o.is_array() || o.size() != 4 || !o[0].is_number_integer() || !o[1].is_number_integer() || !o[2].is_number() ||
          !o[3].is_number())
        throw FormatError(path + ": \"" + key + "\" must be [camera, feature, u, v]");
      const Observation ob{o[0].get<int>(), o[1].get<int>(), o[2].get<double>(), o[3].get<double>()};
      if (ob.camera < 0 || ob.camera >= m.numCameras() || ob.feature < 0 || ob.feature >= m.numFeatures())
        throw FormatError(path + ": \"" + key + "\": camera or feature index outside the model");
      out.push_back(ob);
    }
    return out;
  }
  if (j.contains("q")) {
    const json& q = j["q"];
    if (!q.is_array() || static_cast<int>(q.size()) != m.dof())
      throw FormatError(path + ": \"q\" must hold the model's " + std::to_string(m.dof()) + " joint angles");
    Eigen::VectorXd qt(m.dof());
    for (int i = 0; i < m.dof(); ++i) {
      if (!q[i].is_number()) throw FormatError(path + ": \"q[" + std::to_string(i) + "]\" must be a number");
      qt[i] = q[i].get<double>();
    }
    q_target = qt;
    std::vector<Observation> all;
    for (int c = 0; c < m.numCameras(); ++c)
      for (int f = 0; f < m.numFeatures(); ++f) all.push_back({c, f, 0, 0});
    return predictedInImage(m, qt, all);
  }
  throw FormatError(path + ": expected \"obs\" (target pixels) or \"q\" (target joints)");
}

/// One input line turned into a frame; on failure, `reason` and `detail` say why.
struct Parsed {
  bool ok = false;
  const char* reason = "bad_frame";
  std::string detail;
  /// The frame's own time stamp when it has a readable one (NaN otherwise): a refused frame's
  /// stop command carries it, so that the robot can tell which frame was refused.
  double t = std::numeric_limits<double>::quiet_NaN();
};

class FrameReader {
 public:
  /// Builds the tag detector when --ids are given (bad tag options throw here, before the loop).
  /// `names`: every camera a frame may name (the model's, then any that may join); `features`:
  /// the feature indices a frame may hold.
  FrameReader(const Model& m, const ServoArgs& a, std::vector<std::string> names, int features)
      : m_(m), a_(a), names_(std::move(names)), features_(features) {
    std::vector<int> ids = a.ids;  // a new marker's tags after the old ones: features after the model's
    ids.insert(ids.end(), a.new_ids.begin(), a.new_ids.end());
    if (!ids.empty()) tags_ = std::make_unique<TagFeatures>(a.family, ids, a.map, features_);
  }

  Parsed parse(const std::string& text, long line, LiveFrame& f) {
    Parsed p;
    const std::string where = "stdin:" + std::to_string(line) + ": ";
    json j;
    try {
      j = parseJsonText(text, "stdin", static_cast<std::size_t>(line));  // its errors begin with `where`
    } catch (const FormatError& e) {
      const bool nan = text.find("NaN") != std::string::npos || text.find("Infinity") != std::string::npos;
      if (nan) p.reason = "nan_input";
      p.detail = nan ? where + "a number is NaN or infinite" : std::string(e.what());
      return p;
    }
    if (!j.is_object()) return fail(p, where + "expected an object {\"t\":..,\"q\":[..],\"obs\":[..] or \"images\":..}");
    const auto t = j.find("t");
    if (t == j.end() || !t->is_number()) return fail(p, where + "missing \"t\" (the frame's time in seconds)");
    f.t = t->get<double>();
    p.t = f.t;
    const auto q = j.find("q");
    if (q == j.end() || !q->is_array()) return fail(p, where + "missing \"q\" (the joint angles)");
    f.q.resize(static_cast<int>(q->size()));
    for (std::size_t i = 0; i < q->size(); ++i) {
      const json& x = (*q)[i];
      if (x.is_null()) {
        p.reason = "nan_input";
        return fail(p, where + "\"q[" + std::to_string(i) + "]\" is null");
      }
      if (!x.is_number()) return fail(p, where + "\"q[" + std::to_string(i) + "]\" must be a number");
      f.q[static_cast<int>(i)] = x.get<double>();
    }
    if (f.q.size() != m_.dof())
      return fail(p, where + std::to_string(f.q.size()) + " joint angles, the model has " + std::to_string(m_.dof()));
    f.obs.clear();
    if (const auto obs = j.find("obs"); obs != j.end()) {
      if (!obs->is_array()) return fail(p, where + "\"obs\" must be an array of [camera, feature, u, v]");
      for (std::size_t k = 0; k < obs->size(); ++k) {
        const json& o = (*obs)[k];
        const std::string key = "\"obs[" + std::to_string(k) + "]\"";
        if (!o.is_array() || o.size() != 4 || !o[0].is_number_integer() || !o[1].is_number_integer())
          return fail(p, where + key + " must be [camera, feature, u, v]");
        if (o[2].is_null() || o[3].is_null()) {
          p.reason = "nan_input";
          return fail(p, where + key + ": a pixel is null");
        }
        if (!o[2].is_number() || !o[3].is_number()) return fail(p, where + key + ": u and v must be numbers");
        const Observation ob{o[0].get<int>(), o[1].get<int>(), o[2].get<double>(), o[3].get<double>()};
        if (ob.camera < 0 || ob.camera >= static_cast<int>(names_.size()) || ob.feature < 0 || ob.feature >= features_)
          return fail(p, where + key + ": camera or feature index outside the model" +
                             (a_.durable ? " (and the --new-camera / --new-features it may learn)" : ""));
        f.obs.push_back(ob);
      }
    } else if (const auto im = j.find("images"); im != j.end()) {
      if (!tags_) return fail(p, where + "\"images\" given but no --ids: which tags are on the marker?");
      for (int c = 0; c < static_cast<int>(names_.size()); ++c) {
        const std::string& name = names_[static_cast<std::size_t>(c)];
        const json* path = nullptr;
        if (im->is_object() && im->contains(name)) path = &(*im)[name];
        if (im->is_array() && c < static_cast<int>(im->size())) path = &(*im)[c];
        if (!path || path->is_null()) continue;  // this camera sent no image
        if (!path->is_string()) return fail(p, where + "\"images\" for camera '" + name + "' must be a file path");
        Image img;
        try {
          img = readImage(path->get<std::string>());
        } catch (const std::exception& e) {
          return fail(p, where + e.what());
        }
        tags_->detect(img, c, f.obs);
      }
    } else {
      return fail(p, where + "neither \"obs\" (detections) nor \"images\" (image files)");
    }
    p.ok = true;
    return p;
  }

 private:
  static Parsed& fail(Parsed& p, const std::string& detail) {
    p.detail = detail;
    return p;
  }
  const Model& m_;
  const ServoArgs& a_;
  std::vector<std::string> names_;
  int features_;
  std::unique_ptr<TagFeatures> tags_;
};

double wallSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string numberArray(const Eigen::VectorXd& v) {
  std::ostringstream s;
  s.precision(9);
  s << "[";
  for (int i = 0; i < v.size(); ++i) s << (i ? "," : "") << v[i];
  s << "]";
  return s.str();
}

void writeCommand(const LiveCommand& c, const std::string& detail) {
  std::ostringstream s;
  s.precision(9);
  s << "{\"type\":\"command\",\"frame\":" << c.frame << ",\"t\":" << c.t << ",\"qdot\":" << numberArray(c.qdot)
    << ",\"stop\":" << (c.stop ? "true" : "false");
  if (c.stop) s << ",\"reason\":\"" << c.reason << "\"";
  if (!detail.empty()) s << ",\"detail\":" << json(detail).dump();
  if (std::isfinite(c.error_px)) s << ",\"error_px\":" << c.error_px;
  s << ",\"matched\":" << c.matched << ",\"converged\":" << (c.converged ? "true" : "false")
    << ",\"limited\":" << (c.limited ? "true" : "false") << "}\n";
  std::fputs(s.str().c_str(), stdout);
  std::fflush(stdout);
}

void writeChangeEvent(const LiveCommand& c, const Model& m, const ChangeDetector& d) {
  json e{{"type", "event"}, {"event", "change"}, {"frame", c.frame}, {"t", c.t}, {"text", d.describe()}};
  e["cameras"] = json::array();
  for (int k : d.changedCameras()) e["cameras"].push_back(m.cameras[k].name);
  e["errors_px"] = json::array();
  for (double x : d.cameraErrors()) e["errors_px"].push_back(jsonNumber(x));
  const RefitModules r = d.suggestion();
  std::string refit = "dvs refit";
  for (int k : r.cameras) refit += " --camera " + m.cameras[k].name;
  if (r.structure) refit += " --structure";
  e["suggestion"] = refit;
  std::fputs((e.dump() + "\n").c_str(), stdout);
  std::fflush(stdout);
}

/// Reads standard input line by line with a timeout: returns 1 with a line, 0 on timeout,
/// -1 at the end of input.
class LineReader {
 public:
  int next(std::string& line, double timeout_s) {
    for (;;) {
      const auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        line = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        return 1;
      }
      if (eof_) {
        if (buf_.empty()) return -1;
        line.swap(buf_);
        buf_.clear();
        return 1;
      }
      pollfd p{STDIN_FILENO, POLLIN, 0};
      const int r = ::poll(&p, 1, timeout_s > 0 ? static_cast<int>(timeout_s * 1000) : -1);
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw std::runtime_error(std::string("stdin: ") + std::strerror(errno));
      if (r == 0) return 0;
      char chunk[65536];
      const ssize_t n = ::read(STDIN_FILENO, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) throw std::runtime_error(std::string("stdin: ") + std::strerror(errno));
      if (n == 0) eof_ = true;
      buf_.append(chunk, static_cast<std::size_t>(n));
    }
  }

 private:
  std::string buf_;
  bool eof_ = false;
};

Eigen::VectorXd perJoint(const std::vector<double>& v, int dof, const char* option) {
  if (v.size() == 1) return Eigen::VectorXd::Constant(dof, v[0]);
  if (static_cast<int>(v.size()) != dof)
    throw std::invalid_argument(std::string(option) + ": give one value or " + std::to_string(dof) + " (one per joint)");
  return Eigen::Map<const Eigen::VectorXd>(v.data(), dof);
}

/// One event of the durable controller as a JSON line; `frame` and `t` are the live loop's.
void writeDurableEvent(const DurableEvent& e, const LiveCommand& c) {
  json j{{"type", "event"}, {"event", toString(e.what)}, {"frame", c.frame}, {"t", c.t}, {"module", jsonModule(e.module)},
         {"cameras", e.cameras}, {"detail", e.detail}};
  if (e.what == DurableAction::Refit || e.what == DurableAction::Refined) {
    j["samples"] = e.samples;
    j["seconds"] = e.seconds;
    j["error_before_px"] = jsonNumber(e.before_px);
    j["error_after_px"] = jsonNumber(e.after_px);
    j["forecast_ratio"] = jsonNumber(e.forecast_ratio);
    j["prior_scale"] = e.prior_scale;
  }
  std::fputs((j.dump() + "\n").c_str(), stdout);
  std::fflush(stdout);
}

/// The durable controller's model after a re-learning, written atomically (the file always
/// holds a whole model); `learned` carries the refit's forecast as dvs learn's does.
void saveDurableModel(const std::string& path, const std::string& from, const Model& m, const DurableEvent& e,
                      const LearnedForecast& had) {
  json extra;
  extra["durable"] = {{"from", from}, {"event", toString(e.what)}, {"module", jsonModule(e.module)},
                      {"samples", e.samples}, {"error_before_px", jsonNumber(e.before_px)},
                      {"error_after_px", jsonNumber(e.after_px)}};
  if (std::isfinite(e.forecast_ratio)) {
    extra["learned"] = {{"expected_ratio", e.forecast_ratio}};
    if (std::isfinite(had.noise_px)) extra["learned"]["noise_px"] = had.noise_px;
    if (std::isfinite(e.after_px)) extra["learned"]["train_mean_px"] = e.after_px;
  }
  writeModel(path, m, extra.dump());
}

/// With --new-ids and --map, the map must keep the model's features for the tags on the marker
/// now, and give a new tag's corners only the features after the model's (the --new-features).
void checkNewTagMap(const ServoArgs& a, int model_features) {
  std::vector<int> all = a.ids;
  all.insert(all.end(), a.new_ids.begin(), a.new_ids.end());
  const CornerMap cm = parseCornerMap(a.map, all, 0);
  const int end = model_features + a.new_features;
  for (std::size_t k = 0; k < all.size(); ++k) {
    const bool fresh = k >= a.ids.size();
    for (int c = 0; c < 4; ++c) {
      const int f = cm.feature[k][static_cast<std::size_t>(c)];
      if (f < 0) continue;
      const std::string entry = "--map: '" + std::to_string(all[k]) + ":" + std::to_string(c) + "=" + std::to_string(f) + "': ";
      if (!fresh && f >= model_features)
        throw std::invalid_argument(entry + "tag " + std::to_string(all[k]) + " is on the marker now, and the model has " +
                                    std::to_string(model_features) + " features (0.." + std::to_string(model_features - 1) + ")");
      if (fresh && (f < model_features || f >= end))
        throw std::invalid_argument(entry + "a new tag's corners are the features after the model's, " +
                                    std::to_string(model_features) + ".." + std::to_string(end - 1) + " (--new-features " +
                                    std::to_string(a.new_features) + ")");
    }
  }
}

int runServo(const ServoArgs& a) {
  const Model m = readModel(a.model);
  Eigen::VectorXd target_q;
  const std::vector<Observation> target = readTarget(a.target, m, target_q);
  if (!a.durable && (!a.new_cameras.empty() || !a.save_model.empty() || a.fit_inline || a.fit_background))
    throw std::invalid_argument(std::string(a.fit_inline             ? "--fit-inline"
                                            : a.fit_background       ? "--fit-background"
                                            : a.save_model.empty()   ? "--new-camera"
                                                                     : "--save-model") +
                                " needs --durable (only the durable controller re-learns the model)");
  if (!a.save_model.empty()) checkOutputPath(a.save_model, {a.model}, "--save-model");
  if (!a.new_ids.empty()) {
    if (!a.durable) throw std::invalid_argument("--new-ids needs --durable (only the durable controller learns a new marker)");
    if (a.ids.empty()) throw std::invalid_argument("--new-ids needs --ids (the tags on the marker now)");
    if (!a.map.empty()) {
      checkNewTagMap(a, m.numFeatures());
    } else {
      if (4 * static_cast<int>(a.ids.size()) != m.numFeatures())
        throw std::invalid_argument("--new-ids: --ids gives " + std::to_string(a.ids.size()) + " tags, " +
                                    std::to_string(4 * a.ids.size()) + " corners, the model has " +
                                    std::to_string(m.numFeatures()) +
                                    " features: the new tags' corners would not follow them (give --map)");
      if (4 * static_cast<int>(a.new_ids.size()) > a.new_features)
        throw std::invalid_argument("--new-ids: " + std::to_string(a.new_ids.size()) + " tags need " +
                                    std::to_string(4 * a.new_ids.size()) + " new features, --new-features is " +
                                    std::to_string(a.new_features));
    }
  }
  if (a.durable && a.no_change)
    throw std::invalid_argument("--durable watches for changes of the world: drop --no-change-detector");
  LiveServoOptions o;
  o.gain = a.gain;
  o.max_speed = perJoint(a.max_speed, m.dof(), "--max-speed");
  o.max_accel = perJoint(a.max_accel, m.dof(), "--max-accel");
  o.period = a.period;
  o.max_age = a.max_age;
  o.min_features = a.min_features;
  o.tolerance_px = a.tolerance;
  o.watch_changes = !a.no_change;
  o.change.noise_px = a.noise_px;
  if (!(a.noise_px > 0)) {  // the model's usual error: what dvs learn forecast for it, or 0.3 px
    const LearnedForecast f = readLearnedForecast(a.model);
    o.change.noise_px = f.known() ? f.usualPx() : 0.3;
    if (!a.quiet && !a.no_change)
      std::cerr << "dvs servo: the change detector takes the model's usual error as " << o.change.noise_px << " px ("
                << (!f.known()                   ? "no forecast in the model: the default"
                    : f.usualPx() > f.meanPx() ? "its training error, above its forecast by dvs learn"
                                               : "its forecast by dvs learn")
                << ")\n";
  }
  const LearnedForecast had = readLearnedForecast(a.model);
  std::unique_ptr<Controller> law;
  std::vector<std::string> names;
  for (const Camera& c : m.cameras) names.push_back(c.name);
  int features = m.numFeatures();
  if (a.durable) {
    for (const std::string& spec : a.new_cameras) {
      o.new_cameras.push_back(parseNewCamera(spec));
      for (const std::string& n : names)
        if (n == o.new_cameras.back().name)
          throw std::invalid_argument("--new-camera '" + spec + "': the model already has a camera '" + n + "'");
      names.push_back(o.new_cameras.back().name);
    }
    o.new_features = a.new_features;
    features += a.new_features;
    DurableOptions d = liveDurableOptions();
    // A replay (frames from a file) comes faster than the fits: each frame waits for them, so
    // that the same frames give the same events and models and no fit is lost at the end.
    const bool replay = !a.fit_inline && !a.fit_background && stdinIsAFile();
    d.background_fits = !a.fit_inline && !replay;
    if (replay && !a.quiet)
      std::cerr << "dvs servo: the frames come from a file (a replay): each frame waits for its re-learning fits, "
                   "as --fit-inline (--fit-background runs them beside the frames, as live)\n";
    d.detector.noise_px = o.change.noise_px;
    if (had.known() && had.expected_ratio >= 1) d.model_ratio = had.expected_ratio;
    d.tag_corners = !a.ids.empty() && a.map.empty();  // the default map: tag k's corners are 4k .. 4k+3
    const double gain = a.gain, damping = o.damping;
    const int min_features = a.min_features;
    law = makeDurableController(
        m, [=](const Model& mm) { return makeDlsController(mm, gain, damping, min_features); }, d);
    o.watch_changes = false;  // the durable controller watches with its own detector
  }
  LiveServo servo(m, target, o, std::move(law), target_q);
  const auto* durable = a.durable ? dynamic_cast<const DurableController*>(&servo.controller()) : nullptr;
  std::size_t events_seen = 0;
  long refits = 0;
  FrameReader reader(m, a, names, features);
  LineReader lines;
  LiveFrame frame;
  std::string text;
  long line = 0;
  bool timed_out = false;
  std::map<std::string, long> stops;
  long commands = 0;
  for (;;) {
    const int r = lines.next(text, a.timeout);
    if (r < 0) break;
    if (r == 0) {
      if (!timed_out) {  // once per silence: the robot has already been told to stop
        std::ostringstream d;
        d << "no frame for " << a.timeout << " s";
        writeCommand(servo.stop(servo.last().t, "timeout"), d.str());
        ++stops["timeout"];
        timed_out = true;
      }
      continue;
    }
    timed_out = false;
    ++line;
    if (text.find_first_not_of(" \t") == std::string::npos) continue;
    const Parsed p = reader.parse(text, line, frame);
    ++commands;
    if (!p.ok) {
      if (!a.quiet) std::cerr << "dvs servo: " << p.detail << "\n";
      writeCommand(servo.stop(std::isfinite(p.t) ? p.t : servo.last().t, p.reason), p.detail);
      ++stops[p.reason];
      continue;
    }
    const LiveCommand& c = servo.step(frame, wallSeconds());
    std::string detail;
    if (c.stop) {
      ++stops[c.reason];
      std::ostringstream d;
      d.precision(12);
      d << "stdin:" << line << ": ";
      if (std::string(c.reason) == "features_lost")
        d << c.matched << " features match the target, at least " << o.min_features << " needed";
      else if (std::string(c.reason) == "out_of_order")
        d << "time stamp " << frame.t << " is not after the previous frame's";
      else if (std::string(c.reason) == "stale")
        d << "the frame is " << wallSeconds() - frame.t << " s old (--max-age " << o.max_age << ")";
      else
        d << c.reason;
      detail = d.str();
    }
    writeCommand(c, detail);
    if (c.change_event) writeChangeEvent(c, m, servo.changeDetector());
    if (durable) {
      const std::vector<DurableEvent>& ev = durable->log().events;
      for (; events_seen < ev.size(); ++events_seen) {
        const DurableEvent& e = ev[events_seen];
        writeDurableEvent(e, c);
        if (!a.quiet) std::cerr << "dvs servo: " << toString(e.what) << " (" << toString(e.module) << "): " << e.detail << "\n";
        if ((e.what == DurableAction::Refit || e.what == DurableAction::Refined) && durable->model()) {
          ++refits;
          if (!a.save_model.empty()) saveDurableModel(a.save_model, a.model, *durable->model(), e, had);
        }
      }
    }
  }
  if (!a.quiet) {
    std::cerr << "dvs servo: " << commands << " frames";
    for (const auto& [why, n] : stops) std::cerr << ", " << n << " stopped (" << why << ")";
    const LiveCommand& c = servo.last();
    if (std::isfinite(c.error_px)) std::cerr << "; last error " << c.error_px << " px";
    if (durable) {
      std::cerr << "; " << refits << " re-learning(s)";
      if (refits && !a.save_model.empty()) std::cerr << ", the model now in " << a.save_model;
    }
    std::cerr << "\n";
    if (durable && durable->fitting())
      std::cerr << "dvs servo: the input ended while a re-learning fit ran in the background: its result is not "
                   "used (--fit-inline waits for each fit, as a replay of recorded frames wants; it is the default "
                   "when standard input is a file)\n";
  }
  if (!servo.halted().empty()) {  // the robot was stopped for good: a supervising script must know
    if (!a.quiet)
      std::cerr << "dvs servo: the durable controller stopped the robot for good (" << servo.halted()
                << "): check the cell, then start dvs servo again\n";
    return 3;
  }
  return 0;
}

constexpr const char* kServoFooter =
    "The live servo loop for a real robot: reads frames as JSON Lines on standard input and writes one\n"
    "joint-velocity command per frame as JSON Lines on standard output (flushed at once).\n"
    "Frame:   {\"t\": seconds, \"q\": [rad, ...], \"obs\": [[camera, feature, u, v], ...]}\n"
    "     or  {\"t\": ..., \"q\": [...], \"images\": {\"CAMERA\": \"file.png\", ...}} (tags detected here; needs --ids)\n"
    "Command: {\"type\":\"command\",\"frame\":N,\"t\":..,\"qdot\":[rad/s, ...],\"stop\":false,\"error_px\":..,\"matched\":..,\n"
    "          \"converged\":..,\"limited\":..}; on a stop, qdot is zero and \"reason\" is one of nan_input,\n"
    "          bad_frame, out_of_order, stale, features_lost, nan_command, timeout (\"detail\" says more);\n"
    "          a refused frame's \"t\" is its own when it has one, else the last frame's.\n"
    "Event:   {\"type\":\"event\",\"event\":\"change\",\"cameras\":[..],\"suggestion\":\"dvs refit ...\",...} when the\n"
    "          model's prediction error says the world changed (a bumped camera, a new tool).\n"
    "Control: qdot = -gain (J^T J + damping^2 I)^-1 J^T (s - s*), J the model's feature Jacobian, then limited\n"
    "to --max-speed and --max-accel. Ends at the end of input: exit 0, or 3 when --durable stopped the robot\n"
    "for good (below).\n"
    "--durable: when the world changes (a bumped or refocused camera, a new camera, a new marker, changed\n"
    "links), the robot holds still, moves by itself through a few waypoints near where it stopped (within\n"
    "the limits) when it needs new views, re-learns only what changed, and servos on. Its steps are events:\n"
    "          {\"type\":\"event\",\"event\":\"detected\"|\"refit\"|\"escalated\"|\"verified\"|\"refined\"|\"failed\"|\"lost\"|\"stalled\",\n"
    "           \"module\":\"camera_pose\"|..|null,\"cameras\":[..],\"detail\":..}; a refit adds \"samples\", \"seconds\",\n"
    "          \"error_before_px\", \"error_after_px\", \"forecast_ratio\", \"prior_scale\" (above 1: the\n"
    "          frames say the camera or links moved further than a bump). A change it cannot explain stops the\n"
    "          robot for good (reason unexplained_change; marker_lost when nothing is seen for 20 frames;\n"
    "          arm_stalled when the arm, asked to move for a new view, stays put for 30 frames).\n"
    "          A target given as joints is predicted again by each new model; one given as pixels stays.\n"
    "          The fits run in the background: every frame is answered meanwhile, the robot held still while\n"
    "          it decides (a pose refit takes about 1 ms, a full re-learn about 0.4 s), servoing on while it\n"
    "          refines. --fit-inline makes each frame wait for its fits instead, as a replay of recorded\n"
    "          frames wants: the same frames then give the same events and models.";

CommandRegistrar servo_command(
    "servo", "The live servo loop for a real robot: frames as JSON Lines on stdin, joint-velocity commands on stdout",
    [](CLI::App& sub) -> std::function<int()> {
      sub.footer(kServoFooter);
      auto a = std::make_shared<ServoArgs>();
      sub.add_option("--model,-m", a->model, "Learned model (durablevs-model/1 or /2)")->required();
      sub.add_option("--target", a->target,
                     "Target as JSON: {\"obs\": [[camera, feature, u, v], ...]} (pixels), or {\"q\": [...]} (joints,\n"
                     "turned into pixels by the model); a dataset sample line will do")
          ->required();
      sub.add_option("--gain", a->gain, "Control gain (1/s, default 0.5)");
      sub.add_option("--max-speed", a->max_speed, "Largest joint speed, rad/s: one value or one per joint (default 0.5)")
          ->delimiter(',');
      sub.add_option("--max-accel", a->max_accel, "Largest joint acceleration, rad/s^2: one value or one per joint (default 2)")
          ->delimiter(',');
      sub.add_option("--period", a->period, "Time step assumed before the second frame (s, default 0.1)");
      sub.add_option("--timeout", a->timeout, "Stop when no frame came for this long (s, default 1; 0: wait forever)");
      sub.add_option("--max-age", a->max_age,
                     "Stop on frames older than this (s; \"t\" must then be the wall clock, seconds since 1970; default 0: no check)");
      sub.add_option("--min-features", a->min_features, "Stop when fewer features match the target (default 4)");
      sub.add_option("--tolerance", a->tolerance, "\"converged\" below this mean pixel error (default 1)");
      sub.add_option("--noise-px", a->noise_px,
                     "The model's usual pixel error, for the change detector (default: the forecast dvs learn wrote in "
                     "the model, else 0.3)")
          ->check(dvs::app::Finite & CLI::PositiveNumber);
      sub.add_flag("--no-change-detector", a->no_change, "Do not watch for changes of the world");
      sub.add_flag("--durable", a->durable,
                   "Re-learn what changed when the world changes, and servo on (see below; the robot moves by itself "
                   "for a few frames to re-learn)");
      sub.add_flag("--fit-inline", a->fit_inline,
                   "With --durable: each frame waits for its re-learning fits (a replay: the same frames give the "
                   "same events; the default when standard input is a file; else the fits run in the background and "
                   "every frame is answered meanwhile)");
      sub.add_flag("--fit-background", a->fit_background,
                   "With --durable: the fits run beside the frames even when standard input is a file (as live)")
          ->excludes("--fit-inline");
      sub.add_option("--save-model", a->save_model,
                     "With --durable: write the model here after every re-learning (atomically; the model given stays)");
      sub.add_option("--new-camera", a->new_cameras,
                     "With --durable: a camera that may join, NAME:WIDTHxHEIGHT (repeat in index order; its detections "
                     "are camera <model's cameras> + k)");
      sub.add_option("--new-ids", a->new_ids,
                     "With --durable and --ids: tags of a marker that may replace it (or join it), their corners "
                     "features after the model's (with --map, mapped there by it)")
          ->delimiter(',');
      sub.add_option("--new-features", a->new_features,
                     "With --durable: feature indices after the model's a new marker may use (default 64)")
          ->check(CLI::Range(0, 4096));
      sub.add_option("--ids", a->ids, "Tag ids on the marker, for frames with images (as dvs detect)")->delimiter(',');
      sub.add_option("--family", a->family, "Tag family for frames with images (default tag36h11)");
      sub.add_option("--map", a->map, "Corner to feature map for frames with images (as dvs detect)");
      sub.add_flag("--quiet,-q", a->quiet, "Nothing on stderr");
      return [a] { return runServo(*a); };
    });

}  // namespace
}  // namespace dvs::app
