// Image-based visual servoing: the Controller interface, the two controllers that need no
// ViSP (learned-inference, broyden) and the servo loop that runs one trial in a World.
//
// A controller maps (current joints q, current detections s, target detections s*) to a joint
// velocity qdot (rad/s); the loop moves the joints by qdot * dt (scaled to the velocity
// limits, clamped to the joint limits), observes again, and stops when the mean feature error
// has stayed under the tolerance, at the step limit, or when too few features are visible.
//
// Feature error: mean over the features detected both now and in the target of the Euclidean
// pixel distance |s_cj - s*_cj| (c camera, j feature). The ViSP controllers live in
// plugins/visp (visp_controllers.hpp).
#pragma once

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "dvs/model.hpp"
#include "dvs/world.hpp"

namespace dvs {

/// Dense table of detections: for camera c and feature j, valid(c, j) says whether it was
/// seen and uv(c, j) is the pixel. Filled from a list of Observations without allocating
/// once sized.
struct FeatureTable {
  int cameras = 0, features = 0;
  std::vector<char> seen;        ///< cameras * features
  std::vector<Vec2> uv;          ///< cameras * features
  void resize(int c, int m);
  void fill(const std::vector<Observation>& obs);
  bool valid(int c, int j) const { return seen[static_cast<std::size_t>(c * features + j)] != 0; }
  const Vec2& at(int c, int j) const { return uv[static_cast<std::size_t>(c * features + j)]; }
  int count() const;
};

/// Mean pixel distance over the features seen in both tables; `matched` receives their number.
/// Returns NaN when none match.
double meanFeatureError(const FeatureTable& current, const FeatureTable& target, int* matched = nullptr);

/// What a controller is given at each step.
struct ControlInput {
  const Eigen::VectorXd* q = nullptr;       ///< current joints (rad)
  const FeatureTable* current = nullptr;    ///< current detections
  const FeatureTable* target = nullptr;     ///< target detections
  const std::vector<Observation>* current_obs = nullptr;  ///< the same, as lists
  const std::vector<Observation>* target_obs = nullptr;
  double dt = 0.1;                          ///< control period (s)
  /// The target configuration, when the target was given as joints (the pixels above are then
  /// a model's prediction of it); null when the target was given as pixels.
  const Eigen::VectorXd* target_q = nullptr;
  const std::vector<CameraInfo>* cameras = nullptr;  ///< the world's cameras (names, sizes)
  const JointLimits* limits = nullptr;               ///< the world's joint limits
};

/// A servo controller. step() writes the commanded joint velocity (rad/s) into qdot (size
/// dof) and returns an empty string, or returns a short named reason why it cannot command
/// (e.g. "inference_failed", "singular_jacobian"); the loop then ends the trial safely.
class Controller {
 public:
  virtual ~Controller() = default;
  virtual std::string name() const = 0;
  /// Called at the start of every trial (clears any state kept between steps).
  virtual void reset(const ControlInput& in) {}
  virtual std::string step(const ControlInput& in, Eigen::VectorXd& qdot) = 0;

