// The experiment of `dvs run`, as a library function: for each variant of a scenario, build the
// world, calibrate the baseline, apply the world changes, collect babbling samples, learn,
// evaluate on held-out samples and servo the same seeded start/target pairs with every
// controller. It returns a result value; writing files and drawing progress belong to the
// caller (the dvs app writes summary.json, trials.csv and report.html from it).
//
// Worlds and controllers come from the caller, so the runner needs no plugin: a WorldFactory
// builds a SimWorld (the app's knows MuJoCo; makeModelSimWorld needs nothing), and a
// ControllerRegistry makes the controllers (controllers.hpp).
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "dvs/controllers.hpp"
#include "dvs/experiment.hpp"
#include "dvs/learn.hpp"
#include "dvs/scenario.hpp"
#include "dvs/servo.hpp"
#include "dvs/world.hpp"
#include "dvs/world_change.hpp"
#include "dvs/durable.hpp"

namespace dvs {

/// A simulated world as the runner uses it: the World, the true generative model (which
/// follows every change), the datasheet model a calibration would start from, and the
/// changes of the world it can make.
struct SimWorld {
  std::unique_ptr<World> world;
  std::function<Model()> truth;    ///< the true model now
  std::function<Model()> nominal;  ///< nominal kinematics and marker, the cameras of truth()
  /// Makes a change of the world (camera index resolved); throws std::invalid_argument when
  /// this world cannot make it.
  std::function<void(const EventSpec&, int camera)> apply;
  std::string backend;             ///< "mujoco", "model", ...
};

/// The change of the model world (world_change.hpp) an event makes; `camera` is the index of
/// the camera it names (unused otherwise). A change_kinematics event must be resolved
/// (resolveEvent). Throws std::invalid_argument.
WorldChange worldChangeOf(const EventSpec& e, int camera);
/// The kind of change of the world an event makes (bump_camera -> camera_moved, ...).
ChangeKind changeKindOf(EventKind k);

/// Builds the world of a spec; `seed` seeds its noise.
using WorldFactory = std::function<SimWorld(const WorldSpec& spec, std::uint64_t seed)>;

/// The model-only world of a spec: the true model of modelFromWorldSpec() observed with
/// Gaussian pixel noise of 0.15 px (about AprilTag's corner noise), no rendering.
SimWorld makeModelSimWorld(const WorldSpec& spec, std::uint64_t seed);

/// How babbling samples are drawn (dvs collect, dvs run).
struct BabbleOptions {
  int samples = 50;
  double sigma_rad = 0.3;     ///< std of the Gaussian babble per joint around home
  int max_attempts = 0;       ///< draws before giving up (0: max(200, 40 * samples))
  std::vector<Square> squares; ///< the world's features that are tag corners (the dataset's squares)
};

struct BabbleStats {
  long attempts = 0, collisions = 0, too_few = 0;  ///< draws; refused for collision / too few features
};

/// Babbling samples around the world's home: each joint is drawn from N(home, sigma) (redrawn a
/// few times, then clamped, to stay inside the limits); a configuration in collision or where
/// fewer than half of the features are detected (by any camera) is refused. `on_sample` (may be
/// empty) is called after each accepted sample, with the world still at it (it may annotate
/// the sample, e.g. with a time stamp). Returns fewer than
/// o.samples samples when max_attempts runs out (stats say why).
Dataset collectBabble(World& w, const BabbleOptions& o, std::mt19937_64& rng, BabbleStats* stats = nullptr,
                      const std::function<void(Sample&, int index, const BabbleStats& so_far)>& on_sample = {});

/// Statistics of one controller's trials (final errors that are NaN are left out of the
/// means and medians; a trial that never started counts as not converged).
struct ControllerStats {
  std::string name;
  int trials = 0, converged = 0;
  double success_rate = 0, median_final_px = 0, mean_final_px = 0, median_steps = 0, control_us_mean = 0;
  /// (stop reason, its detail) -> count; toString(reason, detail) names them in files.
  std::map<std::pair<StopReason, std::string>, int> reasons;
};
ControllerStats summarizeTrials(const std::string& name, const std::vector<TrialResult>& trials);

/// What became of a change of the world during the task (ChangeResult::outcome).
enum class ChangeOutcome {
  Adapted,       ///< re-learned, no stop, and at least 95% of its trials converged
  NoTrialAfter,  ///< the task ended before a trial after it
  NotDetected,   ///< the detector never fired
  NotExplained,  ///< detected, and no refit was made
  NotResolved,   ///< refitted, yet it stopped or its trials did not converge
};
/// "adapted", "no trial after it", "not detected", "not explained", "not resolved".
const char* toString(ChangeOutcome o);

/// One change of the world during the task (an event `at: {trial: N}` or `at: {trial: N, step:
/// K}`; several events at the same point make one change of several kinds, whose expected
/// module is Full), and how the
/// first durable controller of the scenario handled it, from the change to the next one.
struct ChangeResult {
  std::vector<ChangeKind> kinds;  ///< the kind of each event, in the scenario's order
  std::string description;        ///< EventSpec::describeChange() (trial and step say when)
  int trial = 0;                  ///< the trial before which (step 0) or during which it happened
  int step = 0;                   ///< 0, or the control steps of that trial before it happened
  /// What changed: expectedModule() of its one kind, Full for several.
  DurableModule expected_module = DurableModule::Full;
  std::string controller;         ///< the durable controller watched (empty when the run has none)
  long frame = -1;                ///< its first frame after the change (DurableFrame::frame); -1 without one
  int detected_after_frames = -1;  ///< its frames from the change to the detection (1 = the first frame); -1 never
  std::optional<DurableModule> module_first;  ///< the module of its first refit after the change (none: no refit)
  std::optional<DurableModule> module;        ///< the module of its last refit or refinement before the next change
  int refits = 0, escalations = 0;
  int samples_used = 0;           ///< frames of the refits that resumed the task (not of the later refinements)
  double refit_seconds = 0;       ///< wall time of those refits
  DurableStop stopped = DurableStop::None;  ///< a stop it made in this stretch
  int trials_after = 0, converged_after = 0;  ///< its trials in this stretch, and how many converged
  ChangeOutcome outcome = ChangeOutcome::NoTrialAfter;
  /// How its trials that did not converge ended, e.g. "target_not_visible x6" (empty: none).
  std::string trials_ended;
  /// The outcome in a few words: "adapted (module)", or what went wrong ("not detected", "not
  /// explained", "not resolved"), the stop it made and how the trials ended. summary.json's
  /// `outcome`.
  std::string outcomeText() const;
  /// Held-out samples of the changed world drawn at the end of the stretch, and the mean error
  /// on them of the true model (the floor), the learned model without adaptation (its known
  /// pairs only) and the durable controller's model then.
  int heldout = 0;
  double floor_px = std::nan(""), stale_px = std::nan(""), after_px = std::nan("");
  double ratioAfter() const { return after_px / floor_px; }
  /// What the last refit or refinement of the stretch forecast of ratioAfter() (at the
  /// configurations the task went to before the change; DurableEvent::forecast_ratio)
  double forecast_ratio = std::nan("");
  double prior_scale = 1;  ///< that refit's size of change (DurableEvent::prior_scale)
};
/// The kinds joined by "+" ("camera_moved", "camera_moved+camera_refocused"): summary.json's `kind`.
std::string toString(const std::vector<ChangeKind>& kinds);

/// One camera image with the detections in it.
struct ViewFrame {
  Image image;
  std::vector<Observation> detections;
  std::string caption;
};

/// One round of learning while collecting (scenario collect.up_to): the samples learned from,
/// the forecast of the model's error on new samples, and the samples it asked for.
struct CollectRound {
  int samples = 0;
  double expected_ratio = 0;  ///< NaN when learning failed or gave no forecast
  int samples_for_105 = 0;
};

struct VariantResult {
  std::string name, robot, backend;
  std::uint64_t seed = 0;
  std::vector<std::string> events;  ///< the changes of the world, described
  std::string calibration;          ///< how the calibrated baseline was calibrated
  LearnMethod method = LearnMethod::Dvs;
  // learning
  bool learned_ok = false;
  std::string learn_error;          ///< why learning failed
  Model learned;                    ///< valid when learned_ok
  LearnSummary learn;
  int samples = 0, test_samples = 0;
  std::vector<CollectRound> collect_rounds;  ///< with collect.up_to: each round (the last is the model's)
  double test_mean_px = 0, test_median_px = 0;  ///< NaN without a model or test samples
  double collect_seconds = 0, learn_seconds = 0, servo_seconds = 0;
  // servoing
  std::vector<ControllerStats> stats;  ///< one per controller, in the scenario's order
  std::vector<TrialResult> trials;     ///< every controller's trials
  // one trial seen by camera 0 (empty frames when the world does not render)
  std::string view_caption;
  std::vector<Observation> view_target;  ///< the target pixels of that trial
  int view_camera = 0;
  ViewFrame view_start, view_goal, view_end;
  std::vector<ViewFrame> animation;
  // changes during the task
  std::vector<ChangeResult> changes;
  std::string durable_controller;   ///< the controller whose log is below (empty: none ran)
  DurableLog durable_log;
};

struct RunResult {
  std::string scenario, description, file, backend;
  std::uint64_t seed = 0;
  double seconds = 0;
  std::vector<VariantResult> variants;
};

/// Where a run is, for a progress display.
struct RunProgress {
  enum class Phase { Variant, Collected, Learned, Trial, VariantDone };
  Phase phase = Phase::Variant;
  std::string variant;
  int done = 0, total = 0;  ///< Trial: trials done of all controllers' trials in this variant
  std::string message;      ///< a line for a person
};

struct RunOptions {
  WorldFactory make_world = makeModelSimWorld;
  ControllerRegistry controllers;  ///< must hold every controller the scenario names
  std::function<void(const RunProgress&)> progress;  ///< may be empty
  bool views = true;               ///< render the camera views of one trial per variant
  int heldout_after_change = 30;   ///< held-out samples drawn at the end of each change's stretch
};

/// Runs a loaded scenario. Throws FormatError for a bad learn/servo/events/variants section,
/// std::invalid_argument / std::runtime_error for a world that cannot be built; a variant
/// whose learning fails is reported in its result (the model-free controllers still run), and
/// a trial that cannot run is reported with its stop reason.
RunResult runScenario(const Scenario& sc, const RunOptions& o);

}  // namespace dvs
