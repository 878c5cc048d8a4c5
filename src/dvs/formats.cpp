#include "dvs/formats.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unistd.h>
#include <vector>

#include "dvs/json_file.hpp"
#include "util.hpp"

namespace dvs {
namespace {

using json = nlohmann::json;

[[noreturn]] void fail(const std::string& path, std::size_t line, const std::string& msg) {
  std::ostringstream s;
  s << path;
  if (line > 0) s << ":" << line;
  s << ": " << msg;
  throw FormatError(s.str());
}

double number(const json& v, const std::string& path, std::size_t line, const std::string& key) {
  if (!v.is_number()) fail(path, line, "\"" + key + "\" must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(path, line, "\"" + key + "\" is not finite");
  return x;
}

// An exact integer in [lo, hi]: no truncation to 32 bits, no 2^64-1 read as -1. `what`
// names the value inside "key" when the key is a container ("camera index" of "obs[3]").
int integer(const json& v, const std::string& path, std::size_t line, const std::string& key, long long lo,
            long long hi, const std::string& what = "") {
  const std::string name = "\"" + key + "\"" + (what.empty() ? "" : ": " + what);
  if (!v.is_number_integer()) fail(path, line, name + " must be an integer, got " + v.dump());
  // nlohmann keeps a non-negative integer as unsigned (up to 2^64-1), a negative one as signed
  bool in;
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    in = u <= static_cast<std::uint64_t>(hi) && static_cast<long long>(u) >= lo;
  } else {
    const std::int64_t x = v.get<std::int64_t>();
    in = x >= lo && x <= hi;
  }
  if (!in)
    fail(path, line, name + (what.empty() ? ": " : " ") + v.dump() + " out of range (" + std::to_string(lo) + ".." +
                         std::to_string(hi) + ")");
  return static_cast<int>(v.get<std::int64_t>());
}

// `where` names the enclosing object in the message ("cameras[1]"), empty at the top level.
const json& member(const json& o, const char* key, const std::string& path, std::size_t line,
                   const std::string& where = "") {
  auto it = o.find(key);
  if (it == o.end()) fail(path, line, "missing key \"" + (where.empty() ? "" : where + ".") + key + "\"");
  return *it;
}

std::string cameraName(const json& o, std::size_t c, const std::string& path, std::size_t line,
                       const std::vector<std::string>& before) {
  auto nm = o.find("name");
  if (nm != o.end() && !nm->is_string())
    fail(path, line, "\"cameras[" + std::to_string(c) + "].name\" must be a string");
  const std::string name = nm != o.end() ? nm->get<std::string>() : "camera" + std::to_string(c);
  for (const std::string& b : before)
    if (b == name) fail(path, line, "\"cameras[" + std::to_string(c) + "].name\": camera name \"" + name + "\" is used twice");
  return name;
}


template <int N>
Eigen::Matrix<double, N, 1> fixedVector(const json& v, const std::string& path, std::size_t line,
                                        const std::string& key) {
  if (!v.is_array() || v.size() != N)
    fail(path, line, "\"" + key + "\" must be an array of " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> x;
  for (int i = 0; i < N; ++i) x[i] = number(v[i], path, line, key + "[" + std::to_string(i) + "]");
  return x;
}

// A focal length of camera `key` (pixels): finite and > 0, as the pinhole projection
// u = fx X/Z + cx assumes; a mirrored or zero focal length is refused, naming the camera.
double focalLength(const json& cam, const char* name, const std::string& path, const std::string& key,
                   const std::string& cam_name) {
  const json& v = member(cam, name, path, 0, key);
  const std::string k = key + "." + name;
  const double f = number(v, path, 0, k);
  if (!(f > 0))
    fail(path, 0, "\"" + k + "\" (camera \"" + cam_name + "\") must be > 0 (a focal length in pixels), got " + v.dump());
  return f;
}

// Where nlohmann stopped reading a text that is valid JSON syntax but holds a value it refuses
// (a number beyond a double, 1e999): the byte offset and the key path of that value
// ("cameras[1].fx"), so that the message can name the key and not only the file.
class JsonLocator : public json::json_sax_t {
 public:
  std::size_t byte = 0;
  std::string where;

  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override { return push(false); }
  bool key(string_t& k) override {
    levels_.back().key = k;
    return true;
  }
  bool end_object() override { return pop(); }
  bool start_array(std::size_t) override { return push(true); }
  bool end_array() override { return pop(); }
  bool parse_error(std::size_t position, const std::string&, const json::exception&) override {
    byte = position;
    for (std::size_t i = 0; i < levels_.size(); ++i) {
      const Level& l = levels_[i];
      where += l.array ? "[" + std::to_string(l.index) + "]" : (i ? "." : "") + l.key;
    }
    return false;
  }

 private:
  struct Level {
    bool array;
    std::size_t index = 0;
    std::string key;
  };
  std::vector<Level> levels_;
  bool value() {
    if (!levels_.empty() && levels_.back().array) ++levels_.back().index;
    return true;
  }
  bool push(bool array) {
    levels_.push_back({array, 0, ""});
    return true;
  }
  bool pop() {
    levels_.pop_back();
    return value();
  }
};

std::size_t lineOfByte(const std::string& text, std::size_t byte) {
  std::size_t line = 1;
  for (std::size_t i = 0; i < std::min<std::size_t>(byte, text.size()); ++i) line += text[i] == '\n';
  return line;
}
}  // namespace

std::string jsonSyntaxError(const std::string& text, std::size_t byte, const std::string& what, std::size_t& line) {
  // byte counts the characters read, the one in error the last: at index byte - 1
  const std::size_t at = std::min<std::size_t>(byte > 0 ? byte - 1 : 0, text.size());
  line = lineOfByte(text, at);
  const std::size_t newline = at == 0 ? std::string::npos : text.rfind('\n', at - 1);
  const std::size_t column = newline == std::string::npos ? at + 1 : at - newline;
  // nlohmann's own position is "at line L, column C: " (in the text it was given), or absent
  const std::size_t pos = what.find(", column ");
  const std::size_t colon = pos == std::string::npos ? pos : what.find(": ", pos);
  const std::string reason = colon == std::string::npos ? what : what.substr(colon + 2);
  return "malformed JSON at column " + std::to_string(column) + ": " + reason;
}

json parseJsonText(const std::string& text, const std::string& path, std::size_t line) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    std::size_t in_text = 1;
    const std::string message = jsonSyntaxError(text, e.byte, e.what(), in_text);
    fail(path, line > 0 ? line : in_text, message);
  } catch (const json::exception& e) {  // valid syntax, a value refused: e.g. a number beyond a double (1e999)
    JsonLocator at;
    json::sax_parse(text, &at);
    fail(path, line > 0 ? line : lineOfByte(text, at.byte),
         (at.where.empty() ? "" : "\"" + at.where + "\": ") + "bad JSON value (not a finite number?): " + e.what());
  }
}

