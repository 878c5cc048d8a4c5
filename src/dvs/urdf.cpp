#include "dvs/urdf.hpp"

#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "dvs/formats.hpp"

namespace dvs {
namespace {

// A small XML reader, enough for URDF: elements, attributes, comments, declarations. Text
// content is skipped. Every element keeps its line for messages.
struct XmlElement {
  std::string name;
  std::map<std::string, std::string> attrs;
  std::vector<std::unique_ptr<XmlElement>> children;
  int line = 0;
  const std::string* attr(const std::string& k) const {
    const auto it = attrs.find(k);
    return it == attrs.end() ? nullptr : &it->second;
  }
  const XmlElement* child(const std::string& n) const {
    for (const auto& c : children)
      if (c->name == n) return c.get();
    return nullptr;
  }
};

class XmlReader {
 public:
  XmlReader(std::string text, std::string path) : s_(std::move(text)), path_(std::move(path)) {}

  std::unique_ptr<XmlElement> parse() {
    std::unique_ptr<XmlElement> root;
    for (;;) {
      skipText();
      if (i_ >= s_.size()) break;
      if (startsWith("<?") || startsWith("<!")) {
        skipSpecial();
        continue;
      }
      if (root) fail("a second top-level element");
      root = element();
    }
    if (!root) fail("no XML element");
    return root;
  }

 private:
  [[noreturn]] void fail(const std::string& msg) const {
    throw FormatError(path_ + ":" + std::to_string(line_) + ": malformed XML: " + msg);
  }
  bool startsWith(const char* p) const { return s_.compare(i_, std::strlen(p), p) == 0; }
  void advance(std::size_t n = 1) {
    for (std::size_t k = 0; k < n && i_ < s_.size(); ++k, ++i_)
      if (s_[i_] == '\n') ++line_;
  }
  void skipSpace() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) advance();
  }
  void skipText() {
    while (i_ < s_.size() && s_[i_] != '<') advance();
  }
  void skipSpecial() {
    if (startsWith("<!--")) {
      const auto e = s_.find("-->", i_);
      if (e == std::string::npos) fail("unterminated comment");
      advance(e + 3 - i_);
      return;
    }
    const auto e = s_.find('>', i_);
    if (e == std::string::npos) fail("unterminated declaration");
    advance(e + 1 - i_);
  }
  std::string name() {
    const std::size_t b = i_;
    while (i_ < s_.size() && (std::isalnum(static_cast<unsigned char>(s_[i_])) || s_[i_] == '_' || s_[i_] == '-' ||
                              s_[i_] == ':' || s_[i_] == '.'))
      advance();
    if (i_ == b) fail("expected a name");
    return s_.substr(b, i_ - b);
  }
  std::unique_ptr<XmlElement> element() {
    auto e = std::make_unique<XmlElement>();
    e->line = line_;
    advance();  // '<'
    e->name = name();
    for (;;) {
      skipSpace();
      if (i_ >= s_.size()) fail("unterminated element <" + e->name + ">");
      if (startsWith("/>")) {
        advance(2);
        return e;
      }
      if (s_[i_] == '>') {
        advance();
        break;
      }
      const std::string k = name();
      skipSpace();
      if (i_ >= s_.size() || s_[i_] != '=') fail("expected '=' after attribute '" + k + "'");
      advance();
      skipSpace();
      if (i_ >= s_.size() || (s_[i_] != '"' && s_[i_] != '\'')) fail("expected a quoted value for '" + k + "'");
      const char q = s_[i_];
      advance();
      const auto end = s_.find(q, i_);
      if (end == std::string::npos) fail("unterminated value of '" + k + "'");
      e->attrs[k] = s_.substr(i_, end - i_);
      advance(end + 1 - i_);
    }
    for (;;) {  // content
      skipText();
      if (i_ >= s_.size()) fail("<" + e->name + "> (line " + std::to_string(e->line) + ") is never closed");
      if (startsWith("</")) {
        advance(2);
        const std::string n = name();
        if (n != e->name) fail("</" + n + "> closes <" + e->name + "> of line " + std::to_string(e->line));
        skipSpace();
        if (i_ >= s_.size() || s_[i_] != '>') fail("expected '>'");
        advance();
        return e;
      }
      if (startsWith("<!") || startsWith("<?")) {
        skipSpecial();
        continue;
      }
      e->children.push_back(element());
    }
  }

