#include "dvs/durable.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <iomanip>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

#include "dvs/evaluate.hpp"
#include "dvs/plan.hpp"
#include "dvs/ring.hpp"
#include "util.hpp"

namespace dvs {
using detail::Clock;
using detail::joined;
using detail::kNaN;
using detail::sameView;

const char* toString(DurableModule m) {
  switch (m) {
    case DurableModule::CameraPose: return "camera_pose";
    case DurableModule::CameraIntrinsics: return "camera_intrinsics";
    case DurableModule::NewCamera: return "new_camera";
    case DurableModule::NewFeatures: return "new_features";
    case DurableModule::Structure: return "structure";
    case DurableModule::Kinematics: return "kinematics";
    case DurableModule::Full: return "full";
  }
  return "?";
}

const char* toString(const std::optional<DurableModule>& m) { return m ? toString(*m) : "none"; }

DurableModule expectedModule(ChangeKind k) {
  switch (k) {
    case ChangeKind::camera_moved: return DurableModule::CameraPose;
    case ChangeKind::camera_added: return DurableModule::NewCamera;
    case ChangeKind::camera_refocused: return DurableModule::CameraIntrinsics;
    case ChangeKind::marker_swapped: return DurableModule::NewFeatures;
    case ChangeKind::kinematics_changed: return DurableModule::Kinematics;
  }
  return DurableModule::Full;
}

const char* toString(DurableStop s) {
  switch (s) {
    case DurableStop::None: return "";
    case DurableStop::UnexplainedChange: return "unexplained_change";
    case DurableStop::MarkerLost: return "marker_lost";
    case DurableStop::ArmStalled: return "arm_stalled";
  }
  return "?";
}

const char* toString(DurableAction a) {
  switch (a) {
    case DurableAction::Detected: return "detected";
    case DurableAction::Refit: return "refit";
    case DurableAction::Escalated: return "escalated";
    case DurableAction::Verified: return "verified";
    case DurableAction::Refined: return "refined";
    case DurableAction::Failed: return "failed";
    case DurableAction::Lost: return "lost";
    case DurableAction::Stalled: return "stalled";
  }
  return "?";
}

DurableStop stopOf(DurableAction a) {
  switch (a) {
    case DurableAction::Failed: return DurableStop::UnexplainedChange;
    case DurableAction::Lost: return DurableStop::MarkerLost;
    case DurableAction::Stalled: return DurableStop::ArmStalled;
    case DurableAction::Detected:
    case DurableAction::Refit:
    case DurableAction::Escalated:
    case DurableAction::Verified:
    case DurableAction::Refined: return DurableStop::None;
  }
  return DurableStop::None;
}

const char* toString(DurableState s) {
  switch (s) {
    case DurableState::Servo: return "servo";
    case DurableState::Probe: return "probe";
    case DurableState::Excite: return "excite";
    case DurableState::Fit: return "fit";
  }
  return "?";
}

std::string DurableOptions::validate() const {
  if (detector.window < 1) return "detector.window must be at least 1";
  if (camera_excitation < 1 || kinematics_excitation < 1 || full_excitation < 10)
    return "excitation frames must be at least 1 (10 for a full re-learn)";
  if (!(excitation_rad > 0 && excitation_rad < 1) || !(full_excitation_rad > 0 && full_excitation_rad < 1))
    return "excitation_rad must be in (0, 1) rad";
  if (verify_frames < 1 || refine_frames < 1) return "verify_frames and refine_frames must be at least 1";
  if (!(simpler_margin >= 1) || !(structure_margin >= 1)) return "simpler_margin and structure_margin must be >= 1";
  if (!(undecided_margin >= 1) || undecided_margin > std::min(simpler_margin, structure_margin))
    return "undecided_margin must be in [1, min(simpler_margin, structure_margin)]";
  if (!(excite_gain > 0 && excite_gain <= 1)) return "excite_gain must be in (0, 1]";
  if (!(waypoint_rad > 0)) return "waypoint_rad must be > 0";
  if (new_module_frames < 1) return "new_module_frames must be at least 1";
  if (max_lost_frames < 1) return "max_lost_frames must be at least 1";
  if (max_stalled_frames < 1) return "max_stalled_frames must be at least 1";
  if (max_frames_kept < full_excitation) return "max_frames_kept must hold a full re-learn's frames";
  if (excitation_candidates < 1 || excitation_candidates > 1000) return "excitation_candidates must be in 1..1000";
  if (!(model_ratio >= 1)) return "model_ratio must be at least 1 (a forecast over the noise floor)";
  if (!(forecast_margin > 1)) return "forecast_margin must be above 1";
  if (max_excitation_frames < 1 || max_excitation_frames > max_frames_kept)
    return "max_excitation_frames must be in 1..max_frames_kept";
  if (std::string e = prior.validate(); !e.empty()) return "prior: " + e;
  return learn.validate();
}

DurableOptions liveDurableOptions() {
  DurableOptions d;
  d.excite_gain = 0.5;
  d.log_frames = false;
  d.refine_while_servoing = true;
  d.keep_still_frames = false;
  d.background_fits = true;
  return d;
}

namespace {

/// Mean pixel error of m over the (camera, feature) pairs of d it knows, of the cameras `cams`
/// only when given (NaN when none).
double knownError(const Model& m, const Dataset& d, const std::vector<int>& cams = {}) {
  const ErrorStats e = evaluateKnown(m, d, cams);
  return e.count ? e.mean : kNaN;
}

/// The next rung of the ladder after a module that did not hold.
DurableModule nextRung(DurableModule m) {
  switch (m) {
    case DurableModule::CameraPose: return DurableModule::CameraIntrinsics;
    case DurableModule::CameraIntrinsics:
    case DurableModule::NewCamera:
    case DurableModule::NewFeatures: return DurableModule::Structure;
    case DurableModule::Structure: return DurableModule::Kinematics;
    case DurableModule::Kinematics:
    case DurableModule::Full: return DurableModule::Full;
  }
  return DurableModule::Full;
}

class Durable final : public DurableController {
 public:
  Durable(const Model& learned, ServoFactory inner, const DurableOptions& o)
      : model_(learned),
        make_inner_(std::move(inner)),
        o_(o),
        opts_(std::make_shared<const DurableOptions>(o)),
        rng_(o.learn.seed ^ 0x5eedd0ab1eULL) {
    if (!make_inner_) throw std::invalid_argument("durable controller: no inner servo factory");
    if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument("durable controller: " + e);
    frames_ = Ring<Frame>(o.max_frames_kept);
    adopt(learned);
    model_ratio_ = o.model_ratio;
  }

