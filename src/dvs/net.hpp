// The paper's neural baselines (Table II), as a value the core can evaluate without any
// learning framework: a multilayer perceptron from joint angles to the pixels of every
// (camera, feature) pair.
//
//   x = (q - q_mean) ./ q_scale                              (normalised joints, size dof)
//   h_0 = x,  h_k = act_k(W_k h_{k-1} + b_k)                 (act: tanh | relu | linear)
//   y = h_L .* y_scale + y_mean                              (size 2 * cameras * features)
//   u(c, j) = y[2 (c F + j)],  v(c, j) = y[2 (c F + j) + 1]  (F = features; pixels, FORMATS.md)
//
// Architectures (the paper's): nn1 200 tanh; nn2 200 relu; nn3 100 tanh + 50 relu;
// nn4 100 relu + 50 relu; the output layer is linear. Training (the loss counts observed
// entries only) needs a framework and lives in plugins/torch; the core reads, writes and
// evaluates trained networks ("durablevs-net/1", README.md) with Eigen.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "dvs/evaluate.hpp"
#include "dvs/formats.hpp"

namespace dvs {

struct NetLayer {
  Eigen::MatrixXd W;            ///< outputs x inputs
  Eigen::VectorXd b;            ///< outputs
  std::string activation;       ///< tanh | relu | linear
};

struct PixelNet {
  std::string method;                   ///< nn1 | nn2 | nn3 | nn4 (or any architecture name)
  int dof = 0, features = 0;
  std::vector<CameraInfo> cameras;
  Eigen::VectorXd q_mean, q_scale;      ///< size dof
  Eigen::VectorXd y_mean, y_scale;      ///< size 2 * cameras * features
  std::vector<NetLayer> layers;         ///< hidden layers, then the linear output layer

  int numCameras() const { return static_cast<int>(cameras.size()); }
  int numOutputs() const { return 2 * numCameras() * features; }
  /// Throws std::invalid_argument naming the first inconsistency (sizes, activations, NaN).
  void validate() const;
};

/// Hidden layers of a named architecture: widths and activations. Throws
/// std::invalid_argument for a name other than nn1..nn4.
struct NetArchitecture {
  std::vector<int> widths;
  std::vector<std::string> activations;
};
NetArchitecture netArchitecture(const std::string& method);
/// True for nn1, nn2, nn3, nn4.
bool isNetMethod(const std::string& method);

/// The predicted pixels y (size numOutputs(), layout above) for joints q (size dof).
Eigen::VectorXd predictPixels(const PixelNet& net, const Eigen::VectorXd& q);

/// Pixel distance of every observation of `d` under `net`, in dataset order (as
/// observationErrors() for a model).
std::vector<double> netObservationErrors(const PixelNet& net, const Dataset& d);

/// FORMATS.md's metric for a network, overall, per camera and per feature (as evaluate()).
Evaluation evaluateNet(const PixelNet& net, const Dataset& d);

/// Shapes agree (dof, features, cameras, image sizes); throws FormatError naming the files.
void checkCompatible(const PixelNet& net, const Dataset& d, const std::string& net_path, const std::string& data_path);

/// Reads "durablevs-net/1"; throws FormatError "FILE: key: message".
PixelNet readNet(const std::string& path);
/// Writes "durablevs-net/1" atomically; `extra` (a JSON object as text, may be empty) is merged in.
void writeNet(const std::string& path, const PixelNet& net, const std::string& extra_json = "");

/// The "format" of a JSON file (e.g. "durablevs-model/1", "durablevs-net/1"); throws
/// FormatError when it cannot be read or has none.
std::string jsonFileFormat(const std::string& path);

/// How a network is trained (plugins/torch). The defaults are the paper reproduction's.
struct NetOptions {
  std::string method = "nn1";
  std::uint64_t seed = 1;
  double validation_fraction = 0.2;             ///< of the training samples, for early stopping
  std::vector<double> learning_rates{3e-3, 1e-2, 3e-2};  ///< Adam, full batch: searched
  std::vector<double> weight_decays{0.0, 1e-4};          ///< L2 on the weights: searched
  int max_steps = 2000;                         ///< full-batch Adam steps per run
  int patience = 200;                           ///< stop when validation has not improved for this many steps
  int eval_every = 10;                          ///< validation error every this many steps
  int threads = 1;                              ///< intra-op threads (1 is fastest for nets this small)
  bool verbose = false;                         ///< one line per searched configuration on stderr
  /// Empty when valid, else what is wrong.
  std::string validate() const;
};

struct NetSearchEntry {
  double learning_rate = 0, weight_decay = 0;
  int best_step = 0;           ///< step of the lowest validation error
  double validation_px = 0;    ///< mean pixel error on the validation samples at that step
};

struct NetSummary {
  std::vector<NetSearchEntry> search;  ///< every configuration tried
  NetSearchEntry chosen;               ///< the one retrained on all training samples
  int train_samples = 0, validation_samples = 0;
  double train_mean_px = 0;            ///< final net on all training observations
  double seconds = 0;
};

/// A network trainer: fits `o.method` to the dataset (the torch plugin provides one).
using NetTrainer = std::function<PixelNet(const Dataset&, const NetOptions&, NetSummary*)>;

}  // namespace dvs