std::string readWholeFile(const std::string& path, const std::string& kind) {
  std::ifstream in(path);
  if (!in) fail(path, 0, "cannot open " + kind + " file");
  std::stringstream buf;
  buf << in.rdbuf();
  return buf.str();
}

json readJsonFile(const std::string& path, const std::string& kind) {
  return parseJsonText(readWholeFile(path, kind), path);
}

namespace {

std::string jsonNumberArray(const double* x, int n) {
  std::ostringstream s;
  s.precision(17);
  s << "[";
  for (int i = 0; i < n; ++i) s << (i ? "," : "") << x[i];
  s << "]";
  return s.str();
}

}  // namespace

std::size_t Dataset::numObservations() const {
  std::size_t n = 0;
  for (const Sample& s : samples) n += s.obs.size();
  return n;
}

Dataset detail::firstSamples(const Dataset& d, int n) {
  Dataset out = d;
  out.samples.resize(std::min(d.samples.size(), static_cast<std::size_t>(std::max(n, 0))));
  return out;
}

std::vector<int> detail::sampleViews(const Dataset& d) {
  // the first samples of each view, by their first joint: a sample is compared only with those
  // within 1 mrad of it there
  std::multimap<double, int> firsts;
  std::vector<int> view(d.samples.size());
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    const Eigen::VectorXd& q = d.samples[k].q;
    int found = -1;
    if (q.size() > 0)
      for (auto it = firsts.lower_bound(q[0] - 1e-3); it != firsts.end() && it->first <= q[0] + 1e-3; ++it)
        if ((found < 0 || it->second < found) && sameView(d.samples[it->second].q, q)) found = it->second;
    if (found < 0) {
      found = static_cast<int>(k);
      firsts.emplace(q.size() > 0 ? q[0] : 0.0, found);
    }
    view[k] = found;
  }
  return view;
}

