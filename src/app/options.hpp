// Strict command-line values shared by the commands: a seed is an exact unsigned decimal
// integer in its range (no "-1" wrapping to 2^64-1, no 2^32 truncated to 0), a number is
// finite (CLI::Range lets "nan" through, since nan compares false with both bounds).
#pragma once

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

namespace dvs::app {

/// Parses an unsigned decimal integer <= max exactly; returns "" or what is wrong.
inline std::string parseUnsigned(const std::string& s, std::uint64_t max, std::uint64_t& out) {
  if (s.empty() || s.size() > 20 || s.find_first_not_of("0123456789") != std::string::npos)
    return "'" + s + "' is not an unsigned decimal integer";
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), nullptr, 10);
  if (errno == ERANGE || v > max) return "'" + s + "' is out of range (0.." + std::to_string(max) + ")";
  out = v;
  return "";
}

/// --seed-like option: an unsigned decimal integer in [0, max] written to `target`.
template <typename T>
CLI::Option* addSeedOption(CLI::App& app, const std::string& name, T& target, std::uint64_t max,
                           const std::string& help) {
  auto* opt = app.add_option_function<std::string>(
      name,
      [&target, name, max](const std::string& s) {
        std::uint64_t v = 0;
        if (const std::string e = parseUnsigned(s, max, v); !e.empty()) throw CLI::ValidationError(name, e);
        target = static_cast<T>(v);
      },
      help + " (0.." + std::to_string(max) + ")");
  return opt;
}

/// A finite number (rejects nan, inf); combine with CLI::Range: `->check(Finite & CLI::Range(a, b))`.
inline const CLI::Validator Finite(
    [](std::string& s) -> std::string {
      char* end = nullptr;
      const double x = std::strtod(s.c_str(), &end);
      if (end == s.c_str() || *end != '\0') return "'" + s + "' is not a number";
      if (!std::isfinite(x)) return "'" + s + "' is not a finite number";
      return "";
    },
    "FINITE");

}  // namespace dvs::app
