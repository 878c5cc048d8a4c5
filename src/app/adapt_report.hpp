// The online-adaptation experiment's results (dvs::runAdaptation, the paper's Fig. 3a-c) for a
// person and for tools: curves of the ratio to the noise floor against the new samples, with
// their spread over seeds, as JSON, a gnuplot figure and an HTML section. Used by `dvs adapt`
// and by the paper report.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "dvs/adaptation.hpp"

namespace dvs::app {

/// Per robot, change and sample count: seeds, mean, min and max ratio to the floor (over the
/// seeds that have a model), mean refit time.
nlohmann::json adaptationCurves(const AdaptationResult& r);

/// Every refit from new samples that gave no model: robot, change, sampling, new_samples, seed
/// and why (the refit's refusal), in the rows' order. Empty when every refit gave one.
nlohmann::json adaptationFailures(const AdaptationResult& r);

/// An HTML section: one panel per change (mean ratio against new samples, one curve per robot,
/// min-max bars over seeds, log y, the floor and the targets dashed) and the table.
/// `scratch_dir` (must exist) holds gnuplot's files; without gnuplot the table alone.
std::string adaptationHtml(const AdaptationResult& r, const AdaptationOptions& o, const std::string& scratch_dir);

}  // namespace dvs::app