  std::string name() const override { return "durable"; }
  const Model* model() const override { return &model_; }
  const DurableLog& log() const override { return log_; }
  bool adapting() const override { return state_ != State::Servo; }
  bool fitting() const override { return pending_.has_value(); }
  const std::vector<Observation>* retarget() override {
    if (!retargeted_) return nullptr;
    retargeted_ = false;
    return &target_;
  }

  void reset(const ControlInput& in) override {
    ++trial_;
    waypoints_.clear();
    target_q_ = in.target_q ? *in.target_q : Eigen::VectorXd();
    target_ = *in.target_obs;
    retargeted_ = false;
    refine();
    inner_->reset(in);
    inner_fresh_ = false;
    // A target this model cannot predict (a new marker's features): watch the first frames
    // before servoing (the detector needs a window of them).
    if (state_ == State::Servo && in.target->count() < 4) {
      state_ = State::Probe;
      probe_frames_ = 0;
    }
  }

  void targetChanged(const ControlInput& in) override {
    if (!inner_fresh_) inner_->targetChanged(in);  // (a fresh inner servo is reset on its first step)
  }

  std::string step(const ControlInput& in, Eigen::VectorXd& qdot) override {
    ++frame_;
    const Eigen::VectorXd& q = *in.q;
    // (copied only when the world's cameras change: a step allocates nothing for it otherwise)
    if (in.cameras->size() != cameras_.size()) cameras_ = *in.cameras;
    features_ = in.current->features;
    // kept in the slot of the frame it replaces (the same view, or the oldest kept): copied into
    // its storage, so that an unchanged world's frame allocates nothing once the slots are full
    const bool replace = !o_.keep_still_frames && !frames_.empty() && sameView(frames_.back().s.q, q);
    Frame& fr = replace ? frames_.back() : frames_.pushBack();
    fr.index = frame_;
    fr.s.q = q;
    // (room for every pair of the model's, made once per slot: a view with more detections than
    // the slot's last one would grow it again)
    const std::size_t pairs = static_cast<std::size_t>(model_.numCameras()) * static_cast<std::size_t>(model_.numFeatures());
    if (fr.s.obs.capacity() < pairs) fr.s.obs.reserve(pairs);
    fr.s.obs.assign(in.current_obs->begin(), in.current_obs->end());
    const bool fired = det_->add(q, fr.s.obs);
    fr.suspect = det_->frameSuspect();
    logFrame(in);
    qdot.setZero();

    // Nothing at all in view for a while: the marker is gone (or every camera is blind).
    if (in.current_obs->empty()) {
      if (++lost_ >= o_.max_lost_frames) {
        // the module it was re-learning, if any (a marker lost while servoing re-learns nothing)
        const bool relearning = state_ == State::Excite || state_ == State::Fit;
        event(DurableAction::Lost, relearning ? std::optional(excitedModule()) : std::nullopt, {},
              "no detection in " + std::to_string(lost_) + " frames");
        drop();  // a fit running is of a world the robot stopped in
        lost_ = 0;
        state_ = State::Servo;
        return toString(DurableStop::MarkerLost);
      }
      if (state_ == State::Servo) return "";  // hold still and wait for the marker to come back
    } else {
      lost_ = 0;
    }

    // A refinement running in the background: a change seen meanwhile makes it a fit of the
    // world before (dropped); a finished one is taken.
    forgetDropped();
    if (pending_ && state_ != State::Fit) {
      if (fired) drop();
      else if (ready()) {
        const Pending p = collect();
        refined(p.job->d, *p.choice);
      }
    }

    switch (state_) {
      case State::Fit:
        if (!ready()) return "";  // hold still while the fits run
        return fitDone(in, qdot);
      case State::Probe:
        if (fired) return onDetection(in, qdot);
        if (++probe_frames_ > o_.detector.window + 1) {
          state_ = State::Servo;
          return "target_unpredictable";
        }
        return "";
      case State::Excite:
        return excite(in, qdot);
      case State::Servo:
        break;
    }
    if (fired) return onDetection(in, qdot);
    if (verify_until_ >= 0 && frame_ >= verify_until_) {
      event(DurableAction::Verified, module_, module_cameras_, "no change seen in the " + std::to_string(o_.verify_frames) +
                                                      " frames after the refit");
      verify_until_ = -1;
    }
    // Only cameras or features the model has never seen (a new marker put on during the
    // trial, before the detector's window is full): nothing to servo on; hold still while the
    // detector decides.
    if (knownDetections(*in.current_obs) < kMinKnownDetections) return "";
    if (o_.refine_while_servoing && framesSinceChange() >= fitted_frames_ + o_.refine_frames) refine();
    if (inner_fresh_) {
      inner_->reset(in);
      inner_fresh_ = false;
    }
    return inner_->step(in, qdot);
  }