bool enoughDetections(const Sample& s, int features) {
  std::vector<char> seen(static_cast<std::size_t>(std::max(features, 0)), 0);
  int distinct = 0;
  for (const Observation& ob : s.obs)
    if (ob.feature >= 0 && ob.feature < features && !seen[static_cast<std::size_t>(ob.feature)]) {
      seen[static_cast<std::size_t>(ob.feature)] = 1;
      ++distinct;
    }
  return features > 0 && 2 * distinct >= features && static_cast<int>(s.obs.size()) >= std::min(4, features);
}

std::string checkSquares(const std::vector<Square>& squares, int features) {
  std::vector<int> owner(static_cast<std::size_t>(std::max(features, 0)), -1);
  for (std::size_t k = 0; k < squares.size(); ++k)
    for (int j : squares[k]) {
      const std::string key = "squares[" + std::to_string(k) + "]";
      if (j < 0 || j >= features)
        return key + ": feature " + std::to_string(j) + " is not in 0.." + std::to_string(features - 1);
      if (owner[j] == static_cast<int>(k)) return key + ": feature " + std::to_string(j) + " is named twice";
      if (owner[j] >= 0)
        return key + ": feature " + std::to_string(j) + " is already a corner of squares[" +
               std::to_string(owner[j]) + "]";
      owner[j] = static_cast<int>(k);
    }
  return "";
}

std::vector<Square> tagCornerSquares(int features) {
  std::vector<Square> out;
  for (int k = 0; 4 * k + 3 < features; ++k) out.push_back({4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3});
  return out;
}

Dataset readDataset(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw FormatError(path + ": cannot open dataset file");
  Dataset d;
  std::string text;
  std::size_t line = 0;
  bool header = false;
  while (std::getline(in, text)) {
    ++line;
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;  // blank line
    const json j = parseJsonText(text, path, line);
    if (!j.is_object()) fail(path, line, "expected a JSON object");
    if (!header) {
      const json& f = member(j, "format", path, line);
      if (!f.is_string() || f.get<std::string>() != "durablevs-dataset/1")
        fail(path, line, "\"format\" must be \"durablevs-dataset/1\", got " + f.dump());
      d.dof = integer(member(j, "dof", path, line), path, line, "dof", 1, kMaxDof);
      d.features = integer(member(j, "features", path, line), path, line, "features", 1, kMaxFeatures);
      const json& cams = member(j, "cameras", path, line);
      if (!cams.is_array() || cams.empty()) fail(path, line, "\"cameras\" must be a non-empty array");
      if (cams.size() > static_cast<std::size_t>(kMaxCameras))
        fail(path, line, "\"cameras\": " + std::to_string(cams.size()) + " cameras, at most " +
                             std::to_string(kMaxCameras) + " are supported");
      std::vector<std::string> names;
      for (std::size_t c = 0; c < cams.size(); ++c) {
        const std::string key = "cameras[" + std::to_string(c) + "]";
        if (!cams[c].is_object()) fail(path, line, "\"" + key + "\" must be an object");
        CameraInfo ci;
        ci.name = cameraName(cams[c], c, path, line, names);
        names.push_back(ci.name);
        ci.width = integer(member(cams[c], "width", path, line, key), path, line, key + ".width", 1, kMaxImageSide);
        ci.height = integer(member(cams[c], "height", path, line, key), path, line, key + ".height", 1, kMaxImageSide);
        d.cameras.push_back(ci);
      }
      if (auto sq = j.find("squares"); sq != j.end()) {
        if (!sq->is_array()) fail(path, line, "\"squares\" must be an array of [j0, j1, j2, j3]");
        for (std::size_t k = 0; k < sq->size(); ++k) {
          const std::string key = "squares[" + std::to_string(k) + "]";
          const json& e = (*sq)[k];
          if (!e.is_array() || e.size() != 4) fail(path, line, "\"" + key + "\" must be [j0, j1, j2, j3]");
          Square q;
          for (int a = 0; a < 4; ++a) q[a] = integer(e[a], path, line, key, 0, d.features - 1, "feature index");
          d.squares.push_back(q);
        }
        if (const std::string e = checkSquares(d.squares, d.features); !e.empty()) fail(path, line, e);
      }
      header = true;
      continue;
    }
    Sample s;
    const json& q = member(j, "q", path, line);
    if (!q.is_array()) fail(path, line, "\"q\" must be an array");
    if (static_cast<int>(q.size()) != d.dof)
      fail(path, line, "\"q\" has " + std::to_string(q.size()) + " joints, the header says dof " + std::to_string(d.dof));
    s.q.resize(d.dof);
    for (int i = 0; i < d.dof; ++i) {
      s.q[i] = number(q[i], path, line, "q[" + std::to_string(i) + "]");
      if (std::abs(s.q[i]) > kMaxJointRad)
        fail(path, line, "\"q[" + std::to_string(i) + "]\": " + q[i].dump() + " rad is not a joint angle (|q| <= " +
                             std::to_string(static_cast<int>(kMaxJointRad)) + ")");
    }
    if (auto t = j.find("t"); t != j.end() && t->is_number()) s.t = t->get<double>();
    const json& obs = member(j, "obs", path, line);
    if (!obs.is_array()) fail(path, line, "\"obs\" must be an array");
    s.obs.reserve(obs.size());
    for (std::size_t k = 0; k < obs.size(); ++k) {
      const std::string key = "obs[" + std::to_string(k) + "]";
      const json& o = obs[k];
      if (!o.is_array() || o.size() != 4) fail(path, line, "\"" + key + "\" must be [camera, feature, u, v]");
      Observation ob;
      ob.camera = integer(o[0], path, line, key, 0, d.numCameras() - 1, "camera index");
      ob.feature = integer(o[1], path, line, key, 0, d.features - 1, "feature index");
      ob.u = number(o[2], path, line, key + "[2] (u)");
      ob.v = number(o[3], path, line, key + "[3] (v)");
      s.obs.push_back(ob);
    }
    d.samples.push_back(std::move(s));
  }
  if (!header) throw FormatError(path + ": empty dataset file (no header line)");
  return d;
}

