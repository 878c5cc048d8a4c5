#include "dvs/net.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "dvs/json_file.hpp"

namespace dvs {
namespace {

using json = nlohmann::json;

[[noreturn]] void bad(const std::string& path, const std::string& key, const std::string& msg) {
  throw FormatError(path + ": " + key + ": " + msg);
}

const json& need(const json& o, const std::string& key, const std::string& path, const std::string& ctx) {
  if (!o.is_object()) bad(path, ctx, "must be an object");
  auto it = o.find(key);
  if (it == o.end()) bad(path, ctx.empty() ? key : ctx + "." + key, "missing");
  return *it;
}

Eigen::VectorXd vec(const json& v, const std::string& path, const std::string& key, long n) {
  if (!v.is_array() || (n >= 0 && static_cast<long>(v.size()) != n))
    bad(path, key, "must be an array of " + (n >= 0 ? std::to_string(n) : std::string("")) + " numbers");
  Eigen::VectorXd x(static_cast<long>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) bad(path, key + "[" + std::to_string(i) + "]", "must be a number");
    x[static_cast<long>(i)] = v[i].get<double>();
    if (!std::isfinite(x[static_cast<long>(i)])) bad(path, key + "[" + std::to_string(i) + "]", "is not finite");
  }
  return x;
}

int intField(const json& v, const std::string& path, const std::string& key) {
  if (!v.is_number_integer()) bad(path, key, "must be an integer");
  return v.get<int>();
}

std::vector<double> stdvec(const Eigen::VectorXd& x) { return std::vector<double>(x.data(), x.data() + x.size()); }

}  // namespace

NetArchitecture netArchitecture(const std::string& method) {
  if (method == "nn1") return {{200}, {"tanh"}};
  if (method == "nn2") return {{200}, {"relu"}};
  if (method == "nn3") return {{100, 50}, {"tanh", "relu"}};
  if (method == "nn4") return {{100, 50}, {"relu", "relu"}};
  throw std::invalid_argument("unknown network '" + method + "' (nn1 | nn2 | nn3 | nn4)");
}

bool isNetMethod(const std::string& m) { return m == "nn1" || m == "nn2" || m == "nn3" || m == "nn4"; }

void PixelNet::validate() const {
  if (dof < 1 || features < 1 || cameras.empty()) throw std::invalid_argument("network: dof, features and cameras must be positive");
  if (q_mean.size() != dof || q_scale.size() != dof) throw std::invalid_argument("network: input normalisation must have dof entries");
  if (y_mean.size() != numOutputs() || y_scale.size() != numOutputs())
    throw std::invalid_argument("network: output normalisation must have 2 x cameras x features entries");
  if ((q_scale.array() <= 0).any() || (y_scale.array() <= 0).any())
    throw std::invalid_argument("network: normalisation scales must be positive");
  if (layers.empty()) throw std::invalid_argument("network: no layers");
  long in = dof;
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const NetLayer& L = layers[k];
    const std::string name = "network: layer " + std::to_string(k);
    if (L.W.cols() != in || L.b.size() != L.W.rows()) throw std::invalid_argument(name + ": sizes do not chain");
    if (L.activation != "tanh" && L.activation != "relu" && L.activation != "linear")
      throw std::invalid_argument(name + ": activation '" + L.activation + "' (tanh | relu | linear)");
    if (!L.W.allFinite() || !L.b.allFinite()) throw std::invalid_argument(name + ": weights are not finite");
    in = L.W.rows();
  }
  if (in != numOutputs()) throw std::invalid_argument("network: the last layer must have 2 x cameras x features outputs");
}

Eigen::VectorXd predictPixels(const PixelNet& net, const Eigen::VectorXd& q) {
  Eigen::VectorXd h = (q - net.q_mean).cwiseQuotient(net.q_scale);
  for (const NetLayer& L : net.layers) {
    Eigen::VectorXd z = L.W * h + L.b;
    if (L.activation == "tanh")
      z = z.array().tanh().matrix();
    else if (L.activation == "relu")
      z = z.cwiseMax(0.0);
    h = std::move(z);
  }
  return h.cwiseProduct(net.y_scale) + net.y_mean;
}

