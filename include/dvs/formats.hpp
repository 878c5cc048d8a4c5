// Readers and writers of the interchange formats (../shared/FORMATS.md):
//   dataset "durablevs-dataset/1" (JSON Lines), model "durablevs-model/1" (JSON), and
//   "durablevs-model/2": format 1 with an optional "distortion": [k1, k2, p1, p2] per camera,
//   written only when some camera has a lens distortion (a format-1 reader then refuses it).
// Readers throw FormatError whose message names the file and line (and key) at fault.
// Writers are atomic: they write a temporary file beside the target and rename it.
#pragma once

#include <algorithm>
#include <array>
#include <stdexcept>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "dvs/model.hpp"
#include "dvs/output.hpp"

namespace dvs {

/// Limits the readers enforce before they allocate anything (docs/limits.md). A count or
/// index outside its range, or one that is not an exact integer, is a FormatError.
inline constexpr int kMaxDof = 64;                ///< joints
inline constexpr int kMaxFeatures = 1024;         ///< features on the end effector
inline constexpr int kMaxCameras = 16;            ///< cameras
inline constexpr int kMaxImageSide = 65536;       ///< image width and height (pixels)
inline constexpr double kMaxJointRad = 100.0;     ///< |q| of a joint angle (radians; 16 turns)

/// A bad file: what() is "FILE:LINE: message" (LINE omitted when not applicable).
class FormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One detection: feature `feature` seen by camera `camera` at pixel (u, v).
struct Observation {
  int camera = 0;
  int feature = 0;
  double u = 0, v = 0;
};

struct Sample {
  Eigen::VectorXd q;                 ///< joint angles (radians), size dof
  std::vector<Observation> obs;      ///< may be empty (nothing detected)
  double t = 0;                      ///< optional time stamp ("t")
};

/// Whether a sample tells the learner enough to keep it when babbling: at least half of the
/// `features` detected (by any camera) and at least min(4, features) detections. `dvs collect`,
/// the scenario runner and `dvs synth --seen-only` keep a sample by this one rule.
bool enoughDetections(const Sample& s, int features);

struct CameraInfo {
  std::string name;
  int width = 0, height = 0;
};

/// Four features that are the corners of one square tag, in order around it (an AprilTag's
/// corners as its detector numbers them).
using Square = std::array<int, 4>;

struct Dataset {
  int dof = 0;
  int features = 0;
  std::vector<CameraInfo> cameras;
  std::vector<Sample> samples;
  /// The features known to be the corners of square tags (optional header key "squares":
  /// [[j0, j1, j2, j3], ...]; readers that do not know it ignore it). The learner's stage C
  /// and refit keep each such quadruple a square of free pose and size. A feature is in at
  /// most one square.
  std::vector<Square> squares;