 private:
  using State = DurableState;
  struct Frame {
    long index = 0;
    Sample s;
    bool suspect = false;  ///< some camera disagreed with the model, or new cameras / features
  };

  static constexpr int kMinKnownDetections = 4;  ///< a point servo's fewest features (ServoOptions::min_features)
  int knownDetections(const std::vector<Observation>& obs) const {
    int n = 0;
    for (const Observation& o : obs) n += o.camera < model_.numCameras() && o.feature < model_.numFeatures();
    return n;
  }

  void adopt(const Model& m) {
    model_ = m;
    ChangeDetectorOptions d = o_.detector;
    det_ = std::make_unique<ChangeDetector>(model_, d);
    inner_ = make_inner_(model_);
    inner_fresh_ = true;
  }

  void logFrame(const ControlInput& in) {
    if (!o_.log_frames) return;
    DurableFrame f;
    f.frame = frame_;
    f.trial = trial_;
    f.camera_px = det_->frameErrors();
    f.threshold_px = det_->threshold();
    f.task_px = meanFeatureError(*in.current, *in.target);
    f.state = state_;
    log_.frames.push_back(std::move(f));
  }

  /// The module an excitation is for: the first candidate still open.
  DurableModule excitedModule() const { return candidates_.empty() ? module_ : candidates_.front(); }

  DurableEvent& event(DurableAction what, std::optional<DurableModule> m, const std::vector<int>& cams,
                      const std::string& detail) {
    DurableEvent e;
    e.frame = frame_;
    e.trial = trial_;
    e.what = what;
    e.module = m;
    for (int c : cams)
      if (c >= 0 && c < static_cast<int>(cameras_.size())) e.cameras.push_back(cameras_[static_cast<std::size_t>(c)].name);
    e.detail = detail;
    log_.events.push_back(e);
    return log_.events.back();
  }

  /// Nothing explains the change: stop the trial with a reason, and remember the cameras so
  /// that the same unexplained change stops the next trials at once (no new excitation).
  std::string fail(const std::vector<int>& cams, const std::string& detail) {
    event(DurableAction::Failed, module_, cams, detail);
    failed_cams_ = cams;
    has_failed_ = true;
    state_ = State::Servo;
    return toString(DurableStop::UnexplainedChange);
  }

  /// The rung after `m`, or false when there is none: a change seen by some cameras only is a
  /// change of those cameras (pose, then intrinsics), never of the arm or the marker.
  bool nextOf(DurableModule m, const std::vector<int>& cams, DurableModule& next) const {
    if (m == DurableModule::Full) return false;
    if (m == DurableModule::CameraIntrinsics && !cams.empty() && static_cast<int>(cams.size()) < model_.numCameras())
      return false;
    next = nextRung(m);
    return true;
  }

  /// The detector fired: a new change (plan the module and its data), or the change being
  /// verified came back (escalate).
  std::string onDetection(const ControlInput& in, Eigen::VectorXd& qdot) {
    qdot.setZero();
    const std::vector<int> changed = det_->changedCameras();
    const bool same_module =
        changed.empty() || module_cameras_.empty() ||
        std::any_of(changed.begin(), changed.end(), [&](int c) {
          return std::find(module_cameras_.begin(), module_cameras_.end(), c) != module_cameras_.end();
        });
    if (verify_until_ >= 0 && frame_ <= verify_until_ && same_module && !det_->newCamera() && !det_->newFeatures()) {
      verify_until_ = -1;
      DurableModule next;
      if (!nextOf(module_, module_cameras_, next))
        return fail(changed, std::string(toString(module_)) + " does not hold and nothing is left to try: " + det_->describe());
      event(DurableAction::Escalated, next, changed.empty() ? module_cameras_ : changed,
            std::string(toString(module_)) + " did not hold (" + det_->describe() + ")");
      plan({next}, changed.empty() ? module_cameras_ : changed);
      return "";
    }
    // Soon after a change, a camera drifting above the threshold is most often the refitted
    // module seen from new poses: fit the same module again on every frame since the change,
    // and keep it when it explains the frames that fired.
    if (changed_ && !has_failed_ && !det_->newCamera() && !det_->newFeatures() &&
        frame_ - change_frame_ < o_.max_frames_kept && !candidates_.empty()) {
      const FitJob j = fitJob();
      const std::optional<Choice> ch = fitInlineOr(After::Recheck, j, changed);
      if (!ch) return "";  // in the background: fitDone() carries on
      if (rechecked(j.d, *ch, changed)) return "";
    }
    return newChange(changed);
  }

