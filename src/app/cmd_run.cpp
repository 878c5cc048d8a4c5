// dvs run SCENARIO [--out DIR] [--world auto|mujoco|model] [--quiet]: the scenario runner.
// The experiment itself is dvs::runScenario (src/dvs/runner.hpp); this command picks the world
// and controllers this dvs was built with, draws progress, and writes DIR/summary.json,
// DIR/trials.csv and DIR/report.html (atomically).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "commands.hpp"
#include "dvs/formats.hpp"
#include "dvs/paper.hpp"
#include "dvs/runner.hpp"
#include "paper_report.hpp"
#include "plugins.hpp"
#include "progress.hpp"
#include "report.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace dvs::app {
namespace {

json variantJson(const VariantResult& v) {
  json rounds = json::array();  // collect.up_to: the samples of each round, their forecast, what it asked for
  for (const CollectRound& r : v.collect_rounds)
    rounds.push_back(
        {{"samples", r.samples}, {"expected_ratio", jsonNumber(r.expected_ratio)}, {"samples_for_105", r.samples_for_105}});
  json jc = json::object();
  for (const ControllerStats& s : v.stats) {
    json reasons = json::object();
    for (const auto& [why, n] : s.reasons) reasons[toString(why.first, why.second)] = n;
    jc[s.name] = {{"trials", s.trials},
                  {"converged", s.converged},
                  {"success_rate", s.success_rate},
                  {"median_final_px", jsonNumber(s.median_final_px)},
                  {"mean_final_px", jsonNumber(s.mean_final_px)},
                  {"median_steps", jsonNumber(s.median_steps)},
                  {"control_step_us", jsonNumber(s.control_us_mean)},
                  {"stop_reasons", reasons}};
  }
  json jstages = json::array();
  for (const StageSummary& s : v.learn.stages)
    jstages.push_back({{"name", s.name}, {"cost_before", s.cost_before}, {"cost_after", s.cost_after},
                       {"rms_px_after", s.rms_px_after}, {"iterations", s.iterations}, {"seconds", s.seconds}});
  json jchanges = json::array();
  for (const ChangeResult& c : v.changes)
    jchanges.push_back({{"kind", toString(c.kinds)},
                        {"description", c.description},
                        {"trial", c.trial},
                        {"step", c.step},
                        {"controller", c.controller},
                        {"detected_after_frames", c.detected_after_frames < 0 ? json(nullptr) : json(c.detected_after_frames)},
                        {"expected_module", toString(c.expected_module)},
                        {"module_first", jsonModule(c.module_first)},
                        {"module", jsonModule(c.module)},
                        {"right_module_first", c.module_first == c.expected_module},
                        {"refits", c.refits},
                        {"escalations", c.escalations},
                        {"samples_used", c.samples_used},
                        {"refit_s", c.refit_seconds},
                        {"stopped", toString(c.stopped)},
                        {"outcome", c.outcomeText()},
                        {"trials_after", c.trials_after},
                        {"converged_after", c.converged_after},
                        {"heldout_samples", c.heldout},
                        {"floor_px", jsonNumber(c.floor_px)},
                        {"stale_px", jsonNumber(c.stale_px)},
                        {"after_px", jsonNumber(c.after_px)},
                        {"ratio_after", jsonNumber(c.ratioAfter())},
                        {"forecast_ratio", jsonNumber(c.forecast_ratio)},
                        {"prior_scale", c.prior_scale}});
  json jdurable = json::array();
  for (const DurableEvent& e : v.durable_log.events)
    jdurable.push_back({{"frame", e.frame},
                        {"trial", e.trial},
                        {"what", toString(e.what)},
                        {"module", jsonModule(e.module)},
                        {"cameras", e.cameras},
                        {"samples", e.samples},
                        {"seconds", e.seconds},
                        {"before_px", jsonNumber(e.before_px)},
                        {"after_px", jsonNumber(e.after_px)},
                        {"forecast_ratio", jsonNumber(e.forecast_ratio)},
                        {"prior_scale", e.prior_scale},
                        {"detail", e.detail}});
  return {{"name", v.name},
          {"robot", v.robot},
          {"changes", jchanges},
          {"durable", {{"controller", v.durable_controller}, {"events", jdurable}}},
          {"world", v.backend},
          {"seed", v.seed},
          {"events", v.events},
          {"calibration", v.calibration},
          {"controllers", jc},
          {"learning",
           {{"method", toString(v.method)},
            {"ok", v.learned_ok},
            {"error", v.learn_error},
            {"samples", v.samples},
            {"observations", v.learn.observations},
            {"rejected", v.learn.rejected},
            {"train_mean_px", v.learn.train_mean_px},
            {"noise_px", v.learn.noise_px},
            {"expected_ratio", jsonNumber(v.learn.expected_ratio)},
            {"camera_expected_ratio", jsonNumbers(v.learn.camera_expected_ratio)},  // null: none
            {"collect_rounds", rounds},
            {"test_samples", v.test_samples},
            {"test_mean_px", jsonNumber(v.test_mean_px)},
            {"test_median_px", jsonNumber(v.test_median_px)},
            {"stages", jstages},
            {"warnings", v.learn.warnings}}},
          {"timings", {{"collect_s", v.collect_seconds}, {"learn_s", v.learn_seconds}, {"servo_s", v.servo_seconds}}}};
}

std::string trialsCsv(const RunResult& r) {
  std::ostringstream csv;
  csv << "variant,controller,trial,step,error_px,matched,converged,stop_reason\n";
  for (const VariantResult& v : r.variants)
    for (const TrialResult& t : v.trials)
      for (std::size_t i = 0; i < std::max<std::size_t>(1, t.error_px.size()); ++i) {
        const double e = i < t.error_px.size() ? t.error_px[i] : std::nan("");
        csv << v.name << "," << t.controller << "," << t.trial << "," << i << ",";
        if (std::isfinite(e)) csv << e;
        csv << "," << (i < t.matched.size() ? t.matched[i] : 0) << "," << (t.converged ? 1 : 0) << ","
            << toString(t.stop_reason, t.stop_detail) << "\n";
      }
  return csv.str();
}

json summaryJson(const RunResult& r) {
  json jvariants = json::array();
  for (const VariantResult& v : r.variants) jvariants.push_back(variantJson(v));
  json summary = {{"format", "durablevs-run/1"}, {"scenario", r.scenario}, {"file", r.file},     {"seed", r.seed},
                  {"world", r.backend},          {"seconds", r.seconds},   {"variants", jvariants}};
  // Per controller at the top level: plain names with one variant, "variant/controller" else.
  json top = json::object();
  for (const json& v : jvariants)
    for (auto it = v["controllers"].begin(); it != v["controllers"].end(); ++it)
      top[jvariants.size() == 1 ? it.key() : v["name"].get<std::string>() + "/" + it.key()] = it.value();
  summary["controllers"] = top;
  // Every change of the world during the task, over the variants (issue 8's `changes`).
  json changes = json::array();
  for (const json& v : jvariants)
    for (json c : v["changes"]) {
      c["variant"] = v["name"];
      changes.push_back(c);
    }
  summary["changes"] = changes;
  return summary;
}

/// Progress on stderr: lines for the phases, the progress bar for the trials.
void drawProgress(const RunProgress& p, ProgressBar& bar) {
  using P = RunProgress::Phase;
  if (p.phase == P::Trial) {
    bar.draw("servo", p.done, p.total, p.message);
    if (p.done == p.total) bar.finish();
    return;
  }
  bar.finish();
  if (p.phase == P::Variant) std::cerr << (p.message.rfind("event:", 0) == 0 ? "  " : "dvs run: ") << p.message << "\n";
  else if (p.phase == P::VariantDone) std::cerr << p.message;
  else std::cerr << "  " << p.message << "\n";
}

// The run is computed in memory, then its files are built in DIR.tmp.PID beside DIR and moved
// into place at the end: an interrupted or failed run leaves DIR as it was (SIGINT or SIGTERM
// remove the temporary folder; one left by a SIGKILL is removed by the next run into DIR).
int runCommand(const std::string& path, const std::string& out_dir, const std::string& backend, bool quiet) {
  const Scenario sc = loadScenario(path);
  RunOptions o;
  o.controllers = appControllers();
  o.make_world = appWorldFactory(backend, quiet);
  auto bar = std::make_shared<ProgressBar>(!quiet && stderrIsTerminal());
  if (!quiet) o.progress = [bar](const RunProgress& p) { drawProgress(p, *bar); };
  const RunResult r = runScenario(sc, o);

  ScopedTemporary stage(temporaryPathFor(out_dir));
  removeStaleTemporaries(stage.path().substr(0, stage.path().rfind('.') + 1));
  fs::create_directories(stage.path());
  const fs::path dir(stage.path());
  std::set<std::string> models;
  for (const VariantResult& v : r.variants)
    if (v.learned_ok) {
      models.insert("model_" + v.name + ".json");
      writeModel((dir / ("model_" + v.name + ".json")).string(), v.learned);
    }
  const std::string scratch = (dir / ".work").string();
  fs::create_directories(scratch);
  writeFileAtomic((dir / "summary.json").string(), summaryJson(r).dump(2) + "\n");
  writeFileAtomic((dir / "trials.csv").string(), trialsCsv(r));
  writeFileAtomic((dir / "report.html").string(), renderReportHtml(r, scratch));
  fs::remove_all(scratch);
  stage.publishInto(out_dir);
  // the models of variants this run does not have belong to an earlier run: not kept beside it
  for (const fs::directory_entry& e : fs::directory_iterator(out_dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("model_", 0) == 0 && n.size() > 11 && n.compare(n.size() - 5, 5, ".json") == 0 && !models.count(n))
      fs::remove(e.path());
  }
  if (!quiet) std::cerr << "dvs run: wrote " << out_dir << "/{summary.json,trials.csv,report.html} in " << r.seconds << " s\n";
  return 0;
}

CommandRegistrar run_command("run",
                     "Run a scenario: collect, learn, evaluate, servo with several controllers, and write "
                     "summary.json, trials.csv and report.html",
                     [](CLI::App& sub) {
                       auto path = std::make_shared<std::string>();
                       auto out = std::make_shared<std::string>();
                       auto backend = std::make_shared<std::string>("auto");
                       auto quiet = std::make_shared<bool>(false);
                       sub.add_option("scenario", *path, "scenario file (scenarios/*.yaml)")->required();
                       sub.add_option("--out", *out, "output folder (default: runs/ and the scenario file's name without .yaml)");
                       sub.add_option("--world", *backend, "world: auto (MuJoCo if built), mujoco, model")
                           ->check(CLI::IsMember({"auto", "mujoco", "model"}));
                       sub.add_flag("--quiet,-q", *quiet, "no progress output");
                       return [=]() {
                         std::string dir = *out;
                         if (dir.empty()) dir = (fs::path("runs") / fs::path(*path).stem()).string();
                         checkOutputFolder(dir, {*path});
                         if (isPaperScenario(*path))  // Table II, Table III, Fig. 3 (paper_report.hpp)
                           return runPaper(*path, dir, *backend, *quiet, [=](const std::string& p, const std::string& o) {
                             return runCommand(p, o, *backend, *quiet);
                           });
                         return runCommand(*path, dir, *backend, *quiet);
                       };
                     });

}  // namespace
}  // namespace dvs::app
