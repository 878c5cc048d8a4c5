#include "dvs_mujoco/mujoco_world.hpp"

#include <GL/osmesa.h>
#include <opencv2/imgproc.hpp>
#include <mujoco/mujoco.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "dvs_apriltag/apriltag_detector.hpp"
#include "tag_texture.hpp"

namespace dvs::sim {
namespace {

constexpr int kTextureSize = 256;  // texels per cube face

// MuJoCo reports fatal errors through mju_user_error; turn them into exceptions instead of
// letting the library call exit().
void throwingError(const char* msg) { throw std::runtime_error(std::string("MuJoCo: ") + msg); }
void quietWarning(const char*) {}

// MuJoCo's camera frame is ViSP's turned 180 degrees about x.
Mat3 mujocoCameraRotation(const Iso3& wTc) {
  Mat3 R = wTc.rotation();
  R.col(1) = -R.col(1);
  R.col(2) = -R.col(2);
  return R;
}

std::string num(double x) {
  std::ostringstream s;
  s << std::setprecision(17) << x;
  return s.str();
}
// A name as an XML attribute value: the scenario readers allow only [A-Za-z0-9_.-], but a
// WorldSpec can be built by any caller, so markup characters are escaped here too.
std::string xmlAttr(const std::string& s) {
  std::string o;
  for (const char ch : s) {
    switch (ch) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += ch;
    }
  }
  return o;
}
// The image translated by (dx, dy) pixels: out(x, y) = in(x - dx, y - dy), bilinear in
// double (exact for any subpixel shift), black where that falls outside `in`.
void translateImage(const Image& in, double dx, double dy, Image& out) {
  out.width = in.width;
  out.height = in.height;
  out.rgb.assign(in.rgb.size(), 0);
  const double fx0 = std::floor(-dx), fy0 = std::floor(-dy);
  const int ix = static_cast<int>(fx0), iy = static_cast<int>(fy0);
  const double ax = -dx - fx0, ay = -dy - fy0;  // weights of the second sample, in [0, 1)
  const int W = in.width, H = in.height;
  auto at = [&](int x, int y, int ch) -> double {
    return x < 0 || y < 0 || x >= W || y >= H ? 0.0 : in.rgb[(static_cast<std::size_t>(y) * W + x) * 3 + ch];
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int sx = x + ix, sy = y + iy;
      if (sx + 1 < 0 || sy + 1 < 0 || sx >= W || sy >= H) continue;
      for (int ch = 0; ch < 3; ++ch) {
        const double top = (1 - ax) * at(sx, sy, ch) + ax * at(sx + 1, sy, ch);
        const double bottom = (1 - ax) * at(sx, sy + 1, ch) + ax * at(sx + 1, sy + 1, ch);
        const double v = (1 - ay) * top + ay * bottom;
        out.rgb[(static_cast<std::size_t>(y) * W + x) * 3 + ch] = static_cast<unsigned char>(std::lround(v));
      }
    }
}

std::string vec(const Vec3& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }
std::string quat(const Mat3& R) {
  const Eigen::Quaterniond q(R);
  return num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " + num(q.z());
}

}  // namespace

struct MujocoWorld::Impl {
  WorldSpec spec;
  MujocoWorldOptions options;
  std::unique_ptr<Detector> detector;
  apriltag::AprilTagDetector* own_detector = nullptr;  // set when `detector` is ours
  std::vector<Iso3> wTc;                                // per camera, ViSP convention
  // per camera: the true intrinsics [fx, fy, cx, cy] (from fovy, then refocusCamera exactly)
  // and the translation of the rendered image that puts the principal point at (cx, cy)
  std::vector<Eigen::Vector4d> K;
  std::vector<Vec2> shift;
  // per camera with a lens: where each pixel of the distorted image comes from in the pinhole
  // render (cv::remap's maps; empty until needed, cleared when the intrinsics change)
  std::vector<cv::Mat> lens_x, lens_y;
  Image lensed;
  Eigen::Matrix3Xd retired = Eigen::Matrix3Xd(3, 0);  // features of swapped-out markers, flange frame
  std::string xml;

  mjModel* m = nullptr;
  mjData* d = nullptr;
  mjvScene scn;
  mjvOption opt;
  mjrContext con;
  bool scene_made = false, context_made = false;
  OSMesaContext gl = nullptr;
  std::vector<unsigned char> glbuf;
  int buf_w = 0, buf_h = 0;

  Eigen::VectorXd q;
  std::vector<Image> images, rendered;
  std::vector<bool> image_fresh;
  std::vector<unsigned char> flip;

  ~Impl() { release(); }

  // Several worlds may live in one process, each with its own GL context: make ours current
  // before any GL work.
  void makeCurrent() {
    if (gl && OSMesaGetCurrentContext() != gl && !OSMesaMakeCurrent(gl, glbuf.data(), GL_UNSIGNED_BYTE, buf_w, buf_h))
      throw std::runtime_error("OSMesa: cannot make the off-screen GL context current");
  }

