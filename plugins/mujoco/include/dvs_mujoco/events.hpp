// The scenario runner's world changes (dvs/experiment.hpp's EventSpec) made in the MuJoCo
// world, with the model world's meaning (world_change.hpp, ModelWorld::change).
#pragma once

#include "dvs/experiment.hpp"
#include "dvs_mujoco/mujoco_world.hpp"

namespace dvs::sim {

/// Makes event `e` in `w`; `camera` is the resolved index of the camera it names
/// (bump_camera, refocus_camera; unused otherwise):
///   bump_camera       moveCameraBy(camera, [R(rotation_rad), translation_m]) in its own frame
///   add_camera        addCamera(new_camera): numbered after the others
///   refocus_camera    refocusCamera(camera, focal_scale, principal_shift_px)
///   swap_marker       swapMarker(new_marker): new features numbered after the old ones
///   change_kinematics changeKinematics(dh_delta): e must be resolved (resolveEvent)
/// Throws std::invalid_argument when the world cannot make it (an unresolved
/// change_kinematics, a bad camera index, a kind it does not know), naming the kind.
void applyEvent(MujocoWorld& w, const EventSpec& e, int camera);

}  // namespace dvs::sim
