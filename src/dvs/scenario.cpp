#include "dvs/scenario.hpp"

#include <cmath>

#include <dlfcn.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <stdexcept>

#include <set>

#include "dvs/urdf.hpp"
#include "dvs/yaml_util.hpp"

namespace dvs {
namespace {

bool isDir(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string dirName(const std::string& p) {
  const auto s = p.find_last_of('/');
  if (s == std::string::npos) return ".";
  if (s == 0) return "/";
  return p.substr(0, s);
}

std::string stem(const std::string& p) {
  std::string b = p.substr(p.find_last_of('/') + 1);
  const auto dot = b.find_last_of('.');
  return dot == std::string::npos ? b : b.substr(0, dot);
}

const std::set<std::string> kFaces{"front", "back", "left", "right", "up", "down"};

}  // namespace

std::string dataDir() {
  if (const char* env = std::getenv("DVS_DATA_DIR"); env && *env) {
    if (!isDir(std::string(env) + "/robots"))
      throw std::runtime_error(std::string("DVS_DATA_DIR=") + env + ": no robots/ folder there");
    return env;
  }
  // the folder of this library (or of the program it is linked into), then the running
  // program's, and their parents: an installed dvs, or a program linked with the installed
  // library, finds PREFIX/share/durablevs/scenarios; a build inside the source tree finds scenarios/
  std::vector<std::string> starts;
  Dl_info info{};
  if (::dladdr(reinterpret_cast<void*>(&dataDir), &info) && info.dli_fname && info.dli_fname[0] == '/')
    starts.push_back(dirName(info.dli_fname));
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) starts.push_back(dirName(std::string(buf, static_cast<std::size_t>(n))));
  for (std::string dir : starts)
    for (int up = 0; up < 5 && dir.size() > 1; ++up) {
      for (const char* rel : {"/share/durablevs/scenarios", "/scenarios"})
        if (isDir(dir + rel + "/robots")) return dir + rel;
      dir = dirName(dir);
    }
  throw std::runtime_error(
      "cannot find the shipped scenarios (robots/ folder): set DVS_DATA_DIR to the scenarios folder "
      "(PREFIX/share/durablevs/scenarios once installed)");
}

std::string scenariosDirFor(const std::string& scenario_path) {
  const std::string d = dirName(scenario_path);
  if (isDir(d + "/robots")) return d;
  return dataDir();
}

CameraSpec parseCameraSpec(const YAML::Node& node, const std::string& file, const std::string& ctx_path) {
  using namespace yaml;
  const Ctx c{file, ctx_path};
  requireMap(c, node, {"name", "position", "look_at", "up", "fovy", "width", "height", "distortion"});
  CameraSpec s;
  s.name = asName(c.key("name"), required(c, node, "name"));
  s.position = asVec3(c.key("position"), required(c, node, "position"));
  s.look_at = asVec3(c.key("look_at"), required(c, node, "look_at"));
  if (node["up"]) s.up = asVec3(c.key("up"), node["up"]);
  s.fovy = optDouble(c, node, "fovy", s.fovy);
  if (!(s.fovy > 1 && s.fovy < 170)) fail(c, node["fovy"], "'" + c.key("fovy").path + "' must be in (1, 170) degrees");
  s.width = optInt(c, node, "width", s.width, 16, 4096);
  s.height = optInt(c, node, "height", s.height, 16, 4096);
  if (s.width < 16 || s.height < 16 || s.width > 4096 || s.height > 4096)
    fail(c, node, "'" + c.path + "': width and height must be in [16, 4096]");
  if (node["distortion"]) {
    s.distortion = asVector(c.key("distortion"), node["distortion"], 4);
    // a lens that folds the image over itself inside its corners cannot be a camera's
    const double r2 = std::pow(0.5 * std::hypot(s.width, s.height) / ((s.height / 2.0) / std::tan(degToRad(s.fovy) / 2)), 2);
    if (!(1 + r2 * (3 * s.distortion[0] + 5 * s.distortion[1] * r2) > 0.2))
      fail(c, node["distortion"], "'" + c.key("distortion").path + "': a lens this strong folds the image inside its corners");
  }
  try {
    (void)cameraPoseFromSpec(s);
  } catch (const std::invalid_argument& e) {
    fail(c, node, "'" + c.path + "': " + e.what());
  }
  return s;
}

MarkerSpec parseMarkerSpec(const YAML::Node& node, const std::string& file, const std::string& ctx_path) {
  using namespace yaml;
  const Ctx c{file, ctx_path};
  requireMap(c, node, {"cube_size", "tag_size", "ids", "faces", "offset"});
  MarkerSpec m;
  m.cube_size = optDouble(c, node, "cube_size", m.cube_size);
  m.tag_size = optDouble(c, node, "tag_size", m.cube_size * 5.0 / 6.0);
  if (!(m.cube_size > 0.005 && m.cube_size < 1.0)) fail(c, node["cube_size"], "'" + c.key("cube_size").path + "' must be in (0.005, 1) m");
  if (!(m.tag_size > 0 && m.tag_size <= m.cube_size))
    fail(c, node["tag_size"] ? node["tag_size"] : node, "'" + c.key("tag_size").path + "' must be in (0, cube_size]");
  m.offset = Vec3(0, 0, m.cube_size / 2);
  if (node["offset"]) m.offset = asVec3(c.key("offset"), node["offset"]);
  if (node["ids"]) {
    const Ctx ic = c.key("ids");
    const YAML::Node ids = node["ids"];
    if (!ids.IsSequence() || ids.size() == 0) fail(ic, ids, "expected a non-empty list of tag ids for '" + ic.path + "'");
    m.ids.clear();
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const int id = asInt(ic.index(i), ids[i], 0, 586);
      if (id < 0 || id >= 587) fail(ic.index(i), ids[i], "'" + ic.index(i).path + "': tag36h11 ids are 0..586");
      for (int o : m.ids)
        if (o == id) fail(ic.index(i), ids[i], "'" + ic.index(i).path + "': tag id " + std::to_string(id) + " is used twice");
      m.ids.push_back(id);
    }
  }
  if (node["faces"]) {
    const Ctx fc = c.key("faces");
    const YAML::Node faces = node["faces"];
    if (!faces.IsSequence()) fail(fc, faces, "expected a list of faces for '" + fc.path + "'");
    m.faces.clear();
    for (std::size_t i = 0; i < faces.size(); ++i) {
      const std::string f = asString(fc.index(i), faces[i]);
      if (!kFaces.count(f))
        fail(fc.index(i), faces[i], "'" + fc.index(i).path + "': unknown face '" + f + "' (front, back, left, right, up, down)");
      for (const auto& o : m.faces)
        if (o == f) fail(fc.index(i), faces[i], "'" + fc.index(i).path + "': face '" + f + "' is used twice");
      m.faces.push_back(f);
    }
  }
  if (m.faces.size() != m.ids.size())
    fail(c, node, "'" + c.path + "': " + std::to_string(m.ids.size()) + " tag ids but " + std::to_string(m.faces.size()) +
                      " faces (one face per tag)");
  return m;
}

