// A live servo loop for any robot stack: each frame (time stamp, joints, detections) in, one
// joint-velocity command out, with the safety a real arm needs. `dvs servo` wraps it in a
// JSON Lines stream on standard input and output.
//
// Control law: a Controller (servo.hpp). By default the image-based law with the learned
// model's feature Jacobian (makeDlsController; no ViSP needed):
//   e = s - s*  over the (camera, feature) pairs detected now and present in the target (2k rows),
//   J = d s / d q of the model at the current joints (2k x n, projectWithJointJacobian),
//   qdot = -gain * (J^T J + damping^2 I)^-1 J^T e   (damped least squares; rad/s).
// Or a re-learning controller (the durable one, durable.hpp, around that law): it watches
// every frame for a change of the world, holds the robot still, moves it through a few
// excitation waypoints near where it stopped when the frames do not yet determine the changed
// module, re-learns that module, and servos on; detections of cameras and features the model
// lacks (LiveServoOptions::new_cameras, new_features) are then part of the frames.
// Then, in this order: the whole vector is scaled so that |qdot_i| <= max_speed_i, and the
// change from the previous command is scaled so that |qdot_i - qdot_prev_i| <= max_accel_i * dt,
// dt being the time since the previous frame (the first frame: `period`). Both keep the
// direction of the vector they scale.
//
// A frame is refused, and the command is zero velocity with a reason ("stop"), when:
//   "nan_input"     a joint, time stamp or pixel is not finite;
//   "bad_frame"     wrong joint count, or a camera / feature index out of range;
//   "out_of_order"  its time stamp is not after the previous frame's;
//   "stale"         it is older than max_age seconds at `now` (when max_age > 0);
//   "features_lost" fewer than min_features pairs match the target (a re-learning controller
//                   sees the frame first, and is not stopped while it re-learns);
//   "nan_command"   the law produced a non-finite velocity (singular Jacobian, bad model);
//   or the controller's own reason. A re-learning controller's own stops (other than the two
//   above: "unexplained_change", "marker_lost", "arm_stalled", durable.hpp) hold: every later frame is refused
//   with the same reason.
// and "timeout" (or any reason the caller gives) through stop(). After a stop the previous
// command counts as zero, so the next command obeys the acceleration limit from rest.
//
// Every accepted frame is also given to a ChangeDetector (adapt.hpp); `change_event` says when
// a change is first seen (and again when it has cleared and comes back). Not with a re-learning
// controller, which watches with its own (and says what it did in its own log).
//
// step() with the default law allocates nothing once the object is built, its change detector
// included (the reason strings are fixed literals). The durable controller (the live preset)
// allocates nothing in a world that does not change once it keeps max_frames_kept frames: each
// new frame is copied into the storage of the one it forgets. Its events, excitations and
// refits allocate.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "dvs/adapt.hpp"
#include "dvs/formats.hpp"
#include "dvs/model.hpp"
#include "dvs/servo.hpp"

