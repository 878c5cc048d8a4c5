// Strict YAML access for hand-written input files (scenarios, robot descriptions).
//
// Every error is a dvs::FormatError whose message reads "FILE:LINE: message ... 'key.path'",
// the line taken from YAML::Node::Mark() (1-based). Readers list the keys they allow, so a
// misspelt key is an error instead of a silently ignored setting.
#pragma once

#include <yaml-cpp/yaml.h>

#include <sys/stat.h>

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <set>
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

/// Refuses a key given twice in one map (yaml-cpp keeps the first silently). Each node is
/// visited once (by its position in the file), so an alias bomb costs no time here.
inline void requireUniqueKeys(const std::string& path, const YAML::Node& n, std::set<std::size_t>& seen) {
  if (!(n.IsMap() || n.IsSequence())) return;
  if (n.Mark().pos >= 0 && !seen.insert(static_cast<std::size_t>(n.Mark().pos)).second) return;
  if (n.IsSequence()) {
    for (const auto& v : n) requireUniqueKeys(path, v, seen);
    return;
  }
  std::map<std::string, int> lines;
  for (const auto& kv : n) {
    const std::string k = kv.first.IsScalar() ? kv.first.Scalar() : std::string();
    const int line = kv.first.Mark().line + 1;
    if (kv.first.IsScalar()) {
      auto [it, fresh] = lines.emplace(k, line);
      if (!fresh)
        throw FormatError(path + ":" + std::to_string(line) + ": duplicate key '" + k + "' (first given on line " +
                          std::to_string(it->second) + ")");
    }
    requireUniqueKeys(path, kv.second, seen);
  }
}

/// Loads a YAML file; throws FormatError naming the file (and line) on a parse error, a
/// duplicate key, or a path that is a folder.
inline YAML::Node loadFile(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    throw FormatError(path + ": is a folder, not a YAML file (give a scenario file, e.g. scenarios/quickstart.yaml)");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw FormatError(path + ": cannot open file");
  } catch (const YAML::ParserException& e) {
    throw FormatError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax error: " + e.msg);
  } catch (const std::exception& e) {  // e.g. an I/O error while reading
    throw FormatError(path + ": cannot read: " + e.what());
  }
  std::set<std::size_t> seen;
  requireUniqueKeys(path, root, seen);
  return root;
}

/// Requires `n` to be a map whose keys are all in `allowed`; the error names the first
/// unknown key and the map it is in: "FILE:LINE: unknown key 'k' in 'world.cameras[1]'".
inline void requireMap(const Ctx& c, const YAML::Node& n, std::initializer_list<const char*> allowed,
                       const std::string& also = "") {
  if (!n.IsMap()) fail(c, n, "expected a map for '" + (c.path.empty() ? std::string("<top level>") : c.path) + "'");
  for (const auto& kv : n) {
    const std::string k = kv.first.Scalar();
    bool ok = false;
    for (const char* a : allowed) ok = ok || k == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      fail(c, kv.first, "unknown key '" + k + "' in '" + (c.path.empty() ? std::string("<top level>") : c.path) +
                            "' (allowed: " + list + also + ")");
    }
  }
}