/// world.robot: {urdf: FILE, flange: LINK, home_deg: [...], base: [x, y, z, rx_deg, ry_deg, rz_deg]}
/// (FILE relative to the scenario's folder; base as in a robot file: XYZ Euler angles).
RobotDescription parseUrdfRobot(const YAML::Node& rn, const yaml::Ctx& c, const std::string& file) {
  using namespace yaml;
  constexpr double kDeg = kRadPerDeg;
  requireMap(c, rn, {"urdf", "flange", "home_deg", "base"});
  const Ctx uc = c.key("urdf");
  const YAML::Node un = required(c, rn, "urdf");
  std::string path = asString(uc, un);
  if (!path.empty() && path[0] != '/') path = dirName(file) + "/" + path;
  const std::string flange = asString(c.key("flange"), required(c, rn, "flange"));
  std::string context = where(uc, un);  // "FILE:LINE: "
  context = context.substr(0, context.size() - 2) + ": " + uc.path;
  RobotDescription r = robotFromUrdf(path, flange, context);
  if (rn["home_deg"]) {
    const Eigen::VectorXd h = asVector(c.key("home_deg"), rn["home_deg"], r.dof()) * kDeg;
    for (int i = 0; i < r.dof(); ++i)
      if (h[i] < r.lower[i] || h[i] > r.upper[i])
        fail(c.key("home_deg"), rn["home_deg"], "'" + c.key("home_deg").path + "[" + std::to_string(i) +
                                                     "]' is outside the URDF's limits of joint '" + r.urdf.joints[i] + "'");
    r.home = h;
  }
  if (rn["base"]) {
    const Eigen::VectorXd b = asVector(c.key("base"), rn["base"], 6);
    Iso3 mount = Iso3::Identity();
    mount.translation() = b.head<3>();
    mount.linear() = (Eigen::AngleAxisd(b[3] * kDeg, Vec3::UnitX()) * Eigen::AngleAxisd(b[4] * kDeg, Vec3::UnitY()) *
                      Eigen::AngleAxisd(b[5] * kDeg, Vec3::UnitZ()))
                         .toRotationMatrix();
    r.base = isoToPose(mount * poseToIso(r.base));
  }
  return r;
}