  int numCameras() const { return static_cast<int>(cameras.size()); }
  std::size_t numObservations() const;
};

/// What is wrong with `squares` for a dataset of `features` features (an index out of range,
/// repeated within a square or in two squares), or an empty string.
std::string checkSquares(const std::vector<Square>& squares, int features);

/// How square a printed tag's corners are, as a fraction of its diagonal (a tenth of a
/// millimetre on a 10 cm tag): the learner's stage C and dvs::refit keep every square of a
/// dataset square to this.
inline constexpr double kTagSquareTolerance = 1e-3;

/// The squares of features numbered as the AprilTag detector numbers them: tag k's corners are
/// features 4k .. 4k+3, for every whole tag among `features`.
std::vector<Square> tagCornerSquares(int features);

/// A JSON syntax error as an error message names it, after its own "FILE:LINE: ": nlohmann's
/// "[json.exception.parse_error.101] parse error at line 1, column 41: syntax error ..." becomes
/// "malformed JSON at column 41: syntax error ...". `text` is what was parsed and `byte` the
/// error's position in it (nlohmann's parse_error::byte); `line` receives the line of `text`
/// it is on, counted from 1 (always 1 for one line of JSON Lines).
std::string jsonSyntaxError(const std::string& text, std::size_t byte, const std::string& what, std::size_t& line);

/// Reads a dataset; every sample is checked (finite numbers, |q| <= kMaxJointRad, joint count,
/// index ranges); the header's counts are bounded (kMax*), camera names are unique.
Dataset readDataset(const std::string& path);
/// Writes a dataset atomically. Refuses (std::invalid_argument) what readDataset would not read
/// back: a non-finite number, a count beyond the limits.
void writeDataset(const std::string& path, const Dataset& d);

/// Reads and validates a model file (limits as for datasets, unique camera names, finite
/// focal lengths fx, fy > 0); a FormatError names the file and the key ("cameras[1].fx").
Model readModel(const std::string& path);
/// The features a learned model marks as not placed by training (extra key
/// "unplaced_features": [j, ...]; empty when absent). Their positions predict nothing: evaluation
/// reports them apart. Throws FormatError naming the file and key when the list is malformed.
std::vector<int> readUnplacedFeatures(const std::string& model_path);
/// The mean error (px) that a forecast ratio over the noise floor stands for: the mean radius of
/// Gaussian pixel noise of sigma `noise_px` per axis (1.2533 sigma) times `expected_ratio`; NaN
/// when either is unknown (NaN, or noise_px <= 0).
inline double forecastMeanPx(double noise_px, double expected_ratio) {
  return noise_px > 0 ? 1.2533 * noise_px * expected_ratio : std::numeric_limits<double>::quiet_NaN();
}
/// A mean training error (px) far above what detections of noise `noise_px` (sigma per axis)
/// leave: 1.5 times their mean radius, plus 0.01 px. `dvs learn` judges its fits by it, and
/// `dvs refit` its refits. NaN when noise_px is unknown.
inline double farAboveNoisePx(double noise_px) { return 1.5 * forecastMeanPx(noise_px, 1.0) + 0.01; }
/// What `dvs learn` forecast for a model's error on new samples (extra keys
/// "learned": {"expected_ratio", "noise_px", "train_mean_px"}): absent, or not numbers, leave it
/// unknown.
struct LearnedForecast {
  double expected_ratio = std::numeric_limits<double>::quiet_NaN();  ///< over the noise floor
  double noise_px = std::numeric_limits<double>::quiet_NaN();        ///< detection noise, sigma per axis
  double train_mean_px = std::numeric_limits<double>::quiet_NaN();   ///< mean error on its training detections
  std::vector<double> camera_expected_ratio;  ///< per camera (NaN: none); empty when not in the file
  double meanPx() const { return forecastMeanPx(noise_px, expected_ratio); }
  /// Camera c's own forecast as a mean error in px; NaN when not known.
  double cameraMeanPx(int c) const {
    return c >= 0 && c < static_cast<int>(camera_expected_ratio.size())
               ? forecastMeanPx(noise_px, camera_expected_ratio[c])
               : std::numeric_limits<double>::quiet_NaN();
  }
  bool known() const { return std::isfinite(meanPx()); }
  /// The error the model usually makes: the forecast, or its training error when that is
  /// higher (a model that lacks something its data hold, such as a lens, errs so everywhere,
  /// which the forecast from the data's information does not count). NaN when not known().
  double usualPx() const {
    return known() && std::isfinite(train_mean_px) ? std::max(meanPx(), train_mean_px) : meanPx();
  }
};
LearnedForecast readLearnedForecast(const std::string& model_path);
/// Writes a model atomically; refuses a model that fails Model::validate() or has a non-finite
/// number (readModel would not read it back). `extra` (a JSON object as text, may be empty) is merged in.
void writeModel(const std::string& path, const Model& m, const std::string& extra_json = "");

/// Writes `content` to `path` atomically (temporary file in the same folder, then rename;
/// see output.hpp). Throws std::runtime_error naming the path when it holds anything but a
/// regular file (a device, FIFO or folder is never replaced) or on an I/O failure.
void writeFileAtomic(const std::string& path, const std::string& content);

/// Model / dataset shapes agree (dof, features, cameras, image sizes); throws FormatError.
void checkCompatible(const Model& m, const Dataset& d, const std::string& model_path,
                     const std::string& data_path);

}  // namespace dvs
