// Strict YAML access for hand-written input files (scenarios, robot descriptions).
//
// Every error is a dvs::FormatError whose message reads "FILE:LINE: message ... 'key.path'",
// the line taken from YAML::Node::Mark() (1-based). Readers list the keys they allow, so a
// misspelt key is an error instead of a silently ignored setting.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <initializer_list>
#include <string>
#include <vector>

#include "dvs/formats.hpp"
#include "dvs/geometry.hpp"

namespace dvs::yaml {

/// Where a node sits: the file it came from and its dotted key path (e.g. "world.cameras[1]").
struct Ctx {
  std::string file;
  std::string path;
  Ctx key(const std::string& k) const { return {file, path.empty() ? k : path + "." + k}; }
  Ctx index(std::size_t i) const { return {file, path + "[" + std::to_string(i) + "]"}; }
};

/// "FILE:LINE: " for a node (LINE omitted when the node has no mark, e.g. it is missing).
inline std::string where(const Ctx& c, const YAML::Node& n) {
  if (!n.IsDefined()) return c.file + ": ";  // a missing (zombie) node has no mark
  const YAML::Mark m = n.Mark();
  if (m.line >= 0) return c.file + ":" + std::to_string(m.line + 1) + ": ";
  return c.file + ": ";
}

[[noreturn]] inline void fail(const Ctx& c, const YAML::Node& n, const std::string& msg) {
  throw FormatError(where(c, n) + msg);
}

/// Loads a YAML file; throws FormatError naming the file (and line) on a parse error.
inline YAML::Node loadFile(const std::string& path) {
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw FormatError(path + ": cannot open file");
  } catch (const YAML::ParserException& e) {
    throw FormatError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax error: " + e.msg);
  }
}

/// Requires `n` to be a map whose keys are all in `allowed`; the error names the first
/// unknown key and the map it is in: "FILE:LINE: unknown key 'k' in 'world.cameras[1]'".
inline void requireMap(const Ctx& c, const YAML::Node& n, std::initializer_list<const char*> allowed) {
  if (!n.IsMap()) fail(c, n, "expected a map for '" + (c.path.empty() ? std::string("<top level>") : c.path) + "'");
  for (const auto& kv : n) {
    const std::string k = kv.first.Scalar();
    bool ok = false;
    for (const char* a : allowed) ok = ok || k == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      fail(c, kv.first, "unknown key '" + k + "' in '" + (c.path.empty() ? std::string("<top level>") : c.path) +
                            "' (allowed: " + list + ")");
    }
  }
}

/// Child `k` of map `n` that must exist.
inline YAML::Node required(const Ctx& c, const YAML::Node& n, const std::string& k) {
  YAML::Node v = n[k];
  if (!v.IsDefined() || v.IsNull()) fail(c, n, "missing value for '" + c.key(k).path + "'");
  return v;
}

template <typename T>
inline T as(const Ctx& c, const YAML::Node& v, const char* type_name) {
  if (!v.IsScalar()) fail(c, v, "expected " + std::string(type_name) + " for '" + c.path + "'");
  try {
    return v.as<T>();
  } catch (const YAML::Exception&) {
    fail(c, v, "expected " + std::string(type_name) + " for '" + c.path + "', got '" + v.Scalar() + "'");
  }
}

inline double asDouble(const Ctx& c, const YAML::Node& v) {
  const double x = as<double>(c, v, "a number");
  if (!std::isfinite(x)) fail(c, v, "expected a finite number for '" + c.path + "'");
  return x;
}
inline int asInt(const Ctx& c, const YAML::Node& v) { return as<int>(c, v, "an integer"); }
inline std::string asString(const Ctx& c, const YAML::Node& v) { return as<std::string>(c, v, "a string"); }

/// A sequence of exactly `n` numbers (n < 0: any length).
inline Eigen::VectorXd asVector(const Ctx& c, const YAML::Node& v, int n) {
  if (!v.IsSequence() || (n >= 0 && static_cast<int>(v.size()) != n))
    fail(c, v, "expected a list of " + (n >= 0 ? std::to_string(n) + " " : std::string()) + "numbers for '" + c.path + "'");
  Eigen::VectorXd x(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) x[i] = asDouble(c.index(i), v[i]);
  return x;
}
inline Vec3 asVec3(const Ctx& c, const YAML::Node& v) { return asVector(c, v, 3); }

/// Optional child: returns `def` when the key is absent.
inline double optDouble(const Ctx& c, const YAML::Node& n, const std::string& k, double def) {
  const YAML::Node v = n[k];
  return v.IsDefined() ? asDouble(c.key(k), v) : def;
}
inline int optInt(const Ctx& c, const YAML::Node& n, const std::string& k, int def) {
  const YAML::Node v = n[k];
  return v.IsDefined() ? asInt(c.key(k), v) : def;
}
inline std::string optString(const Ctx& c, const YAML::Node& n, const std::string& k, const std::string& def) {
  const YAML::Node v = n[k];
  return v.IsDefined() ? asString(c.key(k), v) : def;
}

}  // namespace dvs::yaml
