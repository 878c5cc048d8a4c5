// Table III's timings (dvs bench), shared by `dvs bench` and the paper report of `dvs run`.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace dvs::app {

struct BenchRow {
  const char* key;
  const char* label;
  double paper_seconds;   ///< the paper's PyTorch figure (Table III), < 0 when not given
  double target_seconds;  ///< issue 2's target, < 0 when none
};

/// A duration for a person: "12.3 ns", "4.56 us", "7.89 ms", "1.23 s".
std::string humanSeconds(double s);

/// Every query dvs bench times, in the table's order.
const std::vector<BenchRow>& benchRows();

/// Measures the queries (seconds per query, keys of benchRows(); a query whose plugin is not
/// built is absent). `quick`: fewer, shorter repetitions. `talk`: progress on stderr.
nlohmann::json measureBench(bool quick, std::uint64_t seed, bool talk);

}  // namespace dvs::app