void writeDataset(const std::string& path, const Dataset& d) {
  // what readDataset would refuse is not written
  if (d.dof < 1 || d.dof > kMaxDof || d.features < 1 || d.features > kMaxFeatures || d.cameras.empty() ||
      d.numCameras() > kMaxCameras)
    throw std::invalid_argument(path + ": dataset shape out of range (dof " + std::to_string(d.dof) + ", features " +
                                std::to_string(d.features) + ", cameras " + std::to_string(d.numCameras()) + ")");
  if (const std::string e = checkSquares(d.squares, d.features); !e.empty())
    throw std::invalid_argument(path + ": " + e);
  for (std::size_t k = 0; k < d.samples.size(); ++k) {
    const Sample& smp = d.samples[k];
    bool ok = smp.q.size() == d.dof && smp.q.allFinite() && smp.q.cwiseAbs().maxCoeff() <= kMaxJointRad;
    for (const Observation& o : smp.obs) ok = ok && std::isfinite(o.u) && std::isfinite(o.v);
    if (!ok)
      throw std::invalid_argument(path + ": sample " + std::to_string(k) +
                                  " has a non-finite or out-of-range number; refusing to write a dataset that "
                                  "cannot be read back");
  }
  std::ostringstream s;
  s.precision(10);
  s << "{\"format\":\"durablevs-dataset/1\",\"dof\":" << d.dof << ",\"features\":" << d.features << ",\"cameras\":[";
  for (int c = 0; c < d.numCameras(); ++c)
    s << (c ? "," : "") << "{\"name\":" << json(d.cameras[c].name).dump() << ",\"width\":" << d.cameras[c].width
      << ",\"height\":" << d.cameras[c].height << "}";
  s << "]";
  if (!d.squares.empty()) {
    s << ",\"squares\":[";
    for (std::size_t k = 0; k < d.squares.size(); ++k) {
      const Square& q = d.squares[k];
      s << (k ? "," : "") << "[" << q[0] << "," << q[1] << "," << q[2] << "," << q[3] << "]";
    }
    s << "]";
  }
  s << "}\n";
  for (const Sample& smp : d.samples) {
    s << "{\"q\":" << jsonNumberArray(smp.q.data(), static_cast<int>(smp.q.size()));
    if (smp.t != 0) s << ",\"t\":" << smp.t;
    s << ",\"obs\":[";
    for (std::size_t k = 0; k < smp.obs.size(); ++k) {
      const Observation& o = smp.obs[k];
      s << (k ? "," : "") << "[" << o.camera << "," << o.feature << "," << o.u << "," << o.v << "]";
    }
    s << "]}\n";
  }
  writeFileAtomic(path, s.str());
}