namespace dvs {

struct LiveServoOptions {
  double gain = 0.5;           ///< 1/s
  double damping = 1e-2;       ///< damped least squares, in pixels per radian
  Eigen::VectorXd max_speed;   ///< rad/s per joint (size dof; empty: 0.5 for every joint)
  Eigen::VectorXd max_accel;   ///< rad/s^2 per joint (size dof; empty: 2 for every joint)
  double period = 0.1;         ///< dt assumed for the first frame (s)
  double max_age = 0;          ///< frames older than this at `now` are stale (s; 0: no check)
  int min_features = 4;        ///< fewer matched (camera, feature) pairs stop the robot
  double tolerance_px = 1.0;   ///< the command says "converged" when the mean error is below this
  bool watch_changes = true;   ///< run the change detector on every frame (not with a re-learning controller)
  ChangeDetectorOptions change;
  /// For a re-learning controller: cameras that may join, in index order after the model's
  /// (detections of camera model.numCameras() + k are new_cameras[k]'s; their names and image
  /// sizes are what a refit needs), and how many feature indices after the model's a frame may
  /// hold (a new marker's). Other controllers take neither.
  std::vector<CameraInfo> new_cameras;
  int new_features = 0;
  /// Empty when valid, else what is wrong (dof: the model's).
  std::string validate(int dof) const;
};

/// One frame of the robot: when it was captured, its joints and what the cameras saw.
struct LiveFrame {
  double t = 0;                    ///< seconds (any clock; `now` in step() must use the same one)
  Eigen::VectorXd q;               ///< joints (rad)
  std::vector<Observation> obs;    ///< detections (FORMATS.md pixel convention)
};

/// The answer to one frame.
struct LiveCommand {
  long frame = 0;              ///< 0, 1, 2, ... (frames and stop() calls)
  double t = 0;                ///< the frame's time stamp (stop(): the time given)
  Eigen::VectorXd qdot;        ///< joint velocity to apply (rad/s); zero on a stop
  bool stop = false;
  const char* reason = "";     ///< why it stopped (see above); "" when not stopped
  double error_px = 0;         ///< mean feature error to the target (NaN when nothing matched)
  int matched = 0;             ///< matched (camera, feature) pairs
  bool converged = false;      ///< error_px < tolerance_px
  bool limited = false;        ///< the speed or acceleration limit scaled the command
  bool change_event = false;   ///< the change detector saw a change in this frame
};

class LiveServo {
 public:
  /// `target`: the detections to reach (camera and feature indices of `model`); `target_q`: the
  /// joints they were predicted at, when the target was given as joints (a re-learning
  /// controller predicts them again with its new model), else empty. `law`: the controller
  /// (null: makeDlsController(model, gain, damping, min_features)). Throws
  /// std::invalid_argument for invalid options, an invalid model, a target with fewer than
  /// min_features valid entries, or new cameras or features without a re-learning controller.
  LiveServo(const Model& model, const std::vector<Observation>& target, const LiveServoOptions& options,
            std::unique_ptr<Controller> law = nullptr, const Eigen::VectorXd& target_q = {});

  /// Checks and servos one frame; `now` is the current time on the frame's clock (used for
  /// staleness only). The returned reference is valid until the next call.
  const LiveCommand& step(const LiveFrame& frame, double now);
  /// Zero velocity for a reason the caller detected (e.g. "timeout", "bad_frame").
  const LiveCommand& stop(double t, const char* reason);

  const ChangeDetector& changeDetector() const { return detector_; }
  /// The control law (a re-learning controller's model() is the model it has now).
  const Controller& controller() const { return *law_; }
  const LiveServoOptions& options() const { return o_; }
  /// The last command (zero before the first frame).
  const LiveCommand& last() const { return cmd_; }
  /// A re-learning controller's stop for good ("unexplained_change", ...), "" while none: every
  /// frame since was refused with it.
  const std::string& halted() const { return halted_; }

 private:
  const LiveCommand& refuse(const char* reason);
  /// Sizes the tables (and the cameras given to the law) to the frame's highest camera and
  /// feature indices when they pass the present ones (a re-learning controller's new ones).
  void grow(const std::vector<Observation>& obs);
  Model model_;
  LiveServoOptions o_;
  std::unique_ptr<Controller> law_;
  bool learns_ = false;     // law_->model() != null: it re-learns, and sees every frame
  std::string halted_;      // a re-learning controller's own stop, held for every later frame
  std::string reason_;      // a law's reason that is not one of the fixed ones
  FeatureTable target_, current_;
  std::vector<Observation> target_obs_;
  Eigen::VectorXd target_q_;
  std::vector<CameraInfo> cameras_;
  ChangeDetector detector_;
  ControlInput in_;
  bool was_changed_ = false;
  bool have_prev_ = false;
  bool started_ = false;
  long next_frame_ = 0;
  double prev_t_ = 0;
  Eigen::VectorXd prev_qdot_;
  LiveCommand cmd_;
};

}  // namespace dvs
