#include "dvs_mujoco/events.hpp"

#include <stdexcept>
#include <string>

namespace dvs::sim {

void applyEvent(MujocoWorld& w, const EventSpec& e, int camera) {
  const std::string what = std::string("the MuJoCo world: ") + toString(e.kind) + ": ";
  const int ncam = static_cast<int>(w.cameras().size());
  auto checkCamera = [&] {
    if (camera < 0 || camera >= ncam)
      throw std::invalid_argument(what + "no camera " + std::to_string(camera) + " (" + std::to_string(ncam) +
                                  " cameras)");
  };
  try {
    switch (e.kind) {
      case EventKind::BumpCamera: {
        checkCamera();
        Iso3 d = Iso3::Identity();
        d.linear() = rotationFromVector(e.rotation_rad);
        d.translation() = e.translation_m;
        w.moveCameraBy(camera, d);
        return;
      }
      case EventKind::AddCamera:
        w.addCamera(e.new_camera);
        return;
      case EventKind::RefocusCamera:
        checkCamera();
        w.refocusCamera(camera, e.focal_scale, e.principal_shift_px);
        return;
      case EventKind::SwapMarker:
        w.swapMarker(e.new_marker);
        return;
      case EventKind::ChangeKinematics:
        if (e.dh_delta.rows() == 0) throw std::invalid_argument("the event was not resolved for a robot");
        w.changeKinematics(e.dh_delta);
        return;
    }
  } catch (const std::invalid_argument& x) {
    const std::string m = x.what();
    throw std::invalid_argument(m.rfind(what, 0) == 0 ? m : what + m);
  }
  throw std::invalid_argument(what + "unknown kind of change");
}

}  // namespace dvs::sim