WorldSpec parseWorldSpec(const YAML::Node& node, const std::string& file, const std::string& scenarios_dir,
                         const std::string& ctx_path) {
  using namespace yaml;
  const Ctx c{file, ctx_path};
  requireMap(c, node, {"robot", "marker", "cameras"});
  WorldSpec w;
  const YAML::Node rn = required(c, node, "robot");
  if (rn.IsMap()) {
    w.robot = parseUrdfRobot(rn, c.key("robot"), file);
  } else {
  const std::string ref = asString(c.key("robot"), rn);
  const std::string rpath = resolveRobotPath(ref, scenarios_dir);
  if (rpath.empty()) {
    std::string tried;
    for (const std::string& p : robotPathCandidates(ref, scenarios_dir)) tried += (tried.empty() ? "" : " or ") + p;
    fail(c.key("robot"), rn, "unknown robot '" + ref + "' for '" + c.key("robot").path + "' (looked for " + tried +
                                 "; give a name from " + scenarios_dir + "/robots/ or a path to a .yaml file)");
  }
  w.robot = loadRobot(rpath);
  }
  if (node["marker"]) w.marker = parseMarkerSpec(node["marker"], file, c.key("marker").path);
  const Ctx cc = c.key("cameras");
  const YAML::Node cams = required(c, node, "cameras");
  if (!cams.IsSequence() || cams.size() == 0 || cams.size() > 4)
    fail(cc, cams, "expected a list of 1 to 4 cameras for '" + cc.path + "'");
  for (std::size_t i = 0; i < cams.size(); ++i) {
    w.cameras.push_back(parseCameraSpec(cams[i], file, cc.index(i).path));
    for (std::size_t k = 0; k + 1 < w.cameras.size(); ++k)
      if (w.cameras[k].name == w.cameras.back().name)
        fail(cc.index(i), cams[i], "'" + cc.index(i).path + "': camera name '" + w.cameras.back().name + "' is used twice");
  }
  return w;
}

Scenario loadScenario(const std::string& path) {
  using namespace yaml;
  const YAML::Node root = loadFile(path);
  const Ctx top{path, ""};
  requireFileKind(top, root, "scenario");
  requireMap(top, root, {"name", "description", "seed", "world", "collect", "learn", "servo", "events", "variants"},
             "; or 'paper', for the paper's evaluation");
  Scenario s;
  s.path = path;
  s.name = optString(top, root, "name", stem(path));
  s.description = optString(top, root, "description", "");
  const YAML::Node seed = required(top, root, "seed");
  const long long sv = as<long long>(top.key("seed"), seed, "an integer");
  if (sv < 0 || sv > 0xffffffffLL) fail(top.key("seed"), seed, "'seed' must be in [0, 2^32)");
  s.seed = static_cast<unsigned>(sv);
  s.world = parseWorldSpec(required(top, root, "world"), path, scenariosDirFor(path), "world");
  if (root["collect"]) {
    const Ctx cc = top.key("collect");
    const YAML::Node cn = root["collect"];
    requireMap(cc, cn, {"samples", "babble_rad", "up_to"});
    s.collect.samples = optInt(cc, cn, "samples", s.collect.samples, 1, kMaxRunSamples);
    if (s.collect.samples < 1) fail(cc, cn["samples"], "'collect.samples' must be at least 1");
    s.collect.babble_rad = optDouble(cc, cn, "babble_rad", s.collect.babble_rad);
    if (!(s.collect.babble_rad >= 0 && s.collect.babble_rad < 3.2))
      fail(cc, cn["babble_rad"], "'collect.babble_rad' must be in [0, 3.2) radians");
    s.collect.up_to = optInt(cc, cn, "up_to", 0, 1, kMaxRunSamples);
    if (cn["up_to"] && s.collect.up_to < s.collect.samples)
      fail(cc, cn["up_to"], "'collect.up_to' must be at least 'collect.samples' (" + std::to_string(s.collect.samples) +
                                "): it is the most samples collected in all");
  }
  // absent sections stay undefined (IsDefined() false); assigning a missing key would throw
  for (auto [key, dst] : {std::pair<const char*, YAML::Node*>{"learn", &s.learn}, {"servo", &s.servo},
                          {"events", &s.events}, {"variants", &s.variants}}) {
    const YAML::Node v = root[key];
    if (v.IsDefined()) dst->reset(v);
  }
  return s;
}

