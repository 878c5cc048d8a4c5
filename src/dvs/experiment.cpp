#include "dvs/experiment.hpp"

#include <sstream>
#include <stdexcept>

#include "dvs/scenario.hpp"
#include "dvs/yaml_util.hpp"

namespace dvs {

using yaml::Ctx;

const char* toString(CalibrationKind k) { return k == CalibrationKind::Exact ? "exact" : "errors"; }
const char* toString(TargetSpace t) { return t == TargetSpace::Pixels ? "pixels" : "joints"; }
const char* toString(EventTime t) {
  switch (t) {
    case EventTime::AfterCalibration: return "after_calibration";
    case EventTime::BeforeServo: return "before_servo";
    case EventTime::AtTrial: return "at_trial";
  }
  return "?";
}
const char* toString(EventKind k) {
  switch (k) {
    case EventKind::BumpCamera: return "bump_camera";
    case EventKind::AddCamera: return "add_camera";
    case EventKind::RefocusCamera: return "refocus_camera";
    case EventKind::SwapMarker: return "swap_marker";
    case EventKind::ChangeKinematics: return "change_kinematics";
  }
  return "?";
}

std::string CalibrationSpec::describe() const {
  std::ostringstream os;
  os << toString(kind);
  if (kind == CalibrationKind::Errors)
    os << " (focal " << focal_pct << "%, principal point " << principal_px << " px, camera pose " << extrinsic_mm
       << " mm / " << extrinsic_deg << " deg)";
  os << ", kinematics " << toString(kinematics) << ", marker " << toString(marker);
  return os.str();
}

namespace {

/// The enum value whose name is the string at n[key] (or `def` when absent); a FormatError
/// listing the choices otherwise.
template <typename E>
E optEnum(const Ctx& c, const YAML::Node& n, const char* key, E def, std::initializer_list<E> choices) {
  if (!n[key].IsDefined()) return def;
  const std::string v = yaml::asString(c.key(key), n[key]);
  std::string names;
  for (E e : choices) {
    if (v == toString(e)) return e;
    names += (names.empty() ? "" : " or ") + std::string(toString(e));
  }
  yaml::fail(c.key(key), n[key], "'" + c.key(key).path + "' must be " + names + ", got '" + v + "'");
}

}  // namespace

LearnSpec parseLearnSpec(const YAML::Node& n, const std::string& file) {
  LearnSpec s;
  if (!n.IsDefined() || n.IsNull()) return s;
  const Ctx c{file, "learn"};
  yaml::requireMap(c, n, {"method", "max_iterations", "huber_px", "outlier_px", "test_samples", "focal_hint", "lens"});
  if (n["lens"].IsDefined()) {
    const std::string l = yaml::asString(c.key("lens"), n["lens"]);
    if (!parseLens(l, &s.options.lens))
      yaml::fail(c.key("lens"), n["lens"], "'learn.lens' must be auto, on or off, got '" + l + "'");
  }
  if (n["method"].IsDefined()) {
    const std::string m = yaml::asString(c.key("method"), n["method"]);
    if (!parseLearnMethod(m, &s.options.method))
      yaml::fail(c.key("method"), n["method"], "'learn.method' must be dvs, nofull or onlyfull, got '" + m + "'");
  }
  s.options.max_iterations = yaml::optInt(c, n, "max_iterations", s.options.max_iterations, 1, 100000);
  s.options.huber_px = yaml::optDouble(c, n, "huber_px", s.options.huber_px);
  s.options.outlier_px = yaml::optDouble(c, n, "outlier_px", s.options.outlier_px);
  if (n["focal_hint"].IsDefined()) s.options.focal_hint = yaml::asDouble(c.key("focal_hint"), n["focal_hint"]);
  s.test_samples = yaml::optInt(c, n, "test_samples", s.test_samples, 0, kMaxRunSamples);
  if (const std::string e = s.options.validate(); !e.empty()) yaml::fail(c, n, "learn: " + e);
  if (s.test_samples < 0) yaml::fail(c.key("test_samples"), n["test_samples"], "'learn.test_samples' must be >= 0");
  return s;
}

namespace {

CalibrationSpec parseCalibration(const Ctx& c, const YAML::Node& n) {
  CalibrationSpec s;
  yaml::requireMap(c, n, {"kind", "focal_pct", "principal_px", "extrinsic_mm", "extrinsic_deg", "kinematics", "marker"});
  s.kind = optEnum(c, n, "kind", s.kind, {CalibrationKind::Exact, CalibrationKind::Errors});
  const ModelSource def = s.kind == CalibrationKind::Exact ? ModelSource::True : ModelSource::Nominal;
  s.kinematics = optEnum(c, n, "kinematics", def, {ModelSource::Nominal, ModelSource::True});
  s.marker = optEnum(c, n, "marker", def, {ModelSource::Nominal, ModelSource::True});
  s.focal_pct = yaml::optDouble(c, n, "focal_pct", 0);
  s.principal_px = yaml::optDouble(c, n, "principal_px", 0);
  s.extrinsic_mm = yaml::optDouble(c, n, "extrinsic_mm", 0);
  s.extrinsic_deg = yaml::optDouble(c, n, "extrinsic_deg", 0);
  auto bounded = [&](const char* k, double v, double hi, const std::string& why) {
    if (!(v >= 0 && v < hi))
      yaml::fail(c.key(k), n[k], "'" + c.key(k).path + "' must be in [0, " + std::to_string(static_cast<int>(hi)) + ")" + why);
  };
  bounded("focal_pct", s.focal_pct, 50, " (at 100% the focal length would be zero)");
  bounded("principal_px", s.principal_px, 1000, "");
  bounded("extrinsic_mm", s.extrinsic_mm, 1000, "");
  bounded("extrinsic_deg", s.extrinsic_deg, 90, "");
  if (s.kind == CalibrationKind::Exact && (s.focal_pct || s.principal_px || s.extrinsic_mm || s.extrinsic_deg))
    yaml::fail(c, n, "'" + c.path + "': kind exact takes no errors (use kind: errors)");
  return s;
}

}  // namespace

ServoSpec parseServoSpec(const YAML::Node& n, const std::string& file, const ServoSpec& defaults,
                         const std::string& ctx_path, const ControllerRegistry* controllers) {
  ServoSpec s = defaults;
  // a controller of the default list (the file names none) that this dvs was built without,
  // refused before anything runs as the file's own are below (no learned-jacobian without ViSP)
  const auto checkDefaultControllers = [&] {
    if (!controllers) return;
    for (const std::string& name : s.controllers)
      if (const ControllerInfo* info = controllers->find(name); info && !info->make)
        throw FormatError(file + ": controller '" + name + "' of the default servo.controllers (the file names none) " +
                          info->unavailable + ": give servo.controllers");
  };
  if (!n.IsDefined() || n.IsNull()) {
    checkDefaultControllers();
    return s;
  }
  const Ctx c{file, ctx_path};
  yaml::requireMap(c, n, {"trials", "controllers", "tolerance_px", "settle_steps", "max_steps", "dt", "gain",
                          "min_features", "velocity_scale", "stall_steps", "targets", "calibration"});
  s.trials = yaml::optInt(c, n, "trials", s.trials, 1, kMaxTrials);
  if (s.trials < 1) yaml::fail(c.key("trials"), n["trials"], "'" + c.key("trials").path + "' must be >= 1");
  if (const YAML::Node cs = n["controllers"]; cs.IsDefined()) {
    if (!cs.IsSequence() || cs.size() == 0) yaml::fail(c.key("controllers"), cs, "'servo.controllers' must be a non-empty list");
    s.controllers.clear();
    for (std::size_t i = 0; i < cs.size(); ++i) {
      const std::string name = yaml::asString(c.key("controllers").index(i), cs[i]);
      if (controllers) {
        const ControllerInfo* info = controllers->find(name);
        std::string known;
        for (const std::string& k : controllers->names()) known += (known.empty() ? "" : ", ") + k;
        if (!info) yaml::fail(c.key("controllers").index(i), cs[i], "unknown controller '" + name + "' (known: " + known + ")");
        if (!info->make) yaml::fail(c.key("controllers").index(i), cs[i], "controller '" + name + "' " + info->unavailable);
      }
      s.controllers.push_back(name);
    }
  } else {
    checkDefaultControllers();
  }
  ServoOptions& o = s.options;
  o.tolerance_px = yaml::optDouble(c, n, "tolerance_px", o.tolerance_px);
  o.settle_steps = yaml::optInt(c, n, "settle_steps", o.settle_steps, 1, kMaxServoSteps);
  o.max_steps = yaml::optInt(c, n, "max_steps", o.max_steps, 1, kMaxServoSteps);
  o.dt = yaml::optDouble(c, n, "dt", o.dt);
  o.min_features = yaml::optInt(c, n, "min_features", o.min_features, 1, kMaxFeatures);
  o.stall_steps = yaml::optInt(c, n, "stall_steps", o.stall_steps, 0, kMaxServoSteps);
  o.velocity_scale = yaml::optDouble(c, n, "velocity_scale", o.velocity_scale);
  s.gain = yaml::optDouble(c, n, "gain", s.gain);
  if (const std::string e = o.validate(); !e.empty()) yaml::fail(c, n, "servo: " + e);
  if (!(s.gain > 0)) yaml::fail(c.key("gain"), n["gain"], "'servo.gain' must be > 0");
  if (const YAML::Node t = n["targets"]; t.IsDefined()) {
    const Ctx ct = c.key("targets");
    yaml::requireMap(ct, t, {"sigma_rad", "min_visible", "given_as"});
    s.targets.given_as = optEnum(ct, t, "given_as", s.targets.given_as, {TargetSpace::Pixels, TargetSpace::Joints});
    s.targets.sigma_rad = yaml::optDouble(ct, t, "sigma_rad", s.targets.sigma_rad);
    s.targets.min_visible = yaml::optInt(ct, t, "min_visible", s.targets.min_visible, 1, kMaxFeatures);
    if (!(s.targets.sigma_rad > 0)) yaml::fail(ct.key("sigma_rad"), t["sigma_rad"], "'servo.targets.sigma_rad' must be > 0");
  }
  if (const YAML::Node k = n["calibration"]; k.IsDefined()) s.calibration = parseCalibration(c.key("calibration"), k);
  const long long steps = static_cast<long long>(s.trials) * o.max_steps * static_cast<long long>(s.controllers.size());
  if (steps > kMaxServoRecordSteps)
    yaml::fail(c, n, "'" + c.path + "': trials x max_steps x controllers = " + std::to_string(steps) +
                         " recorded steps, at most " + std::to_string(kMaxServoRecordSteps));
  return s;
}

void checkServoFitsWorld(const ServoSpec& s, int features, const std::string& file, const std::string& ctx_path) {
  const std::pair<const char*, int> wants[] = {{"targets.min_visible", s.targets.min_visible},
                                               {"min_features", s.options.min_features}};
  for (const auto& [key, n] : wants)
    if (n > features)
      throw FormatError(file + ": '" + ctx_path + "." + key + "' is " + std::to_string(n) + ", more than the " +
                        std::to_string(features) + " features of the marker: no trial could ever start");
}

std::string atTrialText(int trial, int step) {
  return step > 0 ? "trial " + std::to_string(trial) + ", after step " + std::to_string(step)
                  : "before trial " + std::to_string(trial);
}

std::string EventSpec::describe() const {
  return describeChange() + " (" + (at == EventTime::AtTrial ? atTrialText(trial, step) : toString(at)) + ")";
}

std::string EventSpec::describeChange() const {
  std::ostringstream os;
  os.precision(3);
  switch (kind) {
    case EventKind::BumpCamera:
      os << "bump camera '" << camera << "' by " << 1000 * translation_m.norm() << " mm, "
         << radToDeg(rotation_rad.norm()) << " deg";
      break;
    case EventKind::AddCamera:
      os << "add camera '" << new_camera.name << "' (" << new_camera.width << "x" << new_camera.height << ", fovy "
         << new_camera.fovy << " deg)";
      break;
    case EventKind::RefocusCamera:
      os << "refocus camera '" << camera << "': focal x" << focal_scale << ", principal point +("
         << principal_shift_px.x() << ", " << principal_shift_px.y() << ") px";
      break;
    case EventKind::SwapMarker: {
      os << "swap the marker for tags [";
      for (std::size_t i = 0; i < new_marker.ids.size(); ++i) os << (i ? ", " : "") << new_marker.ids[i];
      os << "] of " << 1000 * new_marker.tag_size << " mm";
      break;
    }
    case EventKind::ChangeKinematics:
      os << "change the kinematics (" << link_deltas.size() << " links given";
      if (random_m > 0) os << ", +-" << 1000 * random_m << " mm on every d and a";
      if (tool_m != 0) os << ", a " << 1000 * tool_m << " mm tool adapter";
      os << ")";
      break;
  }
  return os.str();
}

EventSpec resolveEvent(const EventSpec& e, int dof, std::mt19937_64& rng) {
  EventSpec r = e;
  if (e.kind != EventKind::ChangeKinematics) return r;
  r.dh_delta = Eigen::Matrix<double, Eigen::Dynamic, 4>::Zero(dof, 4);
  for (const auto& row : e.link_deltas) {
    const int link = static_cast<int>(row[0]);
    if (link < 0 || link >= dof)
      throw std::invalid_argument("change_kinematics: link " + std::to_string(link) + " of a robot with " +
                                  std::to_string(dof) + " links (0.." + std::to_string(dof - 1) + ")");
    r.dh_delta.row(link) += row.tail<4>().transpose();
  }
  if (e.random_m > 0) {
    std::uniform_real_distribution<double> u(0.5, 1.0);
    std::bernoulli_distribution sign(0.5);
    for (int i = 0; i < dof; ++i)
      for (int col : {1, 2}) r.dh_delta(i, col) += (sign(rng) ? 1 : -1) * e.random_m * u(rng);
  }
  r.dh_delta(dof - 1, 1) += e.tool_m;
  return r;
}

std::vector<EventSpec> parseEvents(const YAML::Node& n, const std::string& file) {
  std::vector<EventSpec> out;
  if (!n.IsDefined() || n.IsNull()) return out;
  const Ctx c{file, "events"};
  if (!n.IsSequence()) yaml::fail(c, n, "'events' must be a list");
  static const EventKind kinds[] = {EventKind::BumpCamera, EventKind::AddCamera, EventKind::RefocusCamera,
                                    EventKind::SwapMarker, EventKind::ChangeKinematics};
  for (std::size_t i = 0; i < n.size(); ++i) {
    const Ctx ci = c.index(i);
    const YAML::Node e = n[i];
    yaml::requireMap(ci, e, {"at", "bump_camera", "add_camera", "refocus_camera", "swap_marker", "change_kinematics"});
    EventSpec ev;
    if (const YAML::Node at = e["at"]; at.IsDefined() && at.IsMap()) {
      yaml::requireMap(ci.key("at"), at, {"trial", "step"});
      ev.at = EventTime::AtTrial;
      ev.trial = yaml::asInt(ci.key("at").key("trial"), yaml::required(ci.key("at"), at, "trial"), 0, kMaxTrials - 1);
      ev.step = yaml::optInt(ci.key("at"), at, "step", 0, 0, kMaxServoSteps);
    } else {
      ev.at = optEnum(ci, e, "at", ev.at, {EventTime::AfterCalibration, EventTime::BeforeServo});
    }
    int found = 0;
    for (EventKind k : kinds)
      if (e[toString(k)].IsDefined()) {
        ev.kind = k;
        ++found;
      }
    if (found != 1)
      yaml::fail(ci, e, "'" + ci.path + "' must have exactly one of bump_camera, add_camera, refocus_camera, "
                        "swap_marker, change_kinematics");
    const char* key = toString(ev.kind);
    const YAML::Node b = e[key];
    const Ctx cb = ci.key(key);
    switch (ev.kind) {
      case EventKind::BumpCamera:
        yaml::requireMap(cb, b, {"camera", "translation_mm", "rotation_deg"});
        ev.camera = yaml::asString(cb.key("camera"), yaml::required(cb, b, "camera"));
        if (b["translation_mm"].IsDefined()) ev.translation_m = 1e-3 * yaml::asVec3(cb.key("translation_mm"), b["translation_mm"]);
        if (b["rotation_deg"].IsDefined()) ev.rotation_rad = kRadPerDeg * yaml::asVec3(cb.key("rotation_deg"), b["rotation_deg"]);
        break;
      case EventKind::AddCamera:
        ev.new_camera = parseCameraSpec(b, file, cb.path);
        break;
      case EventKind::RefocusCamera: {
        yaml::requireMap(cb, b, {"camera", "focal_pct", "principal_px"});
        ev.camera = yaml::asString(cb.key("camera"), yaml::required(cb, b, "camera"));
        const double pct = yaml::optDouble(cb, b, "focal_pct", 0);
        if (!(pct > -50 && pct < 100))
          yaml::fail(cb.key("focal_pct"), b["focal_pct"], "'" + cb.key("focal_pct").path + "' must be in (-50, 100)");
        ev.focal_scale = 1 + pct / 100;
        if (b["principal_px"].IsDefined()) {
          ev.principal_shift_px = yaml::asVector(cb.key("principal_px"), b["principal_px"], 2);
          if (!(ev.principal_shift_px.cwiseAbs().maxCoeff() <= 200))
            yaml::fail(cb.key("principal_px"), b["principal_px"], "'" + cb.key("principal_px").path + "' must be within 200 px");
        }
        break;
      }
      case EventKind::SwapMarker:
        ev.new_marker = parseMarkerSpec(b, file, cb.path);
        break;
      case EventKind::ChangeKinematics: {
        yaml::requireMap(cb, b, {"links", "random_mm", "tool_mm"});
        if (const YAML::Node ls = b["links"]; ls.IsDefined()) {
          if (!ls.IsSequence()) yaml::fail(cb.key("links"), ls, "'" + cb.key("links").path + "' must be a list");
          for (std::size_t k = 0; k < ls.size(); ++k) {
            const Ctx cl = cb.key("links").index(k);
            yaml::requireMap(cl, ls[k], {"link", "theta_deg", "d_mm", "a_mm", "alpha_deg"});
            Eigen::Matrix<double, 5, 1> row;
            row << yaml::asInt(cl.key("link"), yaml::required(cl, ls[k], "link"), 0, kMaxDof - 1),
                degToRad(yaml::optDouble(cl, ls[k], "theta_deg", 0)), 1e-3 * yaml::optDouble(cl, ls[k], "d_mm", 0),
                1e-3 * yaml::optDouble(cl, ls[k], "a_mm", 0), degToRad(yaml::optDouble(cl, ls[k], "alpha_deg", 0));
            if (!(row.tail<4>().cwiseAbs().maxCoeff() <= 1))
              yaml::fail(cl, ls[k], "'" + cl.path + "': a change of more than 1 m or 1 rad is not a link change");
            ev.link_deltas.push_back(row);
          }
        }
        ev.random_m = 1e-3 * yaml::optDouble(cb, b, "random_mm", 0);
        ev.tool_m = 1e-3 * yaml::optDouble(cb, b, "tool_mm", 0);
        if (!(ev.random_m >= 0 && ev.random_m <= 0.1))
          yaml::fail(cb.key("random_mm"), b["random_mm"], "'" + cb.key("random_mm").path + "' must be in [0, 100]");
        if (!(std::abs(ev.tool_m) <= 0.5))
          yaml::fail(cb.key("tool_mm"), b["tool_mm"], "'" + cb.key("tool_mm").path + "' must be within 500 mm");
        if (ev.link_deltas.empty() && ev.random_m == 0 && ev.tool_m == 0)
          yaml::fail(cb, b, "'" + cb.path + "' changes nothing: give links, random_mm or tool_mm");
        break;
      }
    }
    out.push_back(ev);
  }
  return out;
}

std::vector<VariantSpec> parseVariants(const YAML::Node& n, const std::string& file) {
  std::vector<VariantSpec> out;
  if (!n.IsDefined() || n.IsNull()) return out;
  const Ctx c{file, "variants"};
  if (!n.IsSequence() || n.size() == 0) yaml::fail(c, n, "'variants' must be a non-empty list");
  for (std::size_t i = 0; i < n.size(); ++i) {
    const Ctx ci = c.index(i);
    yaml::requireMap(ci, n[i], {"name", "world", "servo"});
    VariantSpec v;
    v.name = yaml::asName(ci.key("name"), yaml::required(ci, n[i], "name"));
    // (assigning a missing key's node would throw: reset only from defined nodes)
    if (const YAML::Node w = n[i]["world"]; w.IsDefined()) v.world.reset(w);
    if (const YAML::Node s = n[i]["servo"]; s.IsDefined()) v.servo.reset(s);
    if (!v.servo.IsNull() && !v.servo.IsMap()) yaml::fail(ci.key("servo"), v.servo, "'" + ci.key("servo").path + "' must be a map");
    if (!v.world.IsNull() && !v.world.IsMap()) yaml::fail(ci.key("world"), v.world, "'" + ci.key("world").path + "' must be a map");
    for (const VariantSpec& o : out)
      if (o.name == v.name) yaml::fail(ci.key("name"), n[i]["name"], "duplicate variant name '" + v.name + "'");
    out.push_back(v);
  }
  return out;
}

YAML::Node overrideKeys(const YAML::Node& base, const YAML::Node& over) {
  // A new map whose values are the original nodes (shared, not cloned), so that error
  // messages keep their line numbers.
  YAML::Node out(YAML::NodeType::Map);
  if (base.IsDefined() && base.IsMap())
    for (const auto& kv : base)
      if (!(over.IsDefined() && over.IsMap() && over[kv.first.Scalar()].IsDefined())) out[kv.first.Scalar()] = kv.second;
  if (over.IsDefined() && over.IsMap())
    for (const auto& kv : over) out[kv.first.Scalar()] = kv.second;
  return out;
}

int cameraIndex(const Model& m, const std::string& ref) {
  for (int c = 0; c < m.numCameras(); ++c)
    if (m.cameras[static_cast<std::size_t>(c)].name == ref) return c;
  try {
    std::size_t used = 0;
    const int k = std::stoi(ref, &used);
    if (used == ref.size() && k >= 0 && k < m.numCameras()) return k;
  } catch (const std::exception&) {
  }
  std::string names;
  for (const Camera& c : m.cameras) names += (names.empty() ? "" : ", ") + c.name;
  throw std::invalid_argument("no camera '" + ref + "' (cameras: " + names + ")");
}

Model calibratedModel(const Model& truth, const Model& nominal, const CalibrationSpec& c, std::mt19937_64& rng) {
  if (truth.dof() != nominal.dof() || truth.numFeatures() != nominal.numFeatures() ||
      truth.numCameras() != nominal.numCameras())
    throw std::invalid_argument("calibratedModel: the true and nominal models differ in shape");
  Model m = truth;
  if (c.kinematics == ModelSource::Nominal) {
    m.dh = nominal.dh;
    m.base = nominal.base;
  }
  if (c.marker == ModelSource::Nominal) m.features = nominal.features;
  if (c.kind == CalibrationKind::Exact) return m;
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_int_distribution<int> sign(0, 1);
  auto unit = [&] {
    Vec3 v(N(rng), N(rng), N(rng));
    return Vec3(v.normalized());
  };
  for (Camera& cam : m.cameras) {
    cam.fx *= 1 + (sign(rng) ? 1 : -1) * c.focal_pct / 100;
    cam.fy *= 1 + (sign(rng) ? 1 : -1) * c.focal_pct / 100;
    const double a = 2 * M_PI * std::uniform_real_distribution<double>(0, 1)(rng);
    cam.cx += c.principal_px * std::cos(a);
    cam.cy += c.principal_px * std::sin(a);
    const Vec3 t = 1e-3 * c.extrinsic_mm * unit(), r = degToRad(c.extrinsic_deg) * unit();
    // The error is a wrong camera pose: expressed in the camera's frame, as a bump.
    Iso3 d = Iso3::Identity();
    d.linear() = rotationFromVector(r);
    d.translation() = t;
    cam.extrinsics = isoToPose(d.inverse() * poseToIso(cam.extrinsics));
  }
  return m;
}

}  // namespace dvs