  void release() {
    if (context_made) {
      makeCurrent();
      mjr_freeContext(&con);
    }
    if (scene_made) mjv_freeScene(&scn);
    context_made = scene_made = false;
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
    d = nullptr;
    m = nullptr;
  }

  std::string generateXml() const;
  void build();
  void ensureGl(int w, int h);
  void forward();
  void render(int cam);
  void distort(int cam);
  void markStale() { std::fill(image_fresh.begin(), image_fresh.end(), false); }
  void pushCamera(const CameraSpec& c) {
    wTc.push_back(cameraPoseFromSpec(c));
    Eigen::Vector4d k;
    intrinsicsFromSpec(c, k[0], k[1], k[2], k[3]);
    K.push_back(k);
    shift.push_back(Vec2::Zero());
    lens_x.emplace_back();
    lens_y.emplace_back();
  }
  void syncCameraSpec(int i) {
    spec.cameras[i].position = wTc[i].translation();
    spec.cameras[i].look_at = wTc[i].translation() + wTc[i].rotation().col(2);
    spec.cameras[i].up = -wTc[i].rotation().col(1);
  }
};

std::string MujocoWorld::Impl::generateXml() const {
  const RobotDescription& r = spec.robot;
  const DhTable dh = r.dhTrue();
  const int n = r.dof();
  int offw = 640, offh = 480;
  for (const auto& c : spec.cameras) {
    offw = std::max(offw, c.width);
    offh = std::max(offh, c.height);
  }
  std::ostringstream x;
  x << "<mujoco model=\"" << xmlAttr(r.name) << "\">\n"
    << "  <compiler angle=\"radian\"/>\n"
    << "  <option gravity=\"0 0 0\"/>\n"
    << "  <visual><global offwidth=\"" << offw << "\" offheight=\"" << offh << "\"/>"
    << "<quality shadowsize=\"0\" offsamples=\"" << options.multisamples << "\"/>"
    << "<headlight ambient=\"0.35 0.35 0.35\" diffuse=\"0.4 0.4 0.4\" specular=\"0 0 0\"/></visual>\n"
    << "  <asset>\n"
    << "    <texture name=\"marker\" type=\"cube\" builtin=\"flat\" width=\"" << kTextureSize << "\" height=\""
    << kTextureSize << "\" rgb1=\"1 1 1\" rgb2=\"1 1 1\"/>\n"
    << "    <material name=\"marker\" texture=\"marker\" emission=\"0.6\" specular=\"0\" shininess=\"0\" rgba=\"1 1 1 1\"/>\n"
    << "    <material name=\"link\" rgba=\"0.55 0.6 0.68 1\" specular=\"0.2\"/>\n"
    << "    <material name=\"joint\" rgba=\"0.25 0.3 0.4 1\" specular=\"0.2\"/>\n"
    << "    <material name=\"floor\" rgba=\"0.45 0.45 0.42 1\" specular=\"0\"/>\n"
    << "  </asset>\n"
    << "  <default><geom contype=\"1\" conaffinity=\"1\" margin=\"0\"/></default>\n"
    << "  <worldbody>\n"
    << "    <light directional=\"true\" pos=\"0 0 3\" dir=\"0 0.3 -1\" diffuse=\"0.5 0.5 0.5\" castshadow=\"false\"/>\n"
    << "    <geom name=\"floor\" type=\"plane\" size=\"4 4 1\" material=\"floor\"/>\n";
  const Iso3 wTb = poseToIso(r.base);
  if (wTb.translation().z() > 0.05) {
    const double h = wTb.translation().z();
    x << "    <geom name=\"pedestal\" type=\"cylinder\" size=\"" << num(r.link_radius[0] * 1.6)
      << " " << num(h / 2) << "\" pos=\"" << num(wTb.translation().x()) << " " << num(wTb.translation().y()) << " "
      << num(h / 2) << "\" material=\"joint\"/>\n";
  }
  for (std::size_t i = 0; i < spec.cameras.size(); ++i) {
    const auto& c = spec.cameras[i];
    x << "    <camera name=\"" << xmlAttr(c.name) << "\" pos=\"" << vec(wTc[i].translation()) << "\" quat=\""
      << quat(mujocoCameraRotation(wTc[i])) << "\" fovy=\"" << num(c.fovy) << "\"/>\n";
  }
  // body i (1..n): DH frame i-1 turned by q_i about its z; placed by the constant part of
  // link i-1 (the base pose for i = 1). The flange body is DH frame n.
  std::string indent = "    ";
  for (int i = 0; i <= n; ++i) {
    const Iso3 P = i == 0 ? wTb : dhTransform(dh(i - 1, 0), dh(i - 1, 1), dh(i - 1, 2), dh(i - 1, 3));
    const std::string name = i < n ? "link" + std::to_string(i + 1) : "flange";
    x << indent << "<body name=\"" << name << "\" pos=\"" << vec(P.translation()) << "\" quat=\"" << quat(P.rotation())
      << "\">\n";
    indent += "  ";
    if (i < n) {
      x << indent << "<joint name=\"q" << i + 1 << "\" type=\"hinge\" axis=\"0 0 1\" limited=\"true\" range=\""
        << num(r.lower[i]) << " " << num(r.upper[i]) << "\"/>\n";
      const double th = dh(i, 0), dd = dh(i, 1), a = dh(i, 2), rad = r.link_radius[i];
      const Vec3 p1(0, 0, dd), p2(a * std::cos(th), a * std::sin(th), dd);
      x << indent << "<geom type=\"cylinder\" size=\"" << num(rad * 1.1) << " " << num(rad * 0.9)
        << "\" contype=\"0\" conaffinity=\"0\" material=\"joint\"/>\n";
      if (std::abs(dd) > 1e-4)
        x << indent << "<geom type=\"capsule\" fromto=\"0 0 0 " << vec(p1) << "\" size=\"" << num(rad * 0.9)
          << "\" material=\"link\"/>\n";
      if (std::abs(a) > 1e-4)
        x << indent << "<geom type=\"capsule\" fromto=\"" << vec(p1) << " " << vec(p2) << "\" size=\"" << num(rad * 0.9)
          << "\" material=\"link\"/>\n";
    } else {
      const auto& mk = spec.marker;
      x << indent << "<geom type=\"cylinder\" size=\"" << num(r.flange_radius) << " 0.004\" pos=\"0 0 -0.004\" material=\"joint\"/>\n";
      // a short stem from the flange to the cube when the cube floats above it
      const double gap = mk.offset.z() - mk.cube_size / 2;
      if (gap > 1e-3)
        x << indent << "<geom type=\"cylinder\" size=\"" << num(std::min(r.flange_radius, mk.cube_size / 3)) << " "
          << num(gap / 2) << "\" pos=\"" << num(mk.offset.x()) << " " << num(mk.offset.y()) << " " << num(gap / 2)
          << "\" material=\"joint\"/>\n";
      x << indent << "<geom name=\"marker\" type=\"box\" size=\"" << num(mk.cube_size / 2) << " " << num(mk.cube_size / 2) << " "
        << num(mk.cube_size / 2) << "\" pos=\"" << vec(mk.offset) << "\" material=\"marker\"/>\n";
    }
  }
  for (int i = n; i >= 0; --i) {
    indent.resize(indent.size() - 2);
    x << indent << "</body>\n";
  }
  x << "  </worldbody>\n  <contact>\n";
  // bodies: 0 world, 1..n links, n+1 flange. Parent-child pairs are filtered by MuJoCo; also
  // skip bodies two apart (joints whose capsules meet) and the shoulder with the world.
  auto body = [&](int b) { return b == 0 ? std::string("world") : b <= n ? "link" + std::to_string(b) : std::string("flange"); };
  x << "    <exclude body1=\"world\" body2=\"link1\"/>\n";  // MuJoCo does not filter the world's children
  for (int b = 0; b + 2 <= n + 1; ++b)
    x << "    <exclude body1=\"" << body(b) << "\" body2=\"" << body(b + 2) << "\"/>\n";
  x << "  </contact>\n</mujoco>\n";
  return x.str();
}