Iso3 cameraPoseFromSpec(const CameraSpec& c) {
  const Vec3 z = c.look_at - c.position;
  if (z.norm() < 1e-9) throw std::invalid_argument("look_at equals position");
  const Vec3 zc = z.normalized();
  Vec3 yc = -(c.up - c.up.dot(zc) * zc);  // image down = -up, made orthogonal to the view
  if (yc.norm() < 1e-6) throw std::invalid_argument("'up' is parallel to the viewing direction");
  yc.normalize();
  const Vec3 xc = yc.cross(zc);
  Iso3 wTc = Iso3::Identity();
  wTc.linear().col(0) = xc;
  wTc.linear().col(1) = yc;
  wTc.linear().col(2) = zc;
  wTc.translation() = c.position;
  return wTc;
}

void intrinsicsFromSpec(const CameraSpec& c, double& fx, double& fy, double& cx, double& cy) {
  fy = (c.height / 2.0) / std::tan(degToRad(c.fovy) / 2);
  fx = fy;
  cx = c.width / 2.0 - 0.5;
  cy = c.height / 2.0 - 0.5;
}

void markerFaceAxes(const std::string& face, Vec3& n, Vec3& right, Vec3& up) {
  if (face == "front") {
    n = Vec3::UnitX();
    up = Vec3::UnitZ();
  } else if (face == "back") {
    n = -Vec3::UnitX();
    up = Vec3::UnitZ();
  } else if (face == "left") {
    n = Vec3::UnitY();
    up = Vec3::UnitZ();
  } else if (face == "right") {
    n = -Vec3::UnitY();
    up = Vec3::UnitZ();
  } else if (face == "up") {
    n = Vec3::UnitZ();
    up = Vec3::UnitX();
  } else if (face == "down") {
    n = -Vec3::UnitZ();
    up = Vec3::UnitX();
  } else {
    throw std::invalid_argument("unknown marker face '" + face + "'");
  }
  right = up.cross(n);  // seen from outside (looking along -n): right x up = n
}

std::vector<Square> markerSquares(const MarkerSpec& marker) {
  return tagCornerSquares(marker.numFeatures());
}

Eigen::Matrix3Xd markerCorners(const MarkerSpec& marker) {
  Eigen::Matrix3Xd F(3, marker.numFeatures());
  const double h = marker.tag_size / 2;
  for (int k = 0; k < marker.numTags(); ++k) {
    Vec3 n, right, up;
    markerFaceAxes(marker.faces[k], n, right, up);
    const Vec3 c = marker.offset + n * (marker.cube_size / 2);
    F.col(4 * k + 0) = c - h * right - h * up;  // bottom-left
    F.col(4 * k + 1) = c + h * right - h * up;  // bottom-right
    F.col(4 * k + 2) = c + h * right + h * up;  // top-right
    F.col(4 * k + 3) = c - h * right + h * up;  // top-left
  }
  return F;
}

}  // namespace dvs

namespace dvs {

const char* toString(ModelSource s) { return s == ModelSource::Nominal ? "nominal" : "true"; }

Model modelFromWorldSpec(const WorldSpec& w, ModelSource kinematics) {
  Model m;
  m.base = w.robot.base;
  m.dh = kinematics == ModelSource::True ? w.robot.dhTrue() : w.robot.dh_nominal;
  m.features = markerCorners(w.marker);
  for (const CameraSpec& c : w.cameras) m.cameras.push_back(cameraFromSpec(c));
  return m;
}

Camera cameraFromSpec(const CameraSpec& c) {
  Camera cam;
  cam.name = c.name;
  cam.width = c.width;
  cam.height = c.height;
  intrinsicsFromSpec(c, cam.fx, cam.fy, cam.cx, cam.cy);
  cam.extrinsics = isoToPose(cameraPoseFromSpec(c).inverse());
  cam.distortion = c.distortion;
  return cam;
}

}  // namespace dvs