  // A controller that re-learns its model during the task (the durable one, durable.hpp):
  /// The model it predicts a target given as joints with now, when it keeps one of its own
  /// (null: the runner uses the model it was made from).
  virtual const Model* model() const { return nullptr; }
  /// The pixels it servos to now, when they changed in the last step (a target given as
  /// joints predicted again by a re-learned model); null otherwise. The loop then uses them
  /// as the commanded target.
  virtual const std::vector<Observation>* retarget() { return nullptr; }
  /// True while it pauses the task to re-learn (holding still, exciting): the loop does not
  /// count such steps toward stalling or settling, and does not stop for a lost target.
  virtual bool adapting() const { return false; }
  /// Called by the loop between steps when the pixels it commands change during a trial (a
  /// target given as pixels, seen again after the world changed): a controller that keeps
  /// something of its target between steps starts over from it. The default keeps nothing.
  virtual void targetChanged(const ControlInput& in) {}
};

/// Options of the servo loop.
struct ServoOptions {
  double dt = 0.1;               ///< control period (s)
  int max_steps = 150;           ///< step limit
  double tolerance_px = 1.0;     ///< converged when the mean feature error stays below this...
  int settle_steps = 3;          ///< ...for this many consecutive steps
  int min_features = 4;          ///< fewer matched features than this stops the trial
  int stall_steps = 30;          ///< stop ("stalled") when the error has not dropped by 1% in this many steps (0: never)
  double velocity_scale = 1.0;   ///< fraction of the world's joint velocity limits allowed
  bool record_joints = false;    ///< keep q at every step (for animations)
  std::string validate() const;  ///< empty when valid, else what is wrong
};

/// Why a trial ended.
enum class StopReason {
  Converged,         ///< the error stayed under the tolerance for the settle steps
  StepLimit,         ///< max_steps reached
  FeaturesLost,      ///< fewer than min_features matched
  TargetNotVisible,  ///< too few target features (or, in the runner, no target could be drawn)
  StartNotVisible,   ///< too few features matched at the start (runner: no start could be drawn)
  NanCommand,        ///< the controller commanded a NaN or a velocity of the wrong size
  Controller,        ///< the controller could not command; its own reason is the trial's detail
  Stalled,           ///< no progress for stall_steps steps while above the tolerance
  SettledOffTarget,  ///< the controller reached what it was commanded, but the target is elsewhere
  // set by the scenario runner (runner.hpp) for a trial that could not run:
  UnknownController,  ///< the registry has no controller of that name
  NoLearnedModel,     ///< the controller needs a learned model and learning failed
  Error,              ///< the controller threw; the message is the trial's detail
};
/// The names of trials.csv and summary.json: "converged", "step_limit", "features_lost",
/// "target_not_visible", "start_not_visible", "nan_command", "controller:<detail>", "stalled",
/// "settled_off_target", "unknown_controller", "no_learned_model", "error:<detail>" (`detail`
/// is used by Controller and Error only).
std::string toString(StopReason r, const std::string& detail = {});

/// Outcome of one trial.
struct TrialResult {
  std::string controller;
  int trial = 0;
  bool converged = false;
  StopReason stop_reason = StopReason::StepLimit;
  /// StopReason::Controller: the controller's own reason (e.g. "unexplained_change");
  /// StopReason::Error: what was thrown; empty otherwise.
  std::string stop_detail;
  std::vector<double> error_px;   ///< mean feature error after 0, 1, 2, ... steps (index 0 = start)
  std::vector<int> matched;       ///< matched features at each recorded step
  std::vector<Eigen::VectorXd> q_path;  ///< joints at each recorded step (if record_joints)
  Eigen::VectorXd q_start, q_target, q_final;
  double final_px = 0;            ///< last recorded error (NaN if nothing matched)
  int steps = 0;                  ///< control steps taken
  double control_us_mean = 0;     ///< mean wall time of Controller::step (microseconds)
  double seconds = 0;             ///< wall time of the whole trial
};

/// Runs one trial: moves the world to q_start, servos toward `target` (detections of the goal).
/// The recorded error is always measured against `target`. When `commanded` is given, the
/// controller is asked to reach those pixels instead (e.g. a target configuration turned into
/// pixels by the controller's own, possibly stale, model) and the stop test uses them; a trial
/// that settles there while more than the tolerance away from `target` ends
/// "settled_off_target". Never throws for a trial that cannot work: the reason is in the
/// result. Throws std::invalid_argument for invalid options.
TrialResult runServoTrial(World& world, Controller& controller, const Eigen::VectorXd& q_start,
                          const Eigen::VectorXd& q_target, const std::vector<Observation>& target,
                          const ServoOptions& o, const std::vector<Observation>* commanded = nullptr);

/// One trial of the servo loop that can pause between control steps and resume, so that the
/// world can change during the task: the scenario runner takes every controller's trial to the
/// same step, changes the world once, and resumes each (`at: {trial: N, step: K}`).
/// runServoTrial() is one ServoTrial run to its end. The trial keeps copies of its arguments;
/// the world and the controller must outlive it.
class ServoTrial {
 public:
  /// Moves the world to q_start, observes, and resets the controller (arguments as
  /// runServoTrial's). A trial that cannot start is finished at once. Throws
  /// std::invalid_argument for invalid options.
  ServoTrial(World& world, Controller& controller, const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_target,
             const std::vector<Observation>& target, const ServoOptions& o,
             const std::vector<Observation>* commanded = nullptr);
  ~ServoTrial();
  ServoTrial(ServoTrial&&) noexcept;
  ServoTrial& operator=(ServoTrial&&) noexcept;