  std::string s_, path_;
  std::size_t i_ = 0;
  int line_ = 1;
};

Vec3 vec3Attr(const XmlElement* e, const char* key, const Vec3& def, const std::string& where) {
  if (!e) return def;
  const std::string* v = e->attr(key);
  if (!v) return def;
  std::istringstream in(*v);
  Vec3 x;
  if (!(in >> x[0] >> x[1] >> x[2]) || !x.allFinite())
    throw FormatError(where + ":" + std::to_string(e->line) + ": <" + e->name + " " + key + "=\"" + *v +
                      "\">: expected three numbers");
  return x;
}

double numberAttr(const XmlElement* e, const char* key, double def, const std::string& where) {
  if (!e) return def;
  const std::string* v = e->attr(key);
  if (!v) return def;
  char* end = nullptr;
  const double x = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || !std::isfinite(x))
    throw FormatError(where + ":" + std::to_string(e->line) + ": <" + e->name + " " + key + "=\"" + *v +
                      "\">: expected a number");
  return x;
}

Iso3 originOf(const XmlElement* joint, const std::string& path) {
  const XmlElement* o = joint->child("origin");
  const Vec3 xyz = vec3Attr(o, "xyz", Vec3::Zero(), path), rpy = vec3Attr(o, "rpy", Vec3::Zero(), path);
  Iso3 T = Iso3::Identity();
  T.linear() = (Eigen::AngleAxisd(rpy[2], Vec3::UnitZ()) * Eigen::AngleAxisd(rpy[1], Vec3::UnitY()) *
                Eigen::AngleAxisd(rpy[0], Vec3::UnitX()))
                   .toRotationMatrix();
  T.translation() = xyz;
  return T;
}

struct ChainJoint {
  std::string name;
  Iso3 origin;  // previous moving joint's frame (or root) -> this joint's frame at q = 0, fixed joints folded in
  Vec3 axis;    // in this joint's frame, unit
  double lower, upper, velocity;
};

/// URDF forward kinematics rootTflange(q).
Iso3 urdfForward(const std::vector<ChainJoint>& chain, const Iso3& lastTflange, const Eigen::VectorXd& q) {
  Iso3 T = Iso3::Identity();
  for (std::size_t i = 0; i < chain.size(); ++i)
    T = T * chain[i].origin * Eigen::AngleAxisd(q[static_cast<int>(i)], chain[i].axis);
  return T * lastTflange;
}

double signedAngle(const Vec3& from, const Vec3& to, const Vec3& about) {
  return std::atan2(from.cross(to).dot(about), from.dot(to));
}

}  // namespace