  /// A change to handle: the candidate modules, and the excitation that tells them apart.
  std::string newChange(const std::vector<int>& changed) {
    // The change that could not be explained before, still there: stop again, at once.
    if (has_failed_ && changed == failed_cams_ && !det_->newCamera() && !det_->newFeatures())
      return fail(changed, "still unexplained: " + det_->describe());
    // A new change: its frames are the suspect ones at the end of the buffer; every module is
    // fitted from the model as it was before it.
    verify_until_ = -1;
    has_failed_ = false;
    base_ = model_;
    base_ratio_ = model_ratio_;
    changed_ = true;
    fitted_frames_ = 0;
    change_frame_ = frame_;
    for (int i = frames_.size() - 1; i >= 0 && frames_[i].suspect; --i) change_frame_ = frames_[i].index;
    std::vector<DurableModule> candidates;
    std::vector<int> cams;
    if (det_->newCamera()) {
      candidates = {DurableModule::NewCamera};
    } else if (det_->newFeatures()) {
      candidates = {DurableModule::NewFeatures};
    } else if (det_->everySeeingCameraChanged()) {
      candidates = {DurableModule::Structure, DurableModule::Kinematics};
    } else {
      candidates = {DurableModule::CameraPose, DurableModule::CameraIntrinsics};
      cams = changed;
    }
    event(DurableAction::Detected, candidates.front(), changed, det_->describe());
    plan(candidates, cams);
    return "";
  }

  void plan(const std::vector<DurableModule>& candidates, const std::vector<int>& cams) {
    candidates_ = candidates;
    cams_ = cams;
    attempts_ = 0;
    need_ = 1;
    for (DurableModule m : candidates) need_ = std::max(need_, framesFor(m));
    state_ = State::Excite;
    hold_q_ = frames_.back().s.q;
    waypoints_.clear();
    stall_q_ = hold_q_;
    stalled_ = 0;
  }

  int framesFor(DurableModule m) const {
    switch (m) {
      case DurableModule::CameraPose:
      case DurableModule::CameraIntrinsics: return o_.camera_excitation;
      case DurableModule::NewCamera:
      case DurableModule::NewFeatures: return o_.new_module_frames;
      case DurableModule::Structure:
      case DurableModule::Kinematics: return o_.kinematics_excitation;
      case DurableModule::Full: return o_.full_excitation;
    }
    return 1;
  }

  /// Frames since the change, as a dataset of the world's cameras and features.
  Dataset changeData() const {
    Dataset d;
    d.dof = model_.dof();
    d.features = std::max(features_, model_.numFeatures());
    d.cameras = cameras_;
    if (o_.tag_corners) d.squares = tagCornerSquares(d.features);
    for (const Frame& f : frames_) {
      if (f.index < change_frame_ || f.s.obs.empty()) continue;
      d.samples.push_back(f.s);
    }
    return d;
  }

  /// Frames since the change with detections (changeData()'s samples, counted without copying).
  int framesSinceChange() const {
    if (!changed_) return 0;
    int n = 0;
    for (const Frame& f : frames_) n += f.index >= change_frame_ && !f.s.obs.empty();
    return n;
  }

  /// Distinct configurations among the frames since the change (a robot held still gives the
  /// same geometry frame after frame).
  int distinctFrames() const {
    int n = 0;
    const Eigen::VectorXd* last = nullptr;
    for (const Frame& f : frames_) {
      if (f.index < change_frame_ || f.s.obs.empty()) continue;
      if (!last || !sameView(f.s.q, *last)) ++n;
      last = &f.s.q;
    }
    return n;
  }

  /// Where the task goes, for the refits' forecasts: the distinct configurations of the kept
  /// frames before the change (all kept frames when none is), at most 60, evenly spread.
  std::vector<Eigen::VectorXd> taskConfigurations() const {
    std::vector<Eigen::VectorXd> before, since;
    for (const Frame& f : frames_) {
      std::vector<Eigen::VectorXd>& into = f.index < change_frame_ ? before : since;
      if (into.empty() || !sameView(f.s.q, into.back())) into.push_back(f.s.q);
    }
    const std::vector<Eigen::VectorXd>& from = before.empty() ? since : before;
    const std::size_t keep = 60;
    if (from.size() <= keep) return from;
    std::vector<Eigen::VectorXd> out;
    for (std::size_t i = 0; i < keep; ++i) out.push_back(from[i * from.size() / keep]);
    return out;
  }