  /// Takes control steps until the trial ends or `steps` steps have been taken in all.
  /// Exceptions of the controller pass through (the trial is then left unfinished).
  void runUntil(int steps);
  bool finished() const;
  int steps() const;  ///< control steps taken so far
  /// The world changed while the trial was paused (its cameras and features may be others
  /// now): the robot is put back where this trial left it and observed again (that frame
  /// replaces the last one recorded), and the error is measured against `target`, the goal's
  /// detections in the changed world, from then on. A target given as pixels is commanded as
  /// those new pixels (Controller::targetChanged is called); pixels the controller's own model
  /// predicted (`commanded`) stay as they were until the controller retargets. Stalling is
  /// counted afresh.
  void worldChanged(const std::vector<Observation>& target);
  /// The outcome; complete once finished().
  const TrialResult& result() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

/// The pixels `m` predicts at joints q for the (camera, feature) pairs present in `like`
/// (pairs predicted behind a camera are left out).
std::vector<Observation> predictedObservations(const Model& m, const Eigen::VectorXd& q,
                                               const std::vector<Observation>& like);
/// The same, keeping only the pixels inside their camera's image (insideImage): a target
/// given as joints, the features a camera would see there.
std::vector<Observation> predictedInImage(const Model& m, const Eigen::VectorXd& q, const std::vector<Observation>& like);

/// Draws a random configuration around `center` (Gaussian, std `sigma_rad` per joint, clamped
/// inside the limits with a 5% margin) at which at least `min_visible` features are detected
/// in every camera (and no collision); up to `attempts` draws. Leaves the world at the
/// returned configuration. Returns false (and q at the last draw) when none qualifies.
bool sampleVisibleConfiguration(World& world, const Eigen::VectorXd& center, double sigma_rad, int min_visible,
                                std::mt19937_64& rng, Eigen::VectorXd& q, std::vector<Observation>& obs,
                                int attempts = 200);

/// The paper's servo (section IV): infers the joints for the target pixels (and, to cancel the
/// model's bias, for the current pixels) with dvs::jointsFromImage, and commands
/// qdot = gain * (q*_target - q*_current) each step.
std::unique_ptr<Controller> makeLearnedInferenceController(const Model& learned, double gain);

/// Image-based servoing with the model's feature Jacobian by damped least squares (the law of
/// dvs servo, live_servo.hpp): over the (camera, feature) pairs of the model detected now and in
/// the target, qdot = -gain (J^T J + damping^2 I)^-1 J^T (s - s*), J = d s / d q at the current
/// joints. Returns "features_lost" when fewer than min_features pairs match (and the model puts
/// them in front of their camera), "nan_command" for a non-finite command. A step allocates
/// nothing.
std::unique_ptr<Controller> makeDlsController(const Model& learned, double gain, double damping = 1e-2,
                                              int min_features = 4);

/// Uncalibrated IBVS with a Jacobian estimated online by Broyden's rank-one updates
/// (Jagersand 1997): J is initialised by one small exploratory move per joint (probe_rad), then
/// qdot = -gain * pinv(J) (s - s*) and after each move J += ((ds - J dq) dq^T) / (dq^T dq)
/// (only for moves |dq| > 2 mrad: smaller ones mostly measure pixel noise). When the error
/// stalls (no 2% drop in 10 steps) J is probed again.
std::unique_ptr<Controller> makeBroydenController(int dof, double gain, double probe_rad = 0.02);

/// Clamps qdot so that |qdot_i| <= vmax_i by scaling the whole vector (keeps its direction).
void scaleToVelocityLimits(Eigen::VectorXd& qdot, const Eigen::VectorXd& vmax);

}  // namespace dvs