// Creating an OSMesa context can crash inside Mesa (e.g. GALLIUM_DRIVER naming a missing
// driver). Try it once in a child process first, so that a broken installation gives one
// clear message instead of killing the caller.
static void probeOsMesaOnce() {
  static int status = -1;  // -1 unknown, 0 fine, else the failure
  static std::string why;
  if (status == -1) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      OSMesaContext c = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
      if (!c) ::_exit(2);
      static unsigned char buf[16 * 16 * 4];
      if (!OSMesaMakeCurrent(c, buf, GL_UNSIGNED_BYTE, 16, 16)) ::_exit(3);
      using GetString = const unsigned char* (*)(unsigned);
      auto get_string = reinterpret_cast<GetString>(OSMesaGetProcAddress("glGetString"));
      ::_exit(get_string && get_string(0x1F02 /* GL_VERSION */) ? 0 : 4);
    }
    int st = 0;
    if (pid < 0 || ::waitpid(pid, &st, 0) != pid) {
      status = 0;  // cannot probe (no fork): try directly
    } else if (WIFSIGNALED(st)) {
      status = 1;
      why = "OSMesa crashed (signal " + std::to_string(WTERMSIG(st)) +
            ") while creating an off-screen GL context; check the Mesa installation (libosmesa6) and GALLIUM_DRIVER";
    } else {
      status = WEXITSTATUS(st);
      if (status == 2) why = "OSMesa: cannot create an off-screen GL context (is libosmesa6 installed and working?)";
      if (status == 3) why = "OSMesa: cannot make the off-screen GL context current";
      if (status == 4) why = "OSMesa: the off-screen GL context does not answer (no GL version)";
      if (status != 0 && why.empty()) why = "OSMesa: off-screen GL context probe failed";
    }
  }
  if (status != 0) throw std::runtime_error(why + "; the simulated world needs it to render camera images");
}