  std::string excite(const ControlInput& in, Eigen::VectorXd& qdot) {
    if (distinctFrames() >= need_) return decide(in, qdot);
    const Eigen::VectorXd& q = *in.q;
    // Asked to move, the arm stays where it is (a protective stop, a driver not listening):
    // no new view will come, so stop rather than ask for ever.
    if (!sameView(stall_q_, q)) {
      stall_q_ = q;
      stalled_ = 0;
    } else if (++stalled_ >= o_.max_stalled_frames) {
      event(DurableAction::Stalled, excitedModule(), cams_,
            "the arm moved less than 1 mrad in " + std::to_string(stalled_) + " frames of excitation");
      stalled_ = 0;
      waypoints_.clear();
      state_ = State::Servo;
      return toString(DurableStop::ArmStalled);
    }
    // Keep the marker in view: a waypoint where the cameras see less than half of what they
    // saw at the hold pose is abandoned, and the robot heads back.
    const std::size_t seen_now = in.current_obs->size();
    if (!waypoints_.empty() && 2 * seen_now < hold_seen_) waypoints_.assign(1, hold_q_);
    if (!waypoints_.empty() && (waypoints_.front() - q).norm() < o_.waypoint_rad) waypoints_.erase(waypoints_.begin());
    if (waypoints_.empty()) {
      if (hold_q_.size() != q.size()) hold_q_ = q;
      hold_seen_ = std::max<std::size_t>(seen_now, 4);
      const bool full = std::find(candidates_.begin(), candidates_.end(), DurableModule::Full) != candidates_.end();
      std::normal_distribution<double> g(0.0, full ? o_.full_excitation_rad : o_.excitation_rad);
      std::vector<Eigen::VectorXd> drawn(static_cast<std::size_t>(o_.excitation_candidates), hold_q_);
      for (Eigen::VectorXd& w : drawn) {
        for (int i = 0; i < w.size(); ++i) w[i] += g(rng_);
        if (in.limits && in.limits->lower.size() == w.size() && in.limits->upper.size() == w.size()) {
          const Eigen::VectorXd margin = 0.05 * (in.limits->upper - in.limits->lower);
          w = w.cwiseMax(in.limits->lower + margin).cwiseMin(in.limits->upper - margin);
        }
      }
      waypoints_.push_back(drawn[static_cast<std::size_t>(plannedWaypoint(drawn))]);
    }
    // Every frame on the way is a sample too (the loop scales qdot to the velocity limits).
    qdot = o_.excite_gain * (waypoints_.front() - q) / in.dt;
    return "";
  }

  /// The most informative of `drawn` for the widest module being fitted (plan.hpp), with the
  /// frames since the change counted as taken (modules the model lacks through planSamples'
  /// stand-ins). 0 when there is nothing to plan with.
  int plannedWaypoint(const std::vector<Eigen::VectorXd>& drawn) const {
    if (drawn.size() < 2) return 0;
    PlanTarget t;  // every candidate module at once (a full re-learn planned as the kinematics')
    for (DurableModule m : candidates_) {
      const RefitModules r = modulesOf(m == DurableModule::Full ? DurableModule::Kinematics : m, cams_, o_);
      for (int c : r.cameras)
        if (std::find(t.modules.cameras.begin(), t.modules.cameras.end(), c) == t.modules.cameras.end())
          t.modules.cameras.push_back(c);
      t.modules.intrinsics |= r.intrinsics;
      t.modules.structure |= r.structure;
      t.modules.kinematics |= r.kinematics;
      t.new_camera |= m == DurableModule::NewCamera;
      t.new_features |= m == DurableModule::NewFeatures;
    }
    std::vector<Eigen::VectorXd> taken;
    for (const Frame& f : frames_)
      if (f.index >= change_frame_ && !f.s.obs.empty()) taken.push_back(f.s.q);
    try {
      return planSamples(base_, drawn, t, 1, taken).front();
    } catch (const std::invalid_argument&) {
      return 0;  // e.g. no camera named: the first drawn
    }
  }

  /// The cameras whose observations judge a fit of module m: the module's cameras for a camera
  /// module, the new cameras for a new one, every camera otherwise (empty = all).
  static std::vector<int> judgedCameras(DurableModule m, const std::vector<int>& cams, const Model& base,
                                        const Model& fitted) {
    if (m == DurableModule::CameraPose || m == DurableModule::CameraIntrinsics) return cams;
    if (m == DurableModule::NewCamera) {
      std::vector<int> c;
      for (int i = base.numCameras(); i < fitted.numCameras(); ++i) c.push_back(i);
      return c;
    }
    return {};
  }

  static RefitModules modulesOf(DurableModule m, const std::vector<int>& cams, const DurableOptions& o) {
    RefitModules r;
    r.prior = o.prior;
    r.prior.noise_px = std::max(0.05, o.detector.noise_px);
    switch (m) {
      case DurableModule::CameraPose: r.cameras = cams; break;
      case DurableModule::CameraIntrinsics:
        r.cameras = cams;
        r.intrinsics = true;
        break;
      case DurableModule::NewCamera:
      case DurableModule::NewFeatures: break;
      case DurableModule::Structure: r.structure = true; break;
      case DurableModule::Kinematics:
        r.structure = true;
        r.kinematics = true;
        break;
      case DurableModule::Full: break;
    }
    return r;
  }

  /// Fits every candidate to the frames since the change and keeps the simplest that explains
  /// them; escalates (more frames, the next module) when none does.
  struct Fit {
    DurableModule module;
    Model model;
    double residual = kNaN;
    std::string error;
    double forecast = kNaN;  ///< its forecast over the floor at the task's configurations
    double prior_scale = 1;  ///< the size of change its frames chose (LearnSummary::prior_scale)
  };
  struct Choice {
    std::vector<Fit> fits;
    int chosen = -1;  ///< index into fits, -1 when none fits
    /// a richer candidate explains the frames better than the chosen one, by more than
    /// undecided_margin but within the margin: more frames would tell
    bool undecided = false;
    double seconds = 0;
    std::string why;  ///< each candidate's residual, for a person
  };

