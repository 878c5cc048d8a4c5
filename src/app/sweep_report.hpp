// dvs sweep's outputs beside sweep.csv: summary.json's groups and the HTML report (tables and a
// strip plot of every dataset's ratio to the noise floor).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "dvs/sweep.hpp"

namespace dvs::app {

/// summary.json: the counts, one entry per setup (over robots and noise levels) and per
/// (setup, robot, noise level), with mean and max ratio, how many are above 1.10x, the worst
/// dataset, and every refusal with its reason.
nlohmann::json sweepSummary(const SweepResult& r, const SweepOptions& o);

/// The report's body from the rows and their sweepSummary(); `dir` (must exist) is gnuplot's
/// scratch folder.
std::string sweepHtml(const SweepResult& r, const SweepOptions& o, const nlohmann::json& summary,
                      const std::string& dir);

/// A sweep against a baseline (dvs::compareSweeps): summary.json's "baseline", the report's
/// section, and one line per setup for a person ("tag, 1 camera: 17 of 72 changed, ...").
nlohmann::json comparisonJson(const SweepComparison& c, const std::string& baseline);
std::string comparisonHtml(const SweepComparison& c, const std::string& baseline);
std::string deltaText(const SweepDelta& d);

}  // namespace dvs::app
