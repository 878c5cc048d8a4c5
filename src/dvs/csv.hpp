// Reading hand-written and tool-written CSV files (internal): joint logs and stamps
// (recording.cpp), a sweep's rows read back as a baseline (sweep.cpp). Fields are split on
// commas and trimmed; no quoting.
#pragma once

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <istream>
#include <sstream>
#include <string>
#include <vector>

namespace dvs::detail {

inline std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

inline std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(line);
  while (std::getline(in, cur, ',')) out.push_back(trim(cur));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

/// Parses the whole of `s` as a finite number.
inline bool parseNumber(const std::string& s, double& x) {
  if (s.empty()) return false;
  char* end = nullptr;
  x = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(x);
}

/// Calls row(line, fields) for each row of a CSV stream: blank lines and '#' comments skipped,
/// carriage returns dropped, the first row skipped when is_header(fields) says it is a header.
template <class IsHeader, class Row>
void forEachCsvRow(std::istream& in, IsHeader is_header, Row row) {
  std::string text;
  int line = 0;
  bool first_row = true;
  while (std::getline(in, text)) {
    ++line;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    const std::string trimmed = trim(text);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::vector<std::string> f = splitCsv(trimmed);
    const bool header = first_row && is_header(f);
    first_row = false;
    if (!header) row(line, f);
  }
}

}  // namespace dvs::detail
