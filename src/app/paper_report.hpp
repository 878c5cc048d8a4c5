// dvs run on a paper scenario (a top-level `paper:` section, dvs/paper.hpp): Table II, the
// data-efficiency figure, Table III (dvs bench) and Fig. 3d (a servo scenario), with the
// paper's numbers beside ours, written as DIR/report.html plus a CSV and a JSON per table.
#pragma once

#include <functional>
#include <string>

namespace dvs::app {

/// Runs another scenario file into a folder (the scenario runner); returns its exit code.
using ScenarioRunner = std::function<int(const std::string& scenario, const std::string& out_dir)>;

/// Runs the paper scenario `path` into `out_dir`: DIR/table2.{csv,json} (columns
/// environment,samples,method,seed,test_mean_px,floor_px), DIR/efficiency.{csv,json},
/// DIR/table3.{csv,json}, DIR/fig3d.{csv,json} (+ DIR/fig3d/ from `run_scenario`), and
/// DIR/report.html, all atomically. `backend`: auto | mujoco | model. Progress on stderr
/// unless `quiet`. Returns the exit code; throws FormatError on a bad scenario.
int runPaper(const std::string& path, const std::string& out_dir, const std::string& backend, bool quiet,
             const ScenarioRunner& run_scenario);

}  // namespace dvs::app
