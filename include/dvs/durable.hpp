// The durable servo controller (the paper's section V-C, online): the learned Jacobian servo
// plus a watchdog. Every frame goes to a ChangeDetector (adapt.hpp). When it fires, the
// controller holds the robot still, names the module that changed, and re-learns only that
// module with refit() (refit.hpp) from the frames it has seen since the change; where those
// frames cannot tell two modules apart (a moved camera from a refocused one, a new tool from
// changed links) it first moves the robot through a few excitation waypoints near where it
// stopped, keeping the marker in view, and fits both. A refit whose forecast error on the
// poses the task went to (refit()'s RefitForecast) is well above the model's own takes more
// excitation frames first: the frames do not determine the module yet. It then resumes the task and watches
// the next frames: a detection there escalates to the next module (camera pose, + intrinsics,
// structure, kinematics, a full re-learn). Between trials, the task's own frames since the
// change are more data: the same choice is fitted again on all of them. A change it cannot explain stops the trial with the
// reason "unexplained_change"; a marker never seen again with "marker_lost"; an arm that does not
// follow the excitation (a protective stop, a driver that does not listen) with "arm_stalled".
// In a live loop the fits run in the background (DurableOptions::background_fits): every frame
// is answered while they run, the robot held still while it decides.
//
// The inner servo is made by the caller from a model (plugins/visp registers `durable` with
// its learned-jacobian), so this file needs no plugin.
#pragma once

#include <functional>
#include <future>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvs/adapt.hpp"
#include "dvs/learn.hpp"
#include "dvs/refit.hpp"
#include "dvs/servo.hpp"
#include "dvs/world_change.hpp"