  /// What a fit reads, copied: in the background it runs on a thread of its own.
  struct FitJob {
    Dataset d;  ///< the frames since the change
    std::vector<DurableModule> candidates;
    std::vector<int> cams;
    Model base;  ///< the model before the change
    RefitForecast where;
  };
  FitJob fitJob() const {
    FitJob j;
    j.d = changeData();
    j.candidates = candidates_;
    j.cams = cams_;
    j.base = base_;
    j.where.at = taskConfigurations();
    j.where.model_ratio = base_ratio_;
    return j;
  }

  /// Fits every candidate module to the job's frames, from the model as it was before the
  /// change, and chooses the simplest whose residual is within the margin of the best.
  static Choice fitCandidates(const FitJob& j, const DurableOptions& o) {
    Choice ch;
    const auto t0 = Clock::now();
    const Dataset& d = j.d;
    for (DurableModule m : j.candidates) {
      Fit f{m, Model(), kNaN, ""};
      try {
        LearnSummary sum;
        if (m == DurableModule::Full) {
          f.model = learn(d, o.learn, &sum);
        } else {
          std::vector<int> cams = j.cams;
          if ((m == DurableModule::CameraPose || m == DurableModule::CameraIntrinsics) && cams.empty())
            for (int c = 0; c < j.base.numCameras(); ++c) cams.push_back(c);
          f.model = refit(j.base, d, modulesOf(m, cams, o), o.learn, &sum, j.where);
        }
        f.forecast = sum.expected_ratio;
        f.prior_scale = sum.prior_scale;
        // judged on the cameras it changed (another camera's own error is not this module's)
        f.residual = knownError(f.model, d, judgedCameras(m, j.cams, j.base, f.model));
        if (!std::isfinite(f.residual)) f.error = "no prediction";
      } catch (const std::exception& e) {
        f.error = e.what();
      }
      ch.fits.push_back(std::move(f));
    }
    ch.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    const double margin = j.candidates.front() == DurableModule::CameraPose ? o.simpler_margin : o.structure_margin;
    double best = kNaN;
    for (const Fit& f : ch.fits)
      if (f.error.empty() && !(f.residual >= best)) best = f.residual;
    for (std::size_t i = 0; i < ch.fits.size() && ch.chosen < 0; ++i)
      if (ch.fits[i].error.empty() && ch.fits[i].residual <= margin * best) ch.chosen = static_cast<int>(i);
    if (ch.chosen >= 0) ch.undecided = ch.fits[static_cast<std::size_t>(ch.chosen)].residual > o.undecided_margin * best;
    ch.why = joined(ch.fits, "; ", [](const Fit& f) {
      std::ostringstream why;
      why.precision(3);
      why << toString(f.module) << ": ";
      if (f.error.empty()) why << f.residual << " px";
      else why << f.error;
      return why.str();
    });
    return ch;
  }

  /// Adopts a fit: the new model, its detector and servo, the target predicted again.
  void take(const Fit& f, const Choice& ch, const Dataset& d, DurableAction what) {
    module_ = f.module;
    module_cameras_ = cams_;
    if (module_ == DurableModule::NewCamera)
      for (int c = base_.numCameras(); c < f.model.numCameras(); ++c) module_cameras_.push_back(c);
    DurableEvent& e = event(what, module_, module_cameras_, ch.why);
    e.samples = static_cast<int>(d.samples.size());
    e.seconds = ch.seconds;
    e.before_px = knownError(base_, d, judgedCameras(module_, cams_, base_, f.model));
    e.after_px = f.residual;
    e.forecast_ratio = f.forecast;
    e.prior_scale = f.prior_scale;
    if (std::isfinite(f.forecast)) model_ratio_ = std::max(1.0, f.forecast);
    adopt(f.model);
    fitted_frames_ = static_cast<int>(d.samples.size());
    predictTarget(d);
  }

  /// Fits every candidate to the frames since the change and keeps the simplest that explains
  /// them; escalates (more frames, the next module) when none does.
  std::string decide(const ControlInput& in, Eigen::VectorXd& qdot) {
    const FitJob j = fitJob();
    const std::optional<Choice> ch = fitInlineOr(After::Decide, j);
    return ch ? decided(in, qdot, j.d, *ch) : "";
  }