Model readModel(const std::string& path) {
  const std::string text = readWholeFile(path, "model");
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw FormatError(path + ": empty model file");
  const json j = parseJsonText(text, path);
  if (!j.is_object()) fail(path, 0, "expected a JSON object");
  const json& f = member(j, "format", path, 0);
  // format 2 is format 1 with an optional lens distortion per camera; a reader of format 1
  // refuses it by its name instead of reading distorted cameras as pinhole ones
  if (!f.is_string() || (f.get<std::string>() != "durablevs-model/1" && f.get<std::string>() != "durablevs-model/2"))
    fail(path, 0, "\"format\" must be \"durablevs-model/1\" or \"durablevs-model/2\", got " + f.dump());
  const bool lenses = f.get<std::string>() == "durablevs-model/2";
  Model m;
  const int dof = integer(member(j, "dof", path, 0), path, 0, "dof", 1, kMaxDof);
  m.base = fixedVector<6>(member(j, "base", path, 0), path, 0, "base");
  const json& dh = member(j, "dh", path, 0);
  if (!dh.is_array() || static_cast<int>(dh.size()) != dof)
    fail(path, 0, "\"dh\" must have " + std::to_string(dof) + " rows (dof)");
  m.dh.resize(dof, 4);
  for (int i = 0; i < dof; ++i)
    m.dh.row(i) = fixedVector<4>(dh[i], path, 0, "dh[" + std::to_string(i) + "]").transpose();
  const json& feats = member(j, "features", path, 0);
  if (!feats.is_array() || feats.empty()) fail(path, 0, "\"features\" must be a non-empty array");
  if (feats.size() > static_cast<std::size_t>(kMaxFeatures))
    fail(path, 0, "\"features\": " + std::to_string(feats.size()) + " features, at most " + std::to_string(kMaxFeatures));
  m.features.resize(3, static_cast<int>(feats.size()));
  for (std::size_t k = 0; k < feats.size(); ++k)
    m.features.col(static_cast<int>(k)) = fixedVector<3>(feats[k], path, 0, "features[" + std::to_string(k) + "]");
  const json& cams = member(j, "cameras", path, 0);
  if (!cams.is_array() || cams.empty()) fail(path, 0, "\"cameras\" must be a non-empty array");
  if (cams.size() > static_cast<std::size_t>(kMaxCameras))
    fail(path, 0, "\"cameras\": " + std::to_string(cams.size()) + " cameras, at most " + std::to_string(kMaxCameras));
  std::vector<std::string> names;
  for (std::size_t c = 0; c < cams.size(); ++c) {
    const std::string key = "cameras[" + std::to_string(c) + "]";
    const json& o = cams[c];
    if (!o.is_object()) fail(path, 0, "\"" + key + "\" must be an object");
    Camera k;
    k.name = cameraName(o, c, path, 0, names);
    names.push_back(k.name);
    k.width = integer(member(o, "width", path, 0, key), path, 0, key + ".width", 1, kMaxImageSide);
    k.height = integer(member(o, "height", path, 0, key), path, 0, key + ".height", 1, kMaxImageSide);
    k.fx = focalLength(o, "fx", path, key, k.name);
    k.fy = focalLength(o, "fy", path, key, k.name);
    k.cx = number(member(o, "cx", path, 0, key), path, 0, key + ".cx");
    k.cy = number(member(o, "cy", path, 0, key), path, 0, key + ".cy");
    k.extrinsics = fixedVector<6>(member(o, "extrinsics", path, 0, key), path, 0, key + ".extrinsics");
    if (o.contains("distortion")) {
      if (!lenses)
        fail(path, 0, "\"" + key + ".distortion\": a lens distortion needs \"format\": \"durablevs-model/2\"");
      k.distortion = fixedVector<4>(o["distortion"], path, 0, key + ".distortion");
    }
    m.cameras.push_back(k);
  }
  try {
    m.validate();
  } catch (const std::invalid_argument& e) {
    fail(path, 0, e.what());
  }
  return m;
}