void MujocoWorld::Impl::ensureGl(int w, int h) {
  if (gl && w <= buf_w && h <= buf_h) return;
  probeOsMesaOnce();
  if (context_made) {
    makeCurrent();
    mjr_freeContext(&con);
    context_made = false;
  }
  if (gl) OSMesaDestroyContext(gl);
  gl = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!gl)
    throw std::runtime_error(
        "OSMesa: cannot create an off-screen GL context (is libosmesa6 installed and working?); the simulated world "
        "needs it to render camera images");
  buf_w = w;
  buf_h = h;
  glbuf.assign(static_cast<std::size_t>(w) * h * 4, 0);
  if (!OSMesaMakeCurrent(gl, glbuf.data(), GL_UNSIGNED_BYTE, w, h))
    throw std::runtime_error("OSMesa: cannot make the off-screen GL context current (" + std::to_string(w) + "x" +
                             std::to_string(h) + ")");
  using GetString = const unsigned char* (*)(unsigned);
  auto get_string = reinterpret_cast<GetString>(OSMesaGetProcAddress("glGetString"));
  if (!get_string || !get_string(0x1F02 /* GL_VERSION */))
    throw std::runtime_error("OSMesa: the off-screen GL context does not answer (no GL version)");
}

void MujocoWorld::Impl::build() {
  mju_user_error = throwingError;
  mju_user_warning = quietWarning;
  release();
  xml = generateXml();
  std::unique_ptr<mjVFS> vfs(new mjVFS);
  mj_defaultVFS(vfs.get());
  const char* fname = "dvs_world.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), fname, static_cast<int>(xml.size())) != 0)
    throw std::runtime_error("MuJoCo: cannot make the in-memory MJCF file");
  const int fi = mj_findFileVFS(vfs.get(), fname);
  std::memcpy(vfs->filedata[fi], xml.data(), xml.size());
  char err[1000] = "";
  m = mj_loadXML(fname, vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!m) throw std::runtime_error(std::string("MuJoCo: cannot load the generated MJCF: ") + err);
  d = mj_makeData(m);
  // the marker texture: tags drawn straight into the cube map
  const int tex = mj_name2id(m, mjOBJ_TEXTURE, "marker");
  if (tex < 0 || m->tex_width[tex] != kTextureSize || m->tex_height[tex] != 6 * kTextureSize)
    throw std::runtime_error("MuJoCo: unexpected marker texture layout");
  drawMarkerTexture(spec.marker, kTextureSize, m->tex_rgb + m->tex_adr[tex]);

  int w = 0, h = 0;
  for (const auto& c : spec.cameras) {
    w = std::max(w, c.width);
    h = std::max(h, c.height);
  }
  ensureGl(std::max(w, 640), std::max(h, 480));
  mjv_defaultOption(&opt);
  mjv_defaultScene(&scn);
  mjv_makeScene(m, &scn, 2000);
  scene_made = true;
  scn.flags[mjRND_SHADOW] = options.shadows ? 1 : 0;
  scn.flags[mjRND_REFLECTION] = 0;
  scn.flags[mjRND_SKYBOX] = 0;
  makeCurrent();
  mjr_defaultContext(&con);
  mjr_makeContext(m, &con, mjFONTSCALE_100);
  context_made = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &con);
  if (con.currentBuffer != mjFB_OFFSCREEN) throw std::runtime_error("MuJoCo: the off-screen framebuffer is not available");
  if (con.offWidth < w || con.offHeight < h) throw std::runtime_error("MuJoCo: the off-screen framebuffer is too small");
  images.assign(spec.cameras.size(), Image{});
  rendered.assign(spec.cameras.size(), Image{});
  image_fresh.assign(spec.cameras.size(), false);
  forward();
}

void MujocoWorld::Impl::forward() {
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = q[i];
  mj_fwdPosition(m, d);
  markStale();
}