  /// The candidates fitted to d (ch): refit and resume, take more frames, escalate, or fail.
  std::string decided(const ControlInput& in, Eigen::VectorXd& qdot, const Dataset& d, const Choice& ch) {
    const double accept = 0.5 * det_->threshold();
    const Fit* chosen = ch.chosen >= 0 ? &ch.fits[static_cast<std::size_t>(ch.chosen)] : nullptr;
    if (!chosen || !(chosen->residual <= accept)) {
      // Not explained yet: more frames for the same modules (a refit that lacked data), then
      // the next module up the ladder.
      if (!chosen && attempts_ < 3) {
        ++attempts_;
        need_ = distinctFrames() + 4;
        event(DurableAction::Escalated, candidates_.back(), cams_, "more frames: " + ch.why);
        return excite(in, qdot);
      }
      DurableModule next;
      if (!nextOf(candidates_.back(), cams_, next))
        return fail(cams_.empty() ? det_->changedCameras() : cams_, "nothing explains the change: " + ch.why);
      std::ostringstream os;
      os << "not explained (accept " << accept << " px): " << ch.why;
      event(DurableAction::Escalated, next, cams_, os.str());
      const std::vector<int> cams = cams_;
      plan({next}, cams);
      return excite(in, qdot);
    }
    const int have = distinctFrames();
    // Explained, but the frames cannot tell it from a richer module yet: twice the frames.
    if (ch.undecided && have < o_.max_excitation_frames) {
      need_ = std::min(o_.max_excitation_frames, 2 * have);
      event(DurableAction::Escalated, chosen->module, cams_,
            "more frames: the frames cannot tell the modules apart yet (" + ch.why + "); " + std::to_string(need_) +
                " frames");
      return excite(in, qdot);
    }
    // Explained, but not yet determined: the forecast on where the task goes says how many
    // frames would bring it within the margin (a module's variance falls as 1 / frames).
    const double limit = o_.forecast_margin * base_ratio_;
    if (chosen->forecast > limit && have < o_.max_excitation_frames) {
      const double now = chosen->forecast * chosen->forecast - base_ratio_ * base_ratio_;
      const double want = limit * limit - base_ratio_ * base_ratio_;
      const int more = static_cast<int>(std::ceil(have * now / want)) - have;
      need_ = std::min(o_.max_excitation_frames, have + std::max(1, more));
      std::ostringstream os;
      os << std::fixed << std::setprecision(3);
      os << "more frames: " << toString(chosen->module) << " from " << have << " frames is forecast at " << chosen->forecast
         << "x the floor on the task's poses, above " << limit << "x; " << need_ << " frames";
      event(DurableAction::Escalated, chosen->module, cams_, os.str());
      return excite(in, qdot);
    }
    take(*chosen, ch, d, DurableAction::Refit);
    if (chosen->forecast > limit) {  // at the frame cap: it resumes, and says how well it knows the module
      std::ostringstream os;
      os << std::fixed << std::setprecision(3);  // digits enough to tell the forecast from the limit
      os << "; resumed at the cap of " << o_.max_excitation_frames << " frames with a forecast of " << chosen->forecast
         << "x the floor, above " << limit << "x: the refinements between trials take it further";
      log_.events.back().detail += os.str();
    }
    state_ = State::Servo;
    verify_until_ = frame_ + o_.verify_frames;
    return "";
  }

  /// Between trials: the task's own frames since the change are more data for the same
  /// choice; fit again when enough new ones came.
  void refine() {
    if (!changed_ || has_failed_ || state_ != State::Servo || verify_until_ >= 0 || pending_) return;
    const int n = framesSinceChange();
    if (n < fitted_frames_ + o_.refine_frames || fitted_frames_ >= o_.max_frames_kept) return;
    const FitJob j = fitJob();
    if (const std::optional<Choice> ch = fitInlineOr(After::Refine, j)) refined(j.d, *ch);
  }

  /// The same module fitted again on every frame since the change (recheck): taken when it
  /// explains the frames since the change and the latest ones, the cameras that fired.
  bool rechecked(const Dataset& d, const Choice& ch, const std::vector<int>& changed) {
    if (ch.chosen < 0) return false;
    const Fit& f = ch.fits[static_cast<std::size_t>(ch.chosen)];
    Dataset recent = d;
    const std::size_t keep = std::min<std::size_t>(recent.samples.size(), static_cast<std::size_t>(o_.detector.window));
    recent.samples.erase(recent.samples.begin(), recent.samples.end() - static_cast<std::ptrdiff_t>(keep));
    const double now = knownError(f.model, recent, changed);
    if (!(f.residual <= 0.5 * det_->threshold() && now <= 0.5 * det_->threshold())) return false;
    take(f, ch, d, DurableAction::Refined);
    verify_until_ = frame_ + o_.verify_frames;
    return true;
  }

  /// A refinement's fits: the chosen module taken when it explains the frames.
  void refined(const Dataset& d, const Choice& ch) {
    if (ch.chosen < 0) return;
    const Fit& f = ch.fits[static_cast<std::size_t>(ch.chosen)];
    if (!(f.residual <= 0.5 * det_->threshold())) return;
    take(f, ch, d, DurableAction::Refined);
  }

  /// A target given as joints, predicted again by the new model for the (camera, feature)
  /// pairs seen since the change.
  void predictTarget(const Dataset& d) {
    if (target_q_.size() != model_.dof()) return;
    std::set<std::pair<int, int>> pairs;
    for (const Sample& s : d.samples)
      for (const Observation& o : s.obs) pairs.insert({o.camera, o.feature});
    std::vector<Observation> like;
    for (const auto& [c, j] : pairs) like.push_back({c, j, 0, 0});
    target_ = predictedInImage(model_, target_q_, like);
    retargeted_ = true;
  }

  /// What to do with a background fit's result.
  enum class After {
    Decide,   ///< the excitation's fits: refit, more frames, escalate or fail (decided)
    Recheck,  ///< the module fitted again after a detection soon after a change (rechecked)
    Refine,   ///< a refinement during the task (refined)
  };
  struct Pending {
    std::shared_ptr<const FitJob> job;
    std::shared_ptr<Choice> choice;  ///< written by the fit
    std::future<void> done;
    After after = After::Refine;
    std::vector<int> changed;  ///< Recheck: the cameras that fired
  };