void writeModel(const std::string& path, const Model& m, const std::string& extra_json) {
  json j = json::object();
  if (!extra_json.empty()) {
    j = json::parse(extra_json);
    if (!j.is_object()) throw std::invalid_argument("writeModel: extra must be a JSON object");
  }
  try {
    m.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": refusing to write an invalid model: " + e.what());
  }
  if (m.dof() > kMaxDof || m.numFeatures() > kMaxFeatures || m.numCameras() > kMaxCameras)
    throw std::invalid_argument(path + ": refusing to write a model larger than the readers accept");
  bool lenses = false;
  for (const Camera& c : m.cameras) lenses = lenses || c.distorted();
  j["format"] = lenses ? "durablevs-model/2" : "durablevs-model/1";
  j["dof"] = m.dof();
  j["base"] = std::vector<double>(m.base.data(), m.base.data() + 6);
  j["dh"] = json::array();
  for (int i = 0; i < m.dof(); ++i) j["dh"].push_back({m.dh(i, 0), m.dh(i, 1), m.dh(i, 2), m.dh(i, 3)});
  j["features"] = json::array();
  for (int k = 0; k < m.numFeatures(); ++k)
    j["features"].push_back({m.features(0, k), m.features(1, k), m.features(2, k)});
  j["cameras"] = json::array();
  for (const Camera& c : m.cameras) {
    j["cameras"].push_back({{"name", c.name},
                            {"width", c.width},
                            {"height", c.height},
                            {"fx", c.fx},
                            {"fy", c.fy},
                            {"cx", c.cx},
                            {"cy", c.cy},
                            {"extrinsics", std::vector<double>(c.extrinsics.data(), c.extrinsics.data() + 6)}});
    if (c.distorted()) j["cameras"].back()["distortion"] = std::vector<double>(c.distortion.data(), c.distortion.data() + 4);
  }
  writeFileAtomic(path, j.dump(1) + "\n");
}

std::vector<int> readUnplacedFeatures(const std::string& path) {
  const Model m = readModel(path);  // the file is valid, so it parses
  std::ifstream in(path);
  const json j = json::parse(in);
  std::vector<int> out;
  if (!j.contains("unplaced_features")) return out;
  const json& u = j["unplaced_features"];
  if (!u.is_array()) fail(path, 0, "\"unplaced_features\" must be an array of feature indices");
  for (const json& v : u) {
    out.push_back(integer(v, path, 0, "unplaced_features", 0, m.numFeatures() - 1, "feature index"));
  }
  return out;
}

LearnedForecast readLearnedForecast(const std::string& path) {
  LearnedForecast f;
  std::ifstream in(path);
  const json j = json::parse(in, nullptr, false);
  if (!j.is_object() || !j.contains("learned") || !j["learned"].is_object()) return f;
  const json& l = j["learned"];
  if (l.contains("expected_ratio") && l["expected_ratio"].is_number()) f.expected_ratio = l["expected_ratio"].get<double>();
  if (l.contains("noise_px") && l["noise_px"].is_number()) f.noise_px = l["noise_px"].get<double>();
  if (l.contains("train_mean_px") && l["train_mean_px"].is_number()) f.train_mean_px = l["train_mean_px"].get<double>();
  if (l.contains("camera_expected_ratio") && l["camera_expected_ratio"].is_array())
    for (const json& v : l["camera_expected_ratio"])
      f.camera_expected_ratio.push_back(v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN());
  return f;
}

void checkCompatible(const Model& m, const Dataset& d, const std::string& model_path, const std::string& data_path) {
  if (m.dof() != d.dof)
    throw FormatError(data_path + ": dof " + std::to_string(d.dof) + " does not match the model's " +
                      std::to_string(m.dof()) + " (" + model_path + ")");
  if (m.numFeatures() != d.features)
    throw FormatError(data_path + ": " + std::to_string(d.features) + " features, the model " + model_path + " has " +
                      std::to_string(m.numFeatures()));
  if (m.numCameras() != d.numCameras())
    throw FormatError(data_path + ": " + std::to_string(d.numCameras()) + " cameras, the model " + model_path +
                      " has " + std::to_string(m.numCameras()));
  // pixels of another image size are not the model's pixels (its focal lengths and principal
  // points are in the image it learned from)
  for (int c = 0; c < m.numCameras(); ++c) {
    const CameraInfo& dc = d.cameras[c];
    const Camera& mc = m.cameras[c];
    if (dc.width != mc.width || dc.height != mc.height)
      throw FormatError(data_path + ": camera " + std::to_string(c) + " ('" + dc.name + "') has " +
                        std::to_string(dc.width) + "x" + std::to_string(dc.height) + " images, the model " +
                        model_path + "'s camera " + std::to_string(c) + " ('" + mc.name + "') " +
                        std::to_string(mc.width) + "x" + std::to_string(mc.height));
  }
}

}  // namespace dvs
