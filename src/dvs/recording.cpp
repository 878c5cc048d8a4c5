#include "dvs/recording.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "csv.hpp"
#include "dvs/json_file.hpp"

namespace dvs {
namespace {
using detail::forEachCsvRow;
using detail::parseNumber;
using detail::trim;

namespace fs = std::filesystem;
using json = nlohmann::json;

[[noreturn]] void failAt(const std::string& path, int line, const std::string& msg) {
  throw FormatError(path + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " + msg);
}

bool endsWith(std::string s, const std::string& suffix) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool isImageName(const std::string& name) {
  return endsWith(name, ".png") || endsWith(name, ".jpg") || endsWith(name, ".jpeg");
}

std::string fieldName(int column) { return column == 0 ? "t" : "q" + std::to_string(column - 1); }

/// Appends one entry after the checks every log format shares.
void addEntry(JointLog& log, const JointLogOptions& o, int line, double t, Eigen::VectorXd q) {
  if (log.dof == 0) log.dof = static_cast<int>(q.size());
  if (q.size() != log.dof)
    failAt(log.path, line,
           std::to_string(q.size()) + " joint angles, expected " + std::to_string(log.dof) +
               (o.dof > 0 ? " (--dof)" : " (as on line " + std::to_string(log.line.front()) + ")"));
  if (!log.t.empty()) {
    if (t <= log.t.back()) {
      std::ostringstream s;
      s.precision(12);
      s << "time stamp " << t << " is not after the previous one (" << log.t.back() << " on line " << log.line.back()
        << "): the log is out of order or repeats a stamp";
      failAt(log.path, line, s.str());
    }
    if (o.max_gap > 0 && t - log.t.back() > o.max_gap) {
      std::ostringstream s;
      s.precision(6);
      s << "a gap of " << t - log.t.back() << " s after line " << log.line.back() << " (more than the allowed "
        << o.max_gap << " s): joint states are missing";
      failAt(log.path, line, s.str());
    }
  }
  log.t.push_back(t);
  log.q.push_back(std::move(q));
  log.line.push_back(line);
}

void readCsvLog(std::istream& in, JointLog& log, const JointLogOptions& o) {
  const auto header = [](const std::vector<std::string>& f) {  // "t,q0,...": its first field is no number
    double x;
    return !f.empty() && !f[0].empty() && !parseNumber(f[0], x);
  };
  forEachCsvRow(in, header, [&](int line, const std::vector<std::string>& f) {
    double x;
    if (f.size() < 2) failAt(log.path, line, "expected 't,q0,q1,...' (a time stamp and the joint angles)");
    Eigen::VectorXd q(static_cast<int>(f.size()) - 1);
    double t = 0;
    for (std::size_t k = 0; k < f.size(); ++k) {
      if (f[k].empty())
        failAt(log.path, line, "column " + std::to_string(k + 1) + " (" + fieldName(static_cast<int>(k)) +
                                   ") is empty: a gap in the log");
      if (!parseNumber(f[k], x))
        failAt(log.path, line,
               "column " + std::to_string(k + 1) + " (" + fieldName(static_cast<int>(k)) + "): '" + f[k] +
                   "' is not a finite number");
      if (k == 0)
        t = x;
      else
        q[static_cast<int>(k) - 1] = x;
    }
    addEntry(log, o, line, t, std::move(q));
  });
}

void readJsonLinesLog(std::istream& in, JointLog& log, const JointLogOptions& o) {
  std::string text;
  int line = 0;
  while (std::getline(in, text)) {
    ++line;
    if (trim(text).empty()) continue;
    const json j = parseJsonText(text, log.path, static_cast<std::size_t>(line));
    if (!j.is_object()) failAt(log.path, line, "expected an object {\"t\": seconds, \"q\": [radians, ...]}");
    const auto t = j.find("t");
    if (t == j.end() || t->is_null()) failAt(log.path, line, "missing \"t\" (a gap in the log?)");
    if (!t->is_number() || !std::isfinite(t->get<double>())) failAt(log.path, line, "\"t\" must be a finite number");
    const auto q = j.find("q");
    if (q == j.end() || !q->is_array()) failAt(log.path, line, "missing \"q\" (an array of joint angles)");
    Eigen::VectorXd v(static_cast<int>(q->size()));
    for (std::size_t k = 0; k < q->size(); ++k) {
      const json& x = (*q)[k];
      if (x.is_null()) failAt(log.path, line, "\"q[" + std::to_string(k) + "]\" is null: a gap in the log");
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        failAt(log.path, line, "\"q[" + std::to_string(k) + "]\" must be a finite number");
      v[static_cast<int>(k)] = x.get<double>();
    }
    addEntry(log, o, line, t->get<double>(), std::move(v));
  }
}

}  // namespace

JointLog readJointLog(const std::string& path, const JointLogOptions& o) {
  std::ifstream in(path);
  if (!in) throw FormatError(path + ": cannot open joint log");
  JointLog log;
  log.path = path;
  log.dof = o.dof;
  bool jsonl = endsWith(path, ".jsonl") || endsWith(path, ".ndjson") || endsWith(path, ".json");
  if (!jsonl) {
    const int c = (in >> std::ws).peek();
    jsonl = c == '{';
  }
  in.clear();
  in.seekg(0);
  if (jsonl)
    readJsonLinesLog(in, log, o);
  else
    readCsvLog(in, log, o);
  if (log.t.empty()) throw FormatError(path + ": no joint states in the log");
  return log;
}

int nearestEntry(const JointLog& log, double t, double tolerance) {
  if (log.t.empty()) return -1;
  const auto it = std::lower_bound(log.t.begin(), log.t.end(), t);
  int best = -1;
  double best_d = 0;
  auto consider = [&](std::vector<double>::const_iterator i) {  // the earlier one first: ties go to it
    const double d = std::abs(*i - t);
    if (d <= tolerance && (best < 0 || d < best_d)) {
      best_d = d;
      best = static_cast<int>(i - log.t.begin());
    }
  };
  if (it != log.t.begin()) consider(it - 1);
  if (it != log.t.end()) consider(it);
  return best;
}

std::vector<StampedImage> readImageStamps(const std::string& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw FormatError(folder + ": not a folder of images");
  std::vector<StampedImage> out;
  const fs::path stamps = fs::path(folder) / "stamps.csv";
  if (fs::exists(stamps)) {
    const std::string sp = stamps.string();
    std::ifstream in(sp);
    if (!in) throw FormatError(sp + ": cannot open");
    const auto header = [](const std::vector<std::string>& f) {  // "file,t": its second field is no number
      double t;
      return !(f.size() == 2 && parseNumber(f[1], t));
    };
    forEachCsvRow(in, header, [&](int line, const std::vector<std::string>& f) {
      double t;
      const bool numeric = f.size() == 2 && parseNumber(f[1], t);
      if (f.size() != 2) failAt(sp, line, "expected 'file,t' (an image file and its time in seconds)");
      if (!numeric) failAt(sp, line, "'" + f[1] + "' is not a finite number of seconds");
      const std::string p = (fs::path(folder) / f[0]).string();
      if (!fs::is_regular_file(p, ec)) failAt(sp, line, "image '" + f[0] + "' does not exist in " + folder);
      out.push_back({p, t});
    });
  } else {
    for (const auto& e : fs::directory_iterator(folder, ec)) {
      if (!e.is_regular_file() || !isImageName(e.path().filename().string())) continue;
      double t;
      const std::string stem = e.path().stem().string();
      if (!parseNumber(stem, t))
        throw FormatError(e.path().string() +
                          ": no time stamp for this image: name it by its time in seconds (e.g. 1712345678.033.png) "
                          "or list it in " + stamps.string() + " as 'file,t'");
      out.push_back({e.path().string(), t});
    }
    if (ec) throw FormatError(folder + ": cannot list the folder: " + ec.message());
  }
  if (out.empty()) throw FormatError(folder + ": no images (.png, .jpg, .jpeg)");
  std::stable_sort(out.begin(), out.end(), [](const StampedImage& a, const StampedImage& b) { return a.t < b.t; });
  for (std::size_t i = 1; i < out.size(); ++i)
    if (out[i].t == out[i - 1].t)
      throw FormatError(out[i].path + ": same time stamp as " + out[i - 1].path + " (one camera, one image per instant)");
  return out;
}

}  // namespace dvs
