// Changes of the world during a task (the paper's Fig. 3a-c and the durable servo's events),
// applied to a true model: the model-only world (model_world.hpp) and the adaptation
// experiment (adaptation.hpp) use them; the MuJoCo world has its own methods for the same.
//
// Features of a swapped marker are new: they are numbered after the old ones, which leave the
// robot (a `present` mask says which features exist). A camera added is numbered after the
// others.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "dvs/model.hpp"

namespace dvs {

enum class ChangeKind { camera_moved, camera_added, camera_refocused, marker_swapped, kinematics_changed };

/// Every kind, in the order above.
const std::vector<ChangeKind>& allChangeKinds();
/// "camera_moved", ... (the names of adaptation.csv).
std::string toString(ChangeKind k);
/// Inverse of toString; also accepts the event names bump_camera, add_camera, refocus_camera,
/// swap_marker, change_kinematics. Throws std::invalid_argument naming the known kinds.
ChangeKind changeKindFromString(const std::string& s);

struct WorldChange {
  ChangeKind kind = ChangeKind::camera_moved;
  int camera = 0;                           ///< camera_moved, camera_refocused: which camera
  Vec3 translation_m = Vec3::Zero();        ///< camera_moved: in the camera's own frame
  Vec3 rotation_rad = Vec3::Zero();         ///< camera_moved: rotation vector, camera frame
  double focal_scale = 1.0;                 ///< camera_refocused: fx, fy multiplied by this
  Vec2 principal_shift_px = Vec2::Zero();   ///< camera_refocused: added to cx, cy
  Camera new_camera;                        ///< camera_added
  Eigen::Matrix3Xd new_features;            ///< marker_swapped: the new marker, flange frame
  Eigen::Matrix<double, Eigen::Dynamic, 4> dh_delta;  ///< kinematics_changed: added to the DH table
  Vec6 base_delta = Vec6::Zero();           ///< kinematics_changed: added to the base pose
  std::string describe() const;
};

/// The true model after change c. `present` (one entry per feature of `truth`, or empty for
/// all present) is updated: a swapped marker's old features are no longer present, its new
/// ones are appended. Throws std::invalid_argument when c does not fit truth (no such camera,
/// a DH delta of another size, an empty new marker).
Model applyChange(const Model& truth, const WorldChange& c, std::vector<char>& present);

/// A random change of kind k, sized as the issue says: a camera moved 1-3 cm and 1-3 degrees
/// (in a random direction); a new camera (the size and focal length of camera 0, +-20%) looking
/// at the features at `home` from 40-80 degrees around the vertical (world z) from camera 0; a
/// camera refocused by 3-8% in focal length and 2-8 px in principal point; a new marker of as
/// many features (the old ones turned by a random rotation about their centroid, scaled by
/// 0.8-1.2 and shifted by 1-2 cm); every link's d and a changed by 1-3 mm (random sign) and a
/// tool adapter of 2-4 cm on the last link (its d). Lengths in metres: `truth` must be a true
/// model in metres.
WorldChange randomChange(ChangeKind k, const Model& truth, const Eigen::VectorXd& home, std::mt19937_64& rng);

/// The seed of change k's own random stream in a world drawn with `seed` (dvs adapt, dvs synth
/// --change): adding a kind does not change the others' draws.
std::uint64_t changeSeed(std::uint64_t seed, ChangeKind k);

}  // namespace dvs