void MujocoWorld::Impl::render(int cam) {
  const CameraSpec& c = spec.cameras[cam];
  makeCurrent();
  mjvCamera vc;
  mjv_defaultCamera(&vc);
  vc.type = mjCAMERA_FIXED;
  vc.fixedcamid = cam;
  mjv_updateScene(m, d, &opt, nullptr, &vc, mjCAT_ALL, &scn);
  const mjrRect viewport{0, 0, c.width, c.height};
  mjr_render(viewport, &scn, &con);
  const bool shifted = shift[cam] != Vec2::Zero();
  Image& img = shifted ? rendered[cam] : images[cam];
  img.width = c.width;
  img.height = c.height;
  img.rgb.resize(static_cast<std::size_t>(c.width) * c.height * 3);
  flip.resize(img.rgb.size());
  mjr_readPixels(flip.data(), nullptr, viewport, &con);
  const std::size_t row = static_cast<std::size_t>(c.width) * 3;
  for (int y = 0; y < c.height; ++y)  // MuJoCo's rows are bottom-up
    std::memcpy(img.rgb.data() + y * row, flip.data() + (c.height - 1 - y) * row, row);
  if (shifted) translateImage(img, shift[cam].x(), shift[cam].y(), images[cam]);
  if (!(c.distortion.array() == 0).all()) distort(cam);
  image_fresh[cam] = true;
}

