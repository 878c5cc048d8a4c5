#include "dvs/formats.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unistd.h>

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

int integer(const json& v, const std::string& path, std::size_t line, const std::string& key) {
  if (!v.is_number_integer()) fail(path, line, "\"" + key + "\" must be an integer");
  return v.get<int>();
}

const json& member(const json& o, const char* key, const std::string& path, std::size_t line) {
  auto it = o.find(key);
  if (it == o.end()) fail(path, line, std::string("missing key \"") + key + "\"");
  return *it;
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

json parseJson(const std::string& text, const std::string& path, std::size_t line) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    fail(path, line, std::string("malformed JSON: ") + e.what());
  } catch (const json::exception& e) {  // e.g. a number too large for a double (1e999)
    fail(path, line, std::string("bad JSON value (not a finite number?): ") + e.what());
  }
}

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
    const json j = parseJson(text, path, line);
    if (!j.is_object()) fail(path, line, "expected a JSON object");
    if (!header) {
      const json& f = member(j, "format", path, line);
      if (!f.is_string() || f.get<std::string>() != "durablevs-dataset/1")
        fail(path, line, "\"format\" must be \"durablevs-dataset/1\", got " + f.dump());
      d.dof = integer(member(j, "dof", path, line), path, line, "dof");
      d.features = integer(member(j, "features", path, line), path, line, "features");
      if (d.dof < 1 || d.dof > 64) fail(path, line, "\"dof\" must be between 1 and 64");
      if (d.features < 1) fail(path, line, "\"features\" must be at least 1");
      const json& cams = member(j, "cameras", path, line);
      if (!cams.is_array() || cams.empty()) fail(path, line, "\"cameras\" must be a non-empty array");
      for (std::size_t c = 0; c < cams.size(); ++c) {
        const std::string key = "cameras[" + std::to_string(c) + "]";
        if (!cams[c].is_object()) fail(path, line, "\"" + key + "\" must be an object");
        CameraInfo ci;
        auto nm = cams[c].find("name");
        ci.name = (nm != cams[c].end() && nm->is_string()) ? nm->get<std::string>() : "camera" + std::to_string(c);
        ci.width = integer(member(cams[c], "width", path, line), path, line, key + ".width");
        ci.height = integer(member(cams[c], "height", path, line), path, line, key + ".height");
        if (ci.width <= 0 || ci.height <= 0) fail(path, line, "\"" + key + "\" width and height must be positive");
        d.cameras.push_back(ci);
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
    for (int i = 0; i < d.dof; ++i) s.q[i] = number(q[i], path, line, "q[" + std::to_string(i) + "]");
    if (auto t = j.find("t"); t != j.end() && t->is_number()) s.t = t->get<double>();
    const json& obs = member(j, "obs", path, line);
    if (!obs.is_array()) fail(path, line, "\"obs\" must be an array");
    s.obs.reserve(obs.size());
    for (std::size_t k = 0; k < obs.size(); ++k) {
      const std::string key = "obs[" + std::to_string(k) + "]";
      const json& o = obs[k];
      if (!o.is_array() || o.size() != 4) fail(path, line, "\"" + key + "\" must be [camera, feature, u, v]");
      Observation ob;
      ob.camera = integer(o[0], path, line, key + "[0] (camera)");
      ob.feature = integer(o[1], path, line, key + "[1] (feature)");
      ob.u = number(o[2], path, line, key + "[2] (u)");
      ob.v = number(o[3], path, line, key + "[3] (v)");
      if (ob.camera < 0 || ob.camera >= d.numCameras())
        fail(path, line, "\"" + key + "\": camera index " + std::to_string(ob.camera) + " out of range (0.." +
                             std::to_string(d.numCameras() - 1) + ")");
      if (ob.feature < 0 || ob.feature >= d.features)
        fail(path, line, "\"" + key + "\": feature index " + std::to_string(ob.feature) + " out of range (0.." +
                             std::to_string(d.features - 1) + ")");
      s.obs.push_back(ob);
    }
    d.samples.push_back(std::move(s));
  }
  if (!header) throw FormatError(path + ": empty dataset file (no header line)");
  return d;
}

void writeFileAtomic(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path + ": cannot write (cannot create " + tmp + ")");
    out << content;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw std::runtime_error(path + ": write failed");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": cannot rename temporary file into place");
  }
}