std::vector<double> netObservationErrors(const PixelNet& net, const Dataset& d) {
  std::vector<double> err;
  err.reserve(d.numObservations());
  for (const Sample& s : d.samples) {
    if (s.obs.empty()) continue;
    const Eigen::VectorXd y = predictPixels(net, s.q);
    for (const Observation& o : s.obs) {
      const long k = 2L * (o.camera * net.features + o.feature);
      err.push_back(std::hypot(y[k] - o.u, y[k + 1] - o.v));
    }
  }
  return err;
}

Evaluation evaluateNet(const PixelNet& net, const Dataset& d) { return evaluateErrors(netObservationErrors(net, d), d); }

void checkCompatible(const PixelNet& net, const Dataset& d, const std::string& net_path, const std::string& data_path) {
  if (net.dof != d.dof)
    throw FormatError(data_path + ": dof " + std::to_string(d.dof) + " does not match the network's " +
                      std::to_string(net.dof) + " (" + net_path + ")");
  if (net.features != d.features)
    throw FormatError(data_path + ": " + std::to_string(d.features) + " features, the network " + net_path + " has " +
                      std::to_string(net.features));
  if (net.numCameras() != d.numCameras())
    throw FormatError(data_path + ": " + std::to_string(d.numCameras()) + " cameras, the network " + net_path + " has " +
                      std::to_string(net.numCameras()));
  for (int c = 0; c < d.numCameras(); ++c)
    if (net.cameras[c].width != d.cameras[c].width || net.cameras[c].height != d.cameras[c].height)
      throw FormatError(data_path + ": camera " + std::to_string(c) + " image size differs from the network's (" +
                        net_path + ")");
}

std::string jsonFileFormat(const std::string& path) {
  const json j = readJsonFile(path, "model");
  if (!j.is_object() || !j.contains("format") || !j["format"].is_string())
    throw FormatError(path + ": format: missing (expected a JSON object with a \"format\" string)");
  return j["format"].get<std::string>();
}

PixelNet readNet(const std::string& path) {
  const json j = readJsonFile(path, "network");
  if (!j.is_object()) bad(path, "<top level>", "expected a JSON object");
  const json& f = need(j, "format", path, "");
  if (!f.is_string() || f.get<std::string>() != "durablevs-net/1")
    bad(path, "format", "must be \"durablevs-net/1\", got " + f.dump());
  PixelNet n;
  const json& m = need(j, "method", path, "");
  if (!m.is_string()) bad(path, "method", "must be a string");
  n.method = m.get<std::string>();
  n.dof = intField(need(j, "dof", path, ""), path, "dof");
  n.features = intField(need(j, "features", path, ""), path, "features");
  if (n.dof < 1 || n.dof > 64) bad(path, "dof", "must be between 1 and 64");
  if (n.features < 1 || n.features > 100000) bad(path, "features", "must be positive");
  const json& cams = need(j, "cameras", path, "");
  if (!cams.is_array() || cams.empty()) bad(path, "cameras", "must be a non-empty array");
  for (std::size_t c = 0; c < cams.size(); ++c) {
    const std::string ctx = "cameras[" + std::to_string(c) + "]";
    CameraInfo ci;
    const json& nm = need(cams[c], "name", path, ctx);
    if (!nm.is_string()) bad(path, ctx + ".name", "must be a string");
    ci.name = nm.get<std::string>();
    ci.width = intField(need(cams[c], "width", path, ctx), path, ctx + ".width");
    ci.height = intField(need(cams[c], "height", path, ctx), path, ctx + ".height");
    n.cameras.push_back(ci);
  }
  const json& in = need(j, "input", path, "");
  n.q_mean = vec(need(in, "mean", path, "input"), path, "input.mean", n.dof);
  n.q_scale = vec(need(in, "scale", path, "input"), path, "input.scale", n.dof);
  const json& out = need(j, "output", path, "");
  n.y_mean = vec(need(out, "mean", path, "output"), path, "output.mean", n.numOutputs());
  n.y_scale = vec(need(out, "scale", path, "output"), path, "output.scale", n.numOutputs());
  const json& layers = need(j, "layers", path, "");
  if (!layers.is_array() || layers.empty()) bad(path, "layers", "must be a non-empty array");
  long inputs = n.dof;
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const std::string ctx = "layers[" + std::to_string(k) + "]";
    NetLayer L;
    const json& act = need(layers[k], "activation", path, ctx);
    if (!act.is_string()) bad(path, ctx + ".activation", "must be a string");
    L.activation = act.get<std::string>();
    if (L.activation != "tanh" && L.activation != "relu" && L.activation != "linear")
      bad(path, ctx + ".activation", "must be tanh, relu or linear, got \"" + L.activation + "\"");
    const json& W = need(layers[k], "weights", path, ctx);
    if (!W.is_array() || W.empty()) bad(path, ctx + ".weights", "must be a non-empty array of rows");
    L.W.resize(static_cast<long>(W.size()), inputs);
    for (std::size_t r = 0; r < W.size(); ++r)
      L.W.row(static_cast<long>(r)) =
          vec(W[r], path, ctx + ".weights[" + std::to_string(r) + "]", inputs).transpose();
    L.b = vec(need(layers[k], "bias", path, ctx), path, ctx + ".bias", L.W.rows());
    inputs = L.W.rows();
    n.layers.push_back(std::move(L));
  }
  try {
    n.validate();
  } catch (const std::invalid_argument& e) {
    throw FormatError(path + ": " + e.what());
  }
  return n;
}