// The pinhole render (principal point at K's) as the lens of spec.cameras[cam] sees it: each
// pixel (u, v) of the distorted image samples the render at the pinhole pixel whose
// distortion lands on (u, v), found by the fixed-point inversion of model.hpp's distortion.
void MujocoWorld::Impl::distort(int cam) {
  const CameraSpec& c = spec.cameras[cam];
  const Eigen::Vector4d& k = K[cam];
  if (lens_x[cam].empty()) {
    Camera lens;
    lens.fx = k[0];
    lens.fy = k[1];
    lens.cx = k[2];
    lens.cy = k[3];
    lens.distortion = c.distortion;
    lens_x[cam].create(c.height, c.width, CV_32FC1);
    lens_y[cam].create(c.height, c.width, CV_32FC1);
    for (int v = 0; v < c.height; ++v)
      for (int u = 0; u < c.width; ++u) {
        const Vec2 n = normalizedFromPixel(lens, u, v);
        lens_x[cam].at<float>(v, u) = static_cast<float>(k[0] * n.x() + k[2]);
        lens_y[cam].at<float>(v, u) = static_cast<float>(k[1] * n.y() + k[3]);
      }
  }
  Image& img = images[cam];
  lensed.width = img.width;
  lensed.height = img.height;
  lensed.rgb.resize(img.rgb.size());
  const cv::Mat src(img.height, img.width, CV_8UC3, img.rgb.data());
  cv::Mat dst(img.height, img.width, CV_8UC3, lensed.rgb.data());
  cv::remap(src, dst, lens_x[cam], lens_y[cam], cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
  std::swap(img.rgb, lensed.rgb);
}

namespace {

/// A robot converted from a URDF (urdf.hpp) is simulated from its DH table; the URDF itself is
/// loaded by MuJoCo here, so a file MuJoCo rejects is refused with the scenario key, and
/// MuJoCo's pose of the flange link must equal the DH chain's at a few configurations.
void checkUrdfWithMujoco(const WorldSpec& spec) {
  const UrdfSource& u = spec.robot.urdf;
  const std::string pre = u.context.empty() ? "" : u.context + ": ";
  std::ifstream in(u.path);
  if (!in) throw FormatError(pre + u.path + ": cannot open the URDF");
  std::stringstream buf;
  buf << in.rdbuf();
  std::string text = buf.str();
  // every link stays a body (fusestatic off); meshes are looked for beside the file
  const auto r = text.find("<robot");
  const auto close = r == std::string::npos ? r : text.find('>', r);
  if (close == std::string::npos) throw FormatError(pre + u.path + ": no <robot> element");
  const std::string dir = std::filesystem::absolute(std::filesystem::path(u.path)).parent_path().string();
  text.insert(close + 1, "<mujoco><compiler fusestatic=\"false\" discardvisual=\"true\" meshdir=\"" + dir +
                             "\" texturedir=\"" + dir + "\"/></mujoco>");
  mju_user_error = throwingError;
  mju_user_warning = quietWarning;
  std::unique_ptr<mjVFS> vfs(new mjVFS);
  mj_defaultVFS(vfs.get());
  const char* fname = "dvs_robot.urdf";
  if (mj_makeEmptyFileVFS(vfs.get(), fname, static_cast<int>(text.size())) != 0)
    throw std::runtime_error("MuJoCo: cannot make the in-memory URDF file");
  std::memcpy(vfs->filedata[mj_findFileVFS(vfs.get(), fname)], text.data(), text.size());
  char err[1000] = "";
  mjModel* m = nullptr;
  try {
    m = mj_loadXML(fname, vfs.get(), err, sizeof err);
  } catch (const std::exception& e) {
    std::snprintf(err, sizeof err, "%s", e.what());
  }
  mj_deleteVFS(vfs.get());
  if (!m) {
    std::string why = err;
    for (char& ch : why)
      if (ch == '\n') ch = ' ';
    throw FormatError(pre + "MuJoCo rejects " + u.path + ": " + why);
  }
  mjData* d = mj_makeData(m);
  std::string problem;
  const int body = mj_name2id(m, mjOBJ_BODY, u.flange.c_str());
  std::vector<int> adr;
  for (const std::string& j : u.joints) {
    const int id = mj_name2id(m, mjOBJ_JOINT, j.c_str());
    if (id < 0) problem = "MuJoCo has no joint '" + j + "'";
    else adr.push_back(m->jnt_qposadr[id]);
  }
  if (body < 0) problem = "MuJoCo has no body for the flange link '" + u.flange + "'";
  double worst = 0;
  if (problem.empty()) {
    const Model truth = modelFromWorldSpec(spec, ModelSource::True);
    Workspace ws(truth);
    auto mujocoPose = [&](const Eigen::VectorXd& q) {
      mj_resetData(m, d);
      for (int i = 0; i < q.size(); ++i) d->qpos[adr[i]] = q[i];
      mj_kinematics(m, d);
      Iso3 T = Iso3::Identity();
      for (int r2 = 0; r2 < 3; ++r2) {
        T.translation()[r2] = d->xpos[3 * body + r2];
        for (int c = 0; c < 3; ++c) T.linear()(r2, c) = d->xmat[9 * body + 3 * r2 + c];
      }
      return T;
    };
    const Eigen::VectorXd q0 = Eigen::VectorXd::Zero(truth.dof());
    forward(truth, q0, ws);
    const Iso3 mount = endEffector(ws) * mujocoPose(q0).inverse();  // the scenario's base, unknown to MuJoCo
    for (int k = 1; k <= 4; ++k) {
      Eigen::VectorXd q(truth.dof());
      for (int i = 0; i < q.size(); ++i) q[i] = std::sin(2.3 * (i + 1) * k + 0.7 * k);
      forward(truth, q, ws);
      const Iso3 D = endEffector(ws), M = mount * mujocoPose(q);
      worst = std::max(worst, (D.translation() - M.translation()).norm() + (D.linear() - M.linear()).norm());
    }
  }
  mj_deleteData(d);
  mj_deleteModel(m);
  if (!problem.empty()) throw FormatError(pre + u.path + ": " + problem);
  if (!(worst < 1e-6))
    throw std::runtime_error(pre + u.path + ": MuJoCo's flange pose differs from the DH conversion by " +
                             std::to_string(worst) + " (m + rotation)");
}

}  // namespace

MujocoWorld::MujocoWorld(const WorldSpec& spec, std::unique_ptr<Detector> detector, const MujocoWorldOptions& options)
    : impl_(new Impl) {
  Impl& I = *impl_;
  I.spec = spec;
  I.options = options;
  if (spec.cameras.empty()) throw std::invalid_argument("MujocoWorld: no camera in the world spec");
  if (spec.robot.dof() < 1) throw std::invalid_argument("MujocoWorld: the robot has no joints");
  if (spec.marker.ids.size() != spec.marker.faces.size())
    throw std::invalid_argument("MujocoWorld: the marker needs one face per tag id");
  for (const auto& c : spec.cameras) I.pushCamera(c);
  if (detector) {
    I.detector = std::move(detector);
  } else {
    auto det = std::make_unique<apriltag::AprilTagDetector>(spec.marker.ids);
    I.own_detector = det.get();
    I.detector = std::move(det);
  }
  if (!spec.robot.urdf.empty()) checkUrdfWithMujoco(spec);
  I.q = spec.robot.home;
  I.build();
}

MujocoWorld::~MujocoWorld() {
  if (impl_) {
    impl_->release();
    if (impl_->gl) OSMesaDestroyContext(impl_->gl);
    impl_->gl = nullptr;
  }
}

int MujocoWorld::dof() const { return impl_->spec.robot.dof(); }
int MujocoWorld::numFeatures() const {
  return static_cast<int>(impl_->retired.cols()) + impl_->spec.marker.numFeatures();
}
int MujocoWorld::retiredFeatures() const { return static_cast<int>(impl_->retired.cols()); }

std::vector<CameraInfo> MujocoWorld::cameras() const {
  std::vector<CameraInfo> out;
  for (const auto& c : impl_->spec.cameras) out.push_back({c.name, c.width, c.height});
  return out;
}

JointLimits MujocoWorld::limits() const {
  const auto& r = impl_->spec.robot;
  return {r.lower, r.upper, r.max_velocity};
}

Eigen::VectorXd MujocoWorld::home() const { return impl_->spec.robot.home; }
Eigen::VectorXd MujocoWorld::joints() const { return impl_->q; }

bool MujocoWorld::setJoints(const Eigen::VectorXd& q) {
  Impl& I = *impl_;
  if (q.size() != dof())
    throw std::invalid_argument("setJoints: expected " + std::to_string(dof()) + " joints, got " + std::to_string(q.size()));
  if (!q.allFinite()) throw std::invalid_argument("setJoints: non-finite joint angle");
  I.q = q.cwiseMax(I.spec.robot.lower).cwiseMin(I.spec.robot.upper);
  I.forward();
  for (int i = 0; i < I.d->ncon; ++i)
    if (I.d->contact[i].dist < 0) return false;
  return true;
}

std::vector<Observation> MujocoWorld::observe() {
  Impl& I = *impl_;
  std::vector<Observation> out;
  for (int c = 0; c < static_cast<int>(I.spec.cameras.size()); ++c) {
    if (!I.image_fresh[c]) I.render(c);
    std::vector<Observation> o = I.detector->detect(I.images[c], c);
    for (Observation& ob : o) ob.feature += static_cast<int>(I.retired.cols());
    out.insert(out.end(), o.begin(), o.end());
  }
  return out;
}

bool MujocoWorld::image(int camera, Image& out) {
  Impl& I = *impl_;
  if (camera < 0 || camera >= static_cast<int>(I.spec.cameras.size())) return false;
  if (!I.image_fresh[camera]) I.render(camera);
  out = I.images[camera];
  return true;
}

Model MujocoWorld::truth() const {
  const Impl& I = *impl_;
  Model mdl = modelFromWorldSpec(I.spec, ModelSource::True);
  MarkerSpec drawn = I.spec.marker;  // the tags as the texture draws them
  drawn.tag_size = drawnTagSize(I.spec.marker, kTextureSize);
  mdl.features = markerCorners(drawn);
  for (std::size_t i = 0; i < I.spec.cameras.size(); ++i) {
    Camera& c = mdl.cameras[i];
    c.extrinsics = isoToPose(I.wTc[i].inverse());
    c.fx = I.K[i][0];
    c.fy = I.K[i][1];
    c.cx = I.K[i][2];
    c.cy = I.K[i][3];
    c.distortion = I.spec.cameras[i].distortion;
  }
  if (I.retired.cols() > 0) {
    Eigen::Matrix3Xd f(3, I.retired.cols() + mdl.features.cols());
    f << I.retired, mdl.features;
    mdl.features = f;
  }
  return mdl;
}

Model MujocoWorld::nominal() const {
  Model mdl = truth();
  mdl.dh = impl_->spec.robot.dh_nominal;
  // the current marker as designed (its spec's tag size), where truth() has the tags as the
  // texture draws them; the retired markers' features before it stay as they are
  const Eigen::Matrix3Xd designed = markerCorners(impl_->spec.marker);
  mdl.features.rightCols(designed.cols()) = designed;
  return mdl;
}

Iso3 MujocoWorld::flangePose() const {
  const Impl& I = *impl_;
  const int b = mj_name2id(I.m, mjOBJ_BODY, "flange");
  Iso3 T = Iso3::Identity();
  for (int r = 0; r < 3; ++r) {
    T.translation()[r] = I.d->xpos[3 * b + r];
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = I.d->xmat[9 * b + 3 * r + c];
  }
  return T;
}

std::vector<std::pair<std::string, std::string>> MujocoWorld::contacts() const {
  const Impl& I = *impl_;
  std::vector<std::pair<std::string, std::string>> out;
  for (int i = 0; i < I.d->ncon; ++i) {
    const mjContact& c = I.d->contact[i];
    if (c.dist >= 0) continue;
    auto name = [&](int geom) {
      const char* n = mj_id2name(I.m, mjOBJ_BODY, I.m->geom_bodyid[geom]);
      return std::string(n ? n : "world");
    };
    out.emplace_back(name(c.geom1), name(c.geom2));
  }
  return out;
}

const WorldSpec& MujocoWorld::spec() const { return impl_->spec; }
std::string MujocoWorld::mjcf() const { return impl_->xml; }

void MujocoWorld::setCameraPose(int index, const Iso3& wTc) {
  Impl& I = *impl_;
  if (index < 0 || index >= static_cast<int>(I.wTc.size()))
    throw std::out_of_range("camera index " + std::to_string(index) + " out of range");
  I.wTc[index] = wTc;
  I.syncCameraSpec(index);
  const Eigen::Quaterniond qm(mujocoCameraRotation(wTc));
  for (int k = 0; k < 3; ++k) I.m->cam_pos[3 * index + k] = wTc.translation()[k];
  I.m->cam_quat[4 * index + 0] = qm.w();
  I.m->cam_quat[4 * index + 1] = qm.x();
  I.m->cam_quat[4 * index + 2] = qm.y();
  I.m->cam_quat[4 * index + 3] = qm.z();
  I.forward();
}

void MujocoWorld::moveCamera(int index, const Vec3& position, const Vec3& look_at) {
  if (index < 0 || index >= static_cast<int>(impl_->wTc.size()))
    throw std::out_of_range("camera index " + std::to_string(index) + " out of range");
  CameraSpec s = impl_->spec.cameras[index];
  s.position = position;
  s.look_at = look_at;
  setCameraPose(index, cameraPoseFromSpec(s));
}

void MujocoWorld::moveCameraBy(int index, const Iso3& cTc_new) { setCameraPose(index, cameraPose(index) * cTc_new); }

Iso3 MujocoWorld::cameraPose(int index) const {
  if (index < 0 || index >= static_cast<int>(impl_->wTc.size()))
    throw std::out_of_range("camera index " + std::to_string(index) + " out of range");
  return impl_->wTc[index];
}

int MujocoWorld::addCamera(const CameraSpec& camera) {
  Impl& I = *impl_;
  for (const auto& c : I.spec.cameras)
    if (c.name == camera.name) throw std::invalid_argument("addCamera: a camera named '" + camera.name + "' exists");
  if (camera.width <= 0 || camera.height <= 0 || !(camera.fovy > 0 && camera.fovy < 180))
    throw std::invalid_argument("addCamera: camera '" + camera.name + "' needs a size > 0 and fovy in (0, 180) degrees");
  I.pushCamera(camera);  // throws for a degenerate pose before anything changed
  I.spec.cameras.push_back(camera);
  I.build();
  return static_cast<int>(I.spec.cameras.size()) - 1;
}

void MujocoWorld::refocusCamera(int index, double focal_scale, const Vec2& principal_shift_px) {
  Impl& I = *impl_;
  if (index < 0 || index >= static_cast<int>(I.wTc.size()))
    throw std::out_of_range("camera index " + std::to_string(index) + " out of range");
  if (!(focal_scale > 0) || !std::isfinite(focal_scale))
    throw std::invalid_argument("refocusCamera: focal_scale must be finite and > 0, got " + num(focal_scale));
  if (!principal_shift_px.allFinite()) throw std::invalid_argument("refocusCamera: non-finite principal point shift");
  CameraSpec& c = I.spec.cameras[index];
  Eigen::Vector4d k = I.K[index];
  k[0] *= focal_scale;
  k[1] *= focal_scale;
  k[2] += principal_shift_px.x();
  k[3] += principal_shift_px.y();
  const double fovy = dvs::radToDeg(2 * std::atan((c.height / 2.0) / k[1]));
  if (!(fovy > 0 && fovy < 180)) throw std::invalid_argument("refocusCamera: the new fovy " + num(fovy) + " is not in (0, 180)");
  I.K[index] = k;
  I.shift[index] += principal_shift_px;
  I.lens_x[index].release();  // the lens maps follow the new intrinsics
  I.lens_y[index].release();
  c.fovy = fovy;
  I.m->cam_fovy[index] = fovy;
  I.markStale();
}

void MujocoWorld::setMarker(const MarkerSpec& marker) {
  Impl& I = *impl_;
  if (marker.ids.size() != marker.faces.size()) throw std::invalid_argument("setMarker: one face per tag id");
  if (I.own_detector) I.own_detector->setIds(marker.ids);
  I.spec.marker = marker;
  I.retired.resize(3, 0);
  I.build();
}

void MujocoWorld::swapMarker(const MarkerSpec& marker) {
  Impl& I = *impl_;
  if (marker.ids.empty()) throw std::invalid_argument("swapMarker: the new marker has no tags");
  if (marker.ids.size() != marker.faces.size()) throw std::invalid_argument("swapMarker: one face per tag id");
  markerCorners(marker);  // throws for an unknown face before anything changed
  const Eigen::Matrix3Xd old = truth().features;
  if (I.own_detector) I.own_detector->setIds(marker.ids);
  I.spec.marker = marker;
  I.retired = old;
  I.build();
}

void MujocoWorld::setLinkDeviation(int link, const Eigen::Vector4d& deviation) {
  Impl& I = *impl_;
  if (link < 0 || link >= dof()) throw std::out_of_range("link index " + std::to_string(link) + " out of range");
  I.spec.robot.dh_deviation.row(link) = deviation.transpose();
  I.build();
}

void MujocoWorld::changeKinematics(const Eigen::Matrix<double, Eigen::Dynamic, 4>& dh_delta) {
  Impl& I = *impl_;
  if (dh_delta.rows() != dof())
    throw std::invalid_argument("changeKinematics: " + std::to_string(dh_delta.rows()) + " DH rows for " +
                                std::to_string(dof()) + " joints");
  if (!dh_delta.allFinite()) throw std::invalid_argument("changeKinematics: non-finite DH change");
  I.spec.robot.dh_deviation += dh_delta;
  I.build();
}

void MujocoWorld::setLinkTrueDh(int link, const Eigen::Vector4d& dh) {
  if (link < 0 || link >= dof()) throw std::out_of_range("link index " + std::to_string(link) + " out of range");
  setLinkDeviation(link, dh - impl_->spec.robot.dh_nominal.row(link).transpose());
}

}  // namespace dvs::sim