void writeDataset(const std::string& path, const Dataset& d) {
  std::ostringstream s;
  s.precision(10);
  s << "{\"format\":\"durablevs-dataset/1\",\"dof\":" << d.dof << ",\"features\":" << d.features << ",\"cameras\":[";
  for (int c = 0; c < d.numCameras(); ++c)
    s << (c ? "," : "") << "{\"name\":" << json(d.cameras[c].name).dump() << ",\"width\":" << d.cameras[c].width
      << ",\"height\":" << d.cameras[c].height << "}";
  s << "]}\n";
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
  std::ifstream in(path);
  if (!in) throw FormatError(path + ": cannot open model file");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw FormatError(path + ": empty model file");
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    // nlohmann reports a byte position; turn it into a line number.
    std::size_t line = 1;
    for (std::size_t i = 0; i < std::min<std::size_t>(e.byte, text.size()); ++i) line += text[i] == '\n';
    fail(path, line, std::string("malformed JSON: ") + e.what());
  } catch (const json::exception& e) {
    fail(path, 0, std::string("bad JSON value (not a finite number?): ") + e.what());
  }
  if (!j.is_object()) fail(path, 0, "expected a JSON object");
  const json& f = member(j, "format", path, 0);
  if (!f.is_string() || f.get<std::string>() != "durablevs-model/1")
    fail(path, 0, "\"format\" must be \"durablevs-model/1\", got " + f.dump());
  Model m;
  const int dof = integer(member(j, "dof", path, 0), path, 0, "dof");
  if (dof < 1 || dof > 64) fail(path, 0, "\"dof\" must be between 1 and 64");
  m.base = fixedVector<6>(member(j, "base", path, 0), path, 0, "base");
  const json& dh = member(j, "dh", path, 0);
  if (!dh.is_array() || static_cast<int>(dh.size()) != dof)
    fail(path, 0, "\"dh\" must have " + std::to_string(dof) + " rows (dof)");
  m.dh.resize(dof, 4);
  for (int i = 0; i < dof; ++i)
    m.dh.row(i) = fixedVector<4>(dh[i], path, 0, "dh[" + std::to_string(i) + "]").transpose();
  const json& feats = member(j, "features", path, 0);
  if (!feats.is_array() || feats.empty()) fail(path, 0, "\"features\" must be a non-empty array");
  m.features.resize(3, static_cast<int>(feats.size()));
  for (std::size_t k = 0; k < feats.size(); ++k)
    m.features.col(static_cast<int>(k)) = fixedVector<3>(feats[k], path, 0, "features[" + std::to_string(k) + "]");
  const json& cams = member(j, "cameras", path, 0);
  if (!cams.is_array() || cams.empty()) fail(path, 0, "\"cameras\" must be a non-empty array");
  for (std::size_t c = 0; c < cams.size(); ++c) {
    const std::string key = "cameras[" + std::to_string(c) + "]";
    const json& o = cams[c];
    if (!o.is_object()) fail(path, 0, "\"" + key + "\" must be an object");
    Camera k;
    auto nm = o.find("name");
    k.name = (nm != o.end() && nm->is_string()) ? nm->get<std::string>() : "camera" + std::to_string(c);
    k.width = integer(member(o, "width", path, 0), path, 0, key + ".width");
    k.height = integer(member(o, "height", path, 0), path, 0, key + ".height");
    k.fx = number(member(o, "fx", path, 0), path, 0, key + ".fx");
    k.fy = number(member(o, "fy", path, 0), path, 0, key + ".fy");
    k.cx = number(member(o, "cx", path, 0), path, 0, key + ".cx");
    k.cy = number(member(o, "cy", path, 0), path, 0, key + ".cy");
    k.extrinsics = fixedVector<6>(member(o, "extrinsics", path, 0), path, 0, key + ".extrinsics");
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
  j["format"] = "durablevs-model/1";
  j["dof"] = m.dof();
  j["base"] = std::vector<double>(m.base.data(), m.base.data() + 6);
  j["dh"] = json::array();
  for (int i = 0; i < m.dof(); ++i) j["dh"].push_back({m.dh(i, 0), m.dh(i, 1), m.dh(i, 2), m.dh(i, 3)});
  j["features"] = json::array();
  for (int k = 0; k < m.numFeatures(); ++k)
    j["features"].push_back({m.features(0, k), m.features(1, k), m.features(2, k)});
  j["cameras"] = json::array();
  for (const Camera& c : m.cameras)
    j["cameras"].push_back({{"name", c.name},
                            {"width", c.width},
                            {"height", c.height},
                            {"fx", c.fx},
                            {"fy", c.fy},
                            {"cx", c.cx},
                            {"cy", c.cy},
                            {"extrinsics", std::vector<double>(c.extrinsics.data(), c.extrinsics.data() + 6)}});
  writeFileAtomic(path, j.dump(1) + "\n");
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
}

}  // namespace dvs