  /// Starts the fits of j in the background (one at a time). The fit shares nothing with the
  /// controller but the copies it holds.
  void launch(FitJob j, After after, std::vector<int> changed = {}) {
    if (pending_) throw std::logic_error("durable controller: a background fit is already running");
    Pending p;
    p.job = std::make_shared<const FitJob>(std::move(j));
    p.choice = std::make_shared<Choice>();
    p.after = after;
    p.changed = std::move(changed);
    std::function<void()> fit = [job = p.job, out = p.choice, opts = opts_] { *out = fitCandidates(*job, *opts); };
    p.done = o_.launch_fit ? o_.launch_fit(std::move(fit)) : std::async(std::launch::async, std::move(fit));
    if (!p.done.valid()) throw std::logic_error("durable controller: launch_fit returned no future");
    pending_ = std::move(p);
  }
  /// The fits of j now (inline: their choice), or started in the background (nullopt): a
  /// decision's or a recheck's hold the robot still until fitDone(); the task goes on during a
  /// refinement's.
  std::optional<Choice> fitInlineOr(After after, const FitJob& j, const std::vector<int>& changed = {}) {
    if (!o_.background_fits) return fitCandidates(j, o_);
    launch(j, after, changed);
    if (after != After::Refine) state_ = State::Fit;
    return std::nullopt;
  }
  bool ready() const {
    return pending_ && pending_->done.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
  }
  /// The running fit's world is gone (a change meanwhile, the marker lost): it runs on, unseen,
  /// and its result is never taken; the next fit need not wait for it.
  void drop() {
    if (!pending_) return;
    dropped_.push_back(std::move(pending_->done));
    pending_.reset();
    if (state_ == State::Fit) state_ = State::Servo;
  }
  void forgetDropped() {
    dropped_.erase(std::remove_if(dropped_.begin(), dropped_.end(),
                                  [](const std::future<void>& f) {
                                    return f.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
                                  }),
                   dropped_.end());
  }
  /// The finished fit, no longer pending (rethrows what the fit threw).
  Pending collect() {
    Pending p = std::move(*pending_);
    pending_.reset();
    p.done.get();
    return p;
  }
  /// A decision's or a recheck's fits are done (State::Fit): carry on as the frame that
  /// started them would have.
  std::string fitDone(const ControlInput& in, Eigen::VectorXd& qdot) {
    const Pending p = collect();
    switch (p.after) {
      case After::Decide:
        state_ = State::Excite;
        return decided(in, qdot, p.job->d, *p.choice);
      case After::Recheck:
        state_ = State::Servo;
        if (rechecked(p.job->d, *p.choice, p.changed)) return "";
        return newChange(p.changed);
      case After::Refine:
        refined(p.job->d, *p.choice);
        break;
    }
    state_ = State::Servo;
    return "";
  }

  Model model_;
  ServoFactory make_inner_;
  DurableOptions o_;
  std::shared_ptr<const DurableOptions> opts_;  ///< o_, for the background fits
  std::mt19937_64 rng_;
  std::unique_ptr<Controller> inner_;
  bool inner_fresh_ = true;
  std::unique_ptr<ChangeDetector> det_;
  State state_ = State::Servo;
  Ring<Frame> frames_;  ///< the last max_frames_kept frames
  long frame_ = -1;
  int trial_ = -1;
  std::vector<CameraInfo> cameras_;
  int features_ = 0;
  // the change being handled
  long change_frame_ = 0;
  std::vector<DurableModule> candidates_;
  std::vector<int> cams_;
  int need_ = 1, attempts_ = 0, probe_frames_ = 0, lost_ = 0;
  Eigen::VectorXd hold_q_;
  std::size_t hold_seen_ = 4;
  std::vector<Eigen::VectorXd> waypoints_;
  Eigen::VectorXd stall_q_;  ///< where the arm was when it last moved during the excitation
  int stalled_ = 0;          ///< excitation frames since then
  // the last refit
  Model base_;               ///< the model before the change being handled
  double model_ratio_ = 1;   ///< the forecast of the model servoed with (learned, then each refit's)
  double base_ratio_ = 1;    ///< base_'s
  bool changed_ = false;     ///< a change has been handled (base_ is set)
  int fitted_frames_ = 0;    ///< frames the last fit used
  DurableModule module_ = DurableModule::CameraPose;
  std::vector<int> module_cameras_;
  long verify_until_ = -1;
  std::vector<int> failed_cams_;  ///< the cameras of the last change nothing explained
  bool has_failed_ = false;
  // the target
  Eigen::VectorXd target_q_;
  std::vector<Observation> target_;
  bool retargeted_ = false;
  DurableLog log_;
  /// The fit running in the background (background_fits). Last, so that a controller destroyed
  /// meanwhile waits for it (a std::async future's end) before anything else goes.
  std::optional<Pending> pending_;
  std::vector<std::future<void>> dropped_;  ///< fits dropped, still running
};

}  // namespace

std::unique_ptr<DurableController> makeDurableController(const Model& learned, ServoFactory inner,
                                                         const DurableOptions& o) {
  return std::make_unique<Durable>(learned, std::move(inner), o);
}

}  // namespace dvs