void writeNet(const std::string& path, const PixelNet& n, const std::string& extra_json) {
  n.validate();
  json j = json::object();
  if (!extra_json.empty()) {
    j = json::parse(extra_json);
    if (!j.is_object()) throw std::invalid_argument("writeNet: extra must be a JSON object");
  }
  j["format"] = "durablevs-net/1";
  j["method"] = n.method;
  j["dof"] = n.dof;
  j["features"] = n.features;
  j["cameras"] = json::array();
  for (const CameraInfo& c : n.cameras) j["cameras"].push_back({{"name", c.name}, {"width", c.width}, {"height", c.height}});
  j["outputs"] = "u(c, j) = y[2 (c * features + j)], v(c, j) = y[2 (c * features + j) + 1]";
  j["input"] = {{"mean", stdvec(n.q_mean)}, {"scale", stdvec(n.q_scale)}};
  j["output"] = {{"mean", stdvec(n.y_mean)}, {"scale", stdvec(n.y_scale)}};
  j["layers"] = json::array();
  for (const NetLayer& L : n.layers) {
    json W = json::array();
    for (long r = 0; r < L.W.rows(); ++r) W.push_back(stdvec(L.W.row(r).transpose()));
    j["layers"].push_back({{"activation", L.activation}, {"weights", W}, {"bias", stdvec(L.b)}});
  }
  writeFileAtomic(path, j.dump() + "\n");
}

std::string NetOptions::validate() const {
  if (!isNetMethod(method)) return "method must be nn1, nn2, nn3 or nn4, got '" + method + "'";
  if (!(validation_fraction > 0 && validation_fraction < 0.5)) return "validation_fraction must be in (0, 0.5)";
  if (learning_rates.empty() || weight_decays.empty()) return "learning_rates and weight_decays must not be empty";
  for (double x : learning_rates)
    if (!(x > 0 && x < 1)) return "learning rates must be in (0, 1)";
  for (double x : weight_decays)
    if (!(x >= 0 && x < 1)) return "weight decays must be in [0, 1)";
  if (max_steps < 1 || patience < 1 || eval_every < 1) return "max_steps, patience and eval_every must be positive";
  if (threads < 1) return "threads must be positive";
  return "";
}

}  // namespace dvs