RobotDescription robotFromUrdf(const std::string& path, const std::string& flange, const std::string& context) {
  const std::string pre = context.empty() ? "" : context + ": ";
  std::ifstream in(path);
  if (!in) throw FormatError(pre + path + ": cannot open the URDF");
  std::stringstream buf;
  buf << in.rdbuf();
  std::unique_ptr<XmlElement> robot;
  try {
    robot = XmlReader(buf.str(), path).parse();
  } catch (const FormatError& e) {
    throw FormatError(pre + e.what());
  }
  auto fail = [&](int line, const std::string& msg) -> FormatError {
    return FormatError(pre + path + (line > 0 ? ":" + std::to_string(line) : "") + ": " + msg);
  };
  if (robot->name != "robot") throw fail(robot->line, "the top element is <" + robot->name + ">, not <robot>");

  // links, and for each child link the joint that moves it
  std::map<std::string, const XmlElement*> links, joint_of_child;
  for (const auto& c : robot->children) {
    const std::string* n = c->attr("name");
    if (c->name == "link") {
      if (!n) throw fail(c->line, "<link> without a name");
      links[*n] = c.get();
    } else if (c->name == "joint") {
      if (!n) throw fail(c->line, "<joint> without a name");
      const XmlElement* ch = c->child("child");
      const XmlElement* pa = c->child("parent");
      if (!ch || !ch->attr("link") || !pa || !pa->attr("link"))
        throw fail(c->line, "joint '" + *n + "' needs <parent link=..> and <child link=..>");
      if (joint_of_child.count(*ch->attr("link")))
        throw fail(c->line, "link '" + *ch->attr("link") + "' is the child of two joints");
      joint_of_child[*ch->attr("link")] = c.get();
    }
  }
  if (!links.count(flange)) {
    std::string known;
    for (const auto& [k, v] : links) known += (known.empty() ? "" : ", ") + k;
    throw fail(0, "no link named '" + flange + "' for the flange (links: " + known + ")");
  }
  // walk from the flange up to the root
  std::vector<const XmlElement*> up;
  std::string link = flange;
  while (joint_of_child.count(link)) {
    const XmlElement* j = joint_of_child[link];
    up.push_back(j);
    if (up.size() > links.size()) throw fail(j->line, "the joints form a loop");
    link = *j->child("parent")->attr("link");
  }
  std::vector<ChainJoint> chain;
  std::vector<std::string> names;
  Iso3 pending = Iso3::Identity();  // fixed transforms since the last moving joint
  for (auto it = up.rbegin(); it != up.rend(); ++it) {
    const XmlElement* j = *it;
    const std::string type = j->attr("type") ? *j->attr("type") : "";
    const std::string jname = *j->attr("name");
    const Iso3 origin = originOf(j, path);
    if (type == "fixed") {
      pending = pending * origin;
      continue;
    }
    if (type != "revolute" && type != "continuous")
      throw fail(j->line, "joint '" + jname + "' is of type '" + type + "': only revolute, continuous and fixed joints are supported");
    ChainJoint cj;
    cj.name = jname;
    cj.origin = pending * origin;
    pending = Iso3::Identity();
    const Vec3 axis = vec3Attr(j->child("axis"), "xyz", Vec3::UnitX(), path);
    if (axis.norm() < 1e-9) throw fail(j->line, "joint '" + jname + "' has a zero axis");
    cj.axis = axis.normalized();
    const XmlElement* lim = j->child("limit");
    if (type == "revolute" && (!lim || !lim->attr("lower") || !lim->attr("upper")))
      throw fail(j->line, "revolute joint '" + jname + "' needs <limit lower=.. upper=..>");
    cj.lower = type == "revolute" ? numberAttr(lim, "lower", 0, path) : -2 * M_PI;
    cj.upper = type == "revolute" ? numberAttr(lim, "upper", 0, path) : 2 * M_PI;
    if (!(cj.lower < cj.upper)) throw fail(j->line, "joint '" + jname + "': lower limit not below the upper one");
    cj.velocity = numberAttr(lim, "velocity", 1.0, path);
    if (!(cj.velocity > 0)) cj.velocity = 1.0;
    chain.push_back(cj);
    names.push_back(jname);
  }
  const int n = static_cast<int>(chain.size());
  if (n == 0) throw fail(0, "no revolute joint between the root link '" + link + "' and the flange '" + flange + "'");
  const Iso3 lastTflange = pending;

  // joint axes (lines) at q = 0 in the root frame, and the flange frame
  std::vector<Vec3> p(n), z(n);
  Iso3 T = Iso3::Identity();
  for (int i = 0; i < n; ++i) {
    T = T * chain[i].origin;
    p[i] = T.translation();
    z[i] = T.linear() * chain[i].axis;
  }
  const Iso3 rootTflange = T * lastTflange;
  const Vec3 zf = rootTflange.linear().col(2), pf = rootTflange.translation();
  const Vec3 off = (pf - p[n - 1]) - (pf - p[n - 1]).dot(z[n - 1]) * z[n - 1];
  if (zf.cross(z[n - 1]).norm() > 1e-6 || off.norm() > 1e-6)
    throw fail(0, "the flange link '" + flange + "' must have its z axis along the last joint's axis ('" + names.back() +
                      "'), through its origin, as a DH flange frame does");

  // DH frames: origin o_i, axes x_i, z_i (z_i = axis of joint i+1; z_n = the flange's)
  std::vector<Vec3> o(n + 1), x(n + 1), zz(n + 1);
  zz[0] = z[0];
  o[0] = p[0] + (Vec3::Zero() - p[0]).dot(z[0]) * z[0];
  Vec3 x0 = Vec3::UnitX() - Vec3::UnitX().dot(z[0]) * z[0];
  if (x0.norm() < 1e-6) x0 = Vec3::UnitY() - Vec3::UnitY().dot(z[0]) * z[0];
  x[0] = x0.normalized();
  for (int i = 1; i <= n; ++i) {
    if (i == n) {
      zz[n] = zf;
      o[n] = pf;
      x[n] = rootTflange.linear().col(0);
      break;
    }
    const Vec3 &a0 = o[i - 1], &u = zz[i - 1], &b0 = p[i], &v = z[i];
    zz[i] = v;
    const Vec3 c = u.cross(v);
    if (c.norm() > 1e-9) {  // skew or intersecting: the common normal
      const Vec3 w = a0 - b0;
      const double uv = u.dot(v), den = 1 - uv * uv;
      const double s = (uv * v.dot(w) - u.dot(w)) / den, t = (v.dot(w) - uv * u.dot(w)) / den;
      const Vec3 pa = a0 + s * u, pb = b0 + t * v;
      o[i] = pb;
      x[i] = (pb - pa).norm() > 1e-9 ? Vec3((pb - pa).normalized()) : Vec3(c.normalized());
    } else {  // parallel: the normal through the previous origin
      o[i] = b0 + (a0 - b0).dot(v) * v;
      const Vec3 w = o[i] - a0;
      x[i] = w.norm() > 1e-9 ? Vec3(w.normalized()) : x[i - 1];
    }
  }
  RobotDescription r;
  r.name = robot->attr("name") ? *robot->attr("name") : flange;
  r.source = "urdf " + path + " (flange link " + flange + ")";
  r.dh_nominal.resize(n, 4);
  for (int i = 1; i <= n; ++i) {
    const Vec3 dp = o[i] - o[i - 1];
    r.dh_nominal.row(i - 1) << signedAngle(x[i - 1], x[i], zz[i - 1]), dp.dot(zz[i - 1]), dp.dot(x[i]),
        signedAngle(zz[i - 1], zz[i], x[i]);
  }
  r.dh_deviation = DhTable::Zero(n, 4);
  Iso3 rootT0 = Iso3::Identity();
  rootT0.linear().col(0) = x[0];
  rootT0.linear().col(1) = zz[0].cross(x[0]);
  rootT0.linear().col(2) = zz[0];
  rootT0.translation() = o[0];
  r.base = isoToPose(rootT0);
  r.lower.resize(n);
  r.upper.resize(n);
  r.max_velocity.resize(n);
  for (int i = 0; i < n; ++i) {
    r.lower[i] = chain[i].lower;
    r.upper[i] = chain[i].upper;
    r.max_velocity[i] = chain[i].velocity;
  }
  r.home = Eigen::VectorXd::Zero(n).cwiseMax(r.lower).cwiseMin(r.upper);
  r.link_radius = Eigen::VectorXd::Constant(n, 0.04);
  r.urdf.path = path;
  r.urdf.flange = flange;
  r.urdf.joints = names;
  r.urdf.context = context;

  // self-check: the DH chain must reproduce the URDF's flange pose
  for (int k = 0; k < 4; ++k) {
    Eigen::VectorXd q(n);
    for (int i = 0; i < n; ++i) q[i] = k == 0 ? 0.0 : std::sin(1.7 * (i + 1) * k + 0.3 * k);
    Iso3 D = poseToIso(r.base);
    for (int i = 0; i < n; ++i)
      D = D * dhTransform(q[i] + r.dh_nominal(i, 0), r.dh_nominal(i, 1), r.dh_nominal(i, 2), r.dh_nominal(i, 3));
    const Iso3 U = urdfForward(chain, lastTflange, q);
    const double e = (D.translation() - U.translation()).norm() + (D.linear() - U.linear()).norm();
    if (!(e < 1e-9))
      throw std::logic_error(pre + path + ": the DH table converted from the URDF disagrees with it by " +
                             std::to_string(e) + " (a bug in robotFromUrdf)");
  }
  return r;
}

}  // namespace dvs
