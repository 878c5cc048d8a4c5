// Readers and writers of the interchange formats (../shared/FORMATS.md):
//   dataset "durablevs-dataset/1" (JSON Lines), model "durablevs-model/1" (JSON).
// Readers throw FormatError whose message names the file and line (and key) at fault.
// Writers are atomic: they write a temporary file beside the target and rename it.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "dvs/model.hpp"

namespace dvs {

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

struct CameraInfo {
  std::string name;
  int width = 0, height = 0;
};

struct Dataset {
  int dof = 0;
  int features = 0;
  std::vector<CameraInfo> cameras;
  std::vector<Sample> samples;

  int numCameras() const { return static_cast<int>(cameras.size()); }
  std::size_t numObservations() const;
};

/// Reads a dataset; every sample is checked (finite numbers, joint count, index ranges).
Dataset readDataset(const std::string& path);
/// Writes a dataset atomically.
void writeDataset(const std::string& path, const Dataset& d);

/// Reads and validates a model file.
Model readModel(const std::string& path);
/// Writes a model atomically. `extra` (a JSON object as text, may be empty) is merged in.
void writeModel(const std::string& path, const Model& m, const std::string& extra_json = "");

/// Writes `content` to `path` atomically (temporary file in the same folder, then rename).
/// Throws std::runtime_error naming the path on failure.
void writeFileAtomic(const std::string& path, const std::string& content);

/// Model / dataset shapes agree (dof, features, cameras, image sizes); throws FormatError.
void checkCompatible(const Model& m, const Dataset& d, const std::string& model_path,
                     const std::string& data_path);

}  // namespace dvs