namespace dvs {

/// What the durable controller re-learns, from the cheapest up.
enum class DurableModule { CameraPose, CameraIntrinsics, NewCamera, NewFeatures, Structure, Kinematics, Full };
/// "camera_pose", "camera_intrinsics", "new_camera", "new_features", "structure", "kinematics", "full"
const char* toString(DurableModule m);
/// toString(*m), or "none" (an event that re-learns nothing: a marker lost while servoing)
const char* toString(const std::optional<DurableModule>& m);
/// The module a change of kind `k` calls for: camera_moved -> CameraPose, camera_added ->
/// NewCamera, camera_refocused -> CameraIntrinsics, marker_swapped -> NewFeatures,
/// kinematics_changed -> Kinematics.
DurableModule expectedModule(ChangeKind k);

/// A stop the durable controller makes itself (its step() returns the name as the reason).
enum class DurableStop {
  None,
  UnexplainedChange,  ///< nothing explains the change (DurableAction::Failed)
  MarkerLost,         ///< no detection for max_lost_frames frames (DurableAction::Lost)
  ArmStalled,         ///< the arm did not follow the excitation (DurableAction::Stalled)
};
/// "", "unexplained_change", "marker_lost", "arm_stalled"
const char* toString(DurableStop s);

struct DurableOptions {
  ChangeDetectorOptions detector;
  int camera_excitation = 10;       ///< frames since the change before a moved and a refocused camera are told apart
  int kinematics_excitation = 12;  ///< frames before a new structure and changed kinematics are told apart
  int full_excitation = 40;        ///< frames for a full re-learn
  double excitation_rad = 0.06;    ///< std of the excitation waypoints around the hold pose, per joint
  double full_excitation_rad = 0.2;
  /// Towards an excitation waypoint the command is excite_gain (w - q) / dt. 1 reaches it in one
  /// period where the joints follow the command at once (a simulated world); a real arm, whose
  /// joints lag a period behind, needs less (0.5 settles; 1 would oscillate).
  double excite_gain = 1.0;
  double waypoint_rad = 1e-3;      ///< a waypoint is reached when |w - q| is below this
  /// Each excitation waypoint is the most informative for the module (plan.hpp, with the frames
  /// already seen) of this many drawn around the hold pose; 1: the first drawn (random).
  int excitation_candidates = 12;
  int refine_frames = 20;          ///< between trials, fit the chosen module again when this many new frames came
  /// Also during the task, once the frames after a refit were verified (a live loop is one long
  /// task, with no trials to refine between).
  bool refine_while_servoing = false;
  /// A frame at the joints of the one before (within 1 mrad: the same view) is kept as another
  /// frame; false: it takes that one's place, so that an arm at rest for hours keeps the frames
  /// that tell the modules apart (the max_frames_kept cap would push them out).
  bool keep_still_frames = true;
  int verify_frames = 10;          ///< frames after resuming during which a detection escalates
  int new_module_frames = 5;       ///< frames since the change before a new camera or new features are learned
  /// The simpler of two modules wins when its residual on the frames since the change is within
  /// this factor of the richer one's: a camera's pose against pose + intrinsics, ...
  double simpler_margin = 1.05;
  /// ... and the structure against structure + kinematics. Four more parameters of a camera
  /// fitted to ~200 residuals lower the mean residual by about 1% when they are not needed:
  /// 5% is well clear of that, and below what a 3-8% refocus leaves (8-40% measured).
  double structure_margin = 1.05;
  /// Between the two: when the richer module explains the frames better than the simpler by
  /// more than this factor (more than unneeded parameters would) but less than the margin, the
  /// frames cannot tell them apart yet; the controller takes twice the frames (up to
  /// max_excitation_frames) before it chooses.
  double undecided_margin = 1.02;
  int max_lost_frames = 20;        ///< frames without any known or new feature before stopping (marker_lost)
  /// Excitation frames in which the arm moved less than 1 mrad in all (the same view, as for
  /// keep_still_frames) before stopping (arm_stalled): the robot was asked to move and did not.
  int max_stalled_frames = 30;
  int max_frames_kept = 200;       ///< frames kept for re-learning
  /// Log every frame (DurableLog::frames, the report's timeline); a live loop that runs for
  /// hours keeps only the events.
  bool log_frames = true;
  /// Fit on a thread of its own while the loop goes on answering frames: holding the robot
  /// still while a decision's fits run (DurableState::Fit), servoing on with the model it has
  /// while a refinement's run. A real arm's driver keeps the last command it was sent, so a
  /// frame that waited for a full re-learn (about 0.4 s) would leave the arm moving on it. The
  /// frames a fit spans then depend on how long it takes; a scenario, a replay or a test that
  /// counts frames fits inline (false: the frame waits for its fits, with the same numbers).
  bool background_fits = false;
  /// Starts a background fit and returns at once; the controller polls the future on each frame
  /// and takes the fit's result on the first frame after it is ready. Empty: a thread of its own
  /// (std::async). A test can give a fit as many frames as it likes.
  std::function<std::future<void>(std::function<void()> fit)> launch_fit;
  /// The learned model's own forecast error over the noise floor (dvs learn's expected_ratio; 1
  /// when not known): what a refit's forecast adds to.
  double model_ratio = 1;
  /// A refit resumes the task when its forecast on the configurations the task went to
  /// (refit()'s RefitForecast) is within this factor of the model's own forecast before the
  /// change; above it, the samples do not determine the module yet, and it takes more
  /// excitation frames first (as many as the forecast says, up to max_excitation_frames).
  double forecast_margin = 1.1;
  int max_excitation_frames = 30;  ///< frames since the change beyond which a refit resumes, forecast or not (its event says so)
  LearnOptions learn;              ///< the refits' robust loss; learn.seed seeds the excitation
  RefitPrior prior;
  /// The features are AprilTag corners, tag k's at 4k .. 4k+3 (tagCornerSquares), and so are
  /// a new marker's: every refit keeps each whole tag square (its 4 corners, 7 unknowns
  /// instead of 12), as learning from a collected dataset does.
  bool tag_corners = false;
  /// Returns an empty string when valid, else what is wrong.
  std::string validate() const;
};

/// The options for a live loop on a real arm (dvs servo --durable, LiveServo): half the
/// excitation gain (the joints lag a period behind the command), the events without a frame
/// log (the loop runs for hours), the module fitted again during the task (there are no trials
/// to refine between), an arm at rest keeping one frame of its view, not hundreds, and the fits
/// in the background (every frame answered while they run).
DurableOptions liveDurableOptions();

/// What the durable controller is doing in a frame.
enum class DurableState {
  Servo,   ///< the task (or holding still until the marker comes back)
  Probe,   ///< holding still for a detector window: the target holds features the model cannot predict yet
  Excite,  ///< the planned excitation after a detection, to refit the module
  Fit,     ///< holding still while the fits of a decision run in the background (background_fits)
};
/// "servo", "probe", "excite", "fit"
const char* toString(DurableState s);

/// One frame as the durable controller saw it (the report's timeline).
struct DurableFrame {
  long frame = 0;  ///< frames since the controller was made, over all its trials
  int trial = 0;   ///< trials since the controller was made (0-based)
  std::vector<double> camera_px;  ///< the frame's median error per camera of the model it had (NaN: unseen)
  double threshold_px = 0;        ///< the detector's threshold then
  double task_px = 0;             ///< mean error to the target it was servoing to (NaN while it had none)
  DurableState state = DurableState::Servo;
};

/// What the durable controller did.
enum class DurableAction {
  Detected,   ///< the detector fired on a new change; the module is the first candidate
  Refit,      ///< a module re-learned from the frames since the change; the task resumes
  Escalated,  ///< the module did not hold or nothing explained the frames yet: more frames, or the next module
  Verified,   ///< no change seen in the frames after a refit
  Refined,    ///< the chosen module fitted again on more frames since the change
  Failed,     ///< nothing explains the change: the trial stops (unexplained_change)
  Lost,       ///< no detection for max_lost_frames frames: the trial stops (marker_lost)
  Stalled,    ///< the arm did not move for max_stalled_frames frames of excitation: the trial stops (arm_stalled)
};
/// "detected", "refit", "escalated", "verified", "refined", "failed", "lost", "stalled" (summary.json, the report)
const char* toString(DurableAction a);
/// The stop an action makes: Failed, Lost and Stalled stop the trial; None for the others.
DurableStop stopOf(DurableAction a);

/// Something the durable controller did.
struct DurableEvent {
  long frame = 0;
  int trial = 0;
  DurableAction what = DurableAction::Detected;
  /// The module detected, re-learned or asked to move for; none for a marker lost while
  /// nothing was being re-learned.
  std::optional<DurableModule> module;
  std::vector<std::string> cameras;  ///< cameras of the module (camera modules)
  std::string detail;                ///< for a person
  int samples = 0;                   ///< refit: frames it used
  double seconds = 0;                ///< refit: wall time of the fits
  double before_px = std::numeric_limits<double>::quiet_NaN();  ///< refit: those frames' mean error, old model (known pairs)
  double after_px = std::numeric_limits<double>::quiet_NaN();   ///< refit: the same, new model
  /// refit: the new model's forecast mean error over the noise floor at the configurations the
  /// task went to (refit()'s RefitForecast; a full re-learn's own forecast); NaN: none
  double forecast_ratio = std::numeric_limits<double>::quiet_NaN();
  /// refit: the size of change its frames made likelier (LearnSummary::prior_scale): 1 for a
  /// bump, RefitPrior::wide for a module that moved further; 1 when nothing had a prior (a new
  /// camera or marker, a full re-learn)
  double prior_scale = 1;
};

struct DurableLog {
  std::vector<DurableFrame> frames;
  std::vector<DurableEvent> events;
};

class DurableController : public Controller {
 public:
  /// Everything it saw and did since it was made.
  virtual const DurableLog& log() const = 0;
  /// A fit is running in the background (DurableOptions::background_fits). A controller
  /// destroyed meanwhile waits for it, and drops its result.
  virtual bool fitting() const = 0;
};

/// Makes the inner servo of a model (e.g. visp::makeLearnedJacobianController).
using ServoFactory = std::function<std::unique_ptr<Controller>(const Model&)>;

/// Throws std::invalid_argument for invalid options or an empty factory.
std::unique_ptr<DurableController> makeDurableController(const Model& learned, ServoFactory inner,
                                                         const DurableOptions& o = {});

}  // namespace dvs