/// A scenario file is for one command, told by its top-level sections: `adaptation` for
/// `dvs adapt`, `sweep` for `dvs sweep`, `paper` for `dvs run` (the paper's evaluation), and
/// `world`, `collect`, `learn`, `servo`, `events` or `variants` for `dvs run` (and `dvs
/// collect`), the kind called "scenario" here. A file of another kind given to this one fails
/// at its first section, saying which command it is for, rather than listing this kind's keys.
inline void requireFileKind(const Ctx& c, const YAML::Node& root, const std::string& kind) {
  if (!root.IsMap()) return;  // requireMap says so
  struct Section {
    const char* key;
    const char* kind;
    const char* command;
  };
  static const Section sections[] = {{"adaptation", "adaptation", "dvs adapt"},
                                     {"sweep", "sweep", "dvs sweep"},
                                     {"paper", "paper", "dvs run"},
                                     {"world", "scenario", "dvs run"},
                                     {"collect", "scenario", "dvs run"},
                                     {"learn", "scenario", "dvs run"},
                                     {"servo", "scenario", "dvs run"},
                                     {"events", "scenario", "dvs run"},
                                     {"variants", "scenario", "dvs run"}};
  const Section* other = nullptr;
  YAML::Node other_key;
  for (const auto& kv : root) {
    for (const Section& s : sections)
      if (kv.first.Scalar() == s.key) {
        if (s.kind == kind) return;  // one of its own: the keys are judged as they are
        if (!other) other = &s, other_key = kv.first;
      }
  }
  if (!other) return;
  fail(c.key(other->key), other_key,
       "'" + std::string(other->key) + "' makes this a file for '" + other->command + "': run '" + other->command +
           " " + c.file + "'");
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
/// An exact integer in [lo, hi] (a count or an index: bounded before anything is allocated).
inline int asInt(const Ctx& c, const YAML::Node& v, int lo, int hi) {
  const std::string range = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (!v.IsScalar()) fail(c, v, "expected " + range + " for '" + c.path + "'");
  long long x = 0;
  try {
    x = v.as<long long>();
  } catch (const YAML::Exception&) {
    fail(c, v, "expected " + range + " for '" + c.path + "', got '" + v.Scalar() + "'");
  }
  if (x < lo || x > hi) fail(c, v, "'" + c.path + "' must be " + range + ", got " + v.Scalar());
  return static_cast<int>(x);
}
inline std::string asString(const Ctx& c, const YAML::Node& v) { return as<std::string>(c, v, "a string"); }

/// A name that goes into generated XML and file names (camera, robot, variant): 1 to 64 of
/// A-Z a-z 0-9 _ - . , not starting with '.' or '-'. Anything else is refused, not escaped.
inline std::string asName(const Ctx& c, const YAML::Node& v) {
  const std::string s = asString(c, v);
  if (!isPlainName(s))
    fail(c, v, "'" + c.path + "': name '" + s.substr(0, 80) +
                   "' is not allowed (1 to 64 letters, digits, '_', '-', '.'; not starting with '.' or '-')");
  return s;
}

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
inline int optInt(const Ctx& c, const YAML::Node& n, const std::string& k, int def, int lo, int hi) {
  const YAML::Node v = n[k];
  return v.IsDefined() ? asInt(c.key(k), v, lo, hi) : def;
}
inline bool optBool(const Ctx& c, const YAML::Node& n, const std::string& k, bool def) {
  const YAML::Node v = n[k];
  return v.IsDefined() ? as<bool>(c.key(k), v, "true or false") : def;
}
inline std::string optString(const Ctx& c, const YAML::Node& n, const std::string& k, const std::string& def) {
  const YAML::Node v = n[k];
  return v.IsDefined() ? asString(c.key(k), v) : def;
}

/// Optional list child: the node when `k` is a non-empty sequence, an undefined node when the key
/// is absent; anything else fails "expected a non-empty list for 'path.k'".
inline YAML::Node optList(const Ctx& c, const YAML::Node& n, const std::string& k) {
  const YAML::Node v = n[k];
  if (v.IsDefined() && (!v.IsSequence() || v.size() == 0))
    fail(c.key(k), v, "expected a non-empty list for '" + c.key(k).path + "'");
  return v;
}

/// An experiment file (dvs adapt, dvs sweep): a map of an optional name and description, an
/// optional seed (an integer in [0, 2^31), default 1) and the map `section`, whose keys must be
/// among `allowed`.
struct Experiment {
  YAML::Node file;     ///< the whole file (keeps the section's nodes alive)
  Ctx ctx;             ///< the section's
  YAML::Node section;
  std::uint64_t seed = 1;
};
inline Experiment loadExperiment(const std::string& path, const std::string& section,
                                 std::initializer_list<const char*> allowed) {
  Experiment e;
  e.file = loadFile(path);
  const Ctx root{path, ""};
  requireFileKind(root, e.file, section);
  requireMap(root, e.file, {"name", "description", "seed", section.c_str()});
  e.seed = static_cast<std::uint64_t>(optInt(root, e.file, "seed", 1, 0, 2147483647));
  e.ctx = root.key(section);
  e.section = required(root, e.file, section);
  requireMap(e.ctx, e.section, allowed);
  return e;
}

}  // namespace dvs::yaml
