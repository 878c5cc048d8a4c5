// dvs learn: the staged learning of section III from a dataset file.
#include <cstdio>
#include <iostream>
#include <optional>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "dvs/formats.hpp"
#include "options.hpp"
#include "report.hpp"
#include "dvs/learn.hpp"
#include "dvs/net.hpp"
#include "plugins.hpp"

namespace dvs::app {

std::function<void(const LearnProgress&)> learnProgressOnStderr() {
  const bool bar = stderrIsTerminal();
  return [bar](const LearnProgress& p) {
    if (p.message.empty()) {
      if (!bar) return;
      std::fprintf(stderr, "\r  %-10s iteration %5d  cost %.6g   ", p.stage.c_str(), p.iteration, p.cost);
      std::fflush(stderr);
      return;
    }
    if (bar) std::fprintf(stderr, "\r%-60s\r", "");
    std::fprintf(stderr, "%s\n", p.message.c_str());
  };
}

}  // namespace dvs::app

namespace {

/// Trains one of the paper's neural baselines and writes it ("durablevs-net/1").
int learnNet(const dvs::Dataset& d, const std::string& data_path, const std::string& out, const std::string& method,
             std::uint64_t seed, bool quiet) {
#if DVS_TORCH_ENABLED
  dvs::NetOptions no;
  no.method = method;
  no.seed = seed;
  no.verbose = !quiet;
  dvs::NetSummary s;
  const dvs::PixelNet net = dvs::app::trainNetWithTorch(d, no, &s);
  nlohmann::json search = nlohmann::json::array();
  for (const auto& e : s.search)
    search.push_back({{"learning_rate", e.learning_rate},
                      {"weight_decay", e.weight_decay},
                      {"best_step", e.best_step},
                      {"validation_px", e.validation_px}});
  nlohmann::json extra;
  extra["learned"] = {{"method", method},
                      {"seed", seed},
                      {"dataset", data_path},
                      {"samples", s.train_samples},
                      {"validation_samples", s.validation_samples},
                      {"learning_rate", s.chosen.learning_rate},
                      {"weight_decay", s.chosen.weight_decay},
                      {"steps", s.chosen.best_step},
                      {"search", search},
                      {"train_mean_px", s.train_mean_px},
                      {"seconds", s.seconds}};
  dvs::writeNet(out, net, extra.dump());
  if (!quiet)
    std::cerr << "trained " << method << " " << out << " from " << s.train_samples << " samples in " << s.seconds
              << " s: learning rate " << s.chosen.learning_rate << ", weight decay " << s.chosen.weight_decay << ", "
              << s.chosen.best_step << " steps (validation " << s.chosen.validation_px << " px on "
              << s.validation_samples << " samples); training error " << s.train_mean_px << " px (mean)\n";
  return 0;
#else
  (void)d, (void)data_path, (void)out, (void)seed, (void)quiet;
  throw std::runtime_error("--method " + method + " needs the torch plugin (libtorch), which this dvs was built without");
#endif
}

struct LearnArgs {
  std::string data, out, method = "dvs", start;
  dvs::LearnOptions o;
  double focal = 0;
  std::string lens = "auto";
  double axis_tolerance_deg = 0.2;
  bool no_camera_prior = false;
  bool quiet = false;
};

dvs::app::CommandRegistrar learn_command("learn", "Learn a model (kinematics, structure, cameras) from a dataset, no calibration needed",
                               [](CLI::App& app) {
  auto a = std::make_shared<LearnArgs>();
  app.add_option("--data", a->data, "dataset (durablevs-dataset/1, JSON Lines)")->required();
  app.add_option("--out", a->out, "model file to write (durablevs-model/1, or /2 with lens distortion; durablevs-net/1 for nn1..nn4)")->required();
  app.add_option("--method", a->method, "dvs (stages A, B, C) | nofull (A, B) | onlyfull (C alone) | nn1 | nn2 | nn3 | nn4 (the paper's "
                 "neural baselines: a network file, durablevs-net/1)")
      ->capture_default_str()
      ->check(CLI::IsMember({"dvs", "nofull", "onlyfull", "nn1", "nn2", "nn3", "nn4"}));
  dvs::app::addSeedOption(app, "--seed", a->o.seed, UINT64_MAX, "random seed (default 1)");
  app.add_option("--focal-hint", a->focal, "optional focal length hint in pixels (all cameras)")
      ->check(dvs::app::Finite & CLI::PositiveNumber);
  app.add_option("--huber", a->o.huber_px, "robust loss threshold (px)")
      ->capture_default_str()
      ->check(dvs::app::Finite & CLI::PositiveNumber);
  app.add_option("--max-iterations", a->o.max_iterations, "iteration budget per stage (x5 evaluations)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  app.add_option("--lens", a->lens,
                 "lens distortion (Brown-Conrady k1, k2, p1, p2): auto fits it for the cameras whose pinhole residuals "
                 "show its pattern, on for every camera, off never")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_option("--axis-tolerance", a->axis_tolerance_deg,
                 "degrees: consecutive joint axes that the fit places within 3 times this of parallel or "
                 "perpendicular (and meeting) are drawn toward that design by a prior of this spread; 0: every axis "
                 "as the data alone place it")
      ->capture_default_str()
      ->check(dvs::app::Finite & CLI::Range(0.0, 10.0));
  app.add_flag("--no-camera-prior", a->no_camera_prior,
               "fit every camera's intrinsics as the data alone place them; by default the final fit draws them "
               "toward how cameras are made (square pixels to 1%, the principal point at the image centre to 3% of "
               "the width, a lens's tangential distortion to 0.01): leave that out for a camera that is not so, e.g. "
               "an image cropped off its centre");
  app.add_option("--start", a->start,
                 "a model of the same arm, cameras and features to fit from, instead of the starts made from the "
                 "detections: a model learned before (a warm start), or a synthetic dataset's true model (dvs synth "
                 "--truth-out: how far the data alone take the fit). The model keeps its gauge; no other start is "
                 "tried");
  app.add_flag("--quiet,-q", a->quiet, "no progress or summaries");
  return [a]() {
    dvs::parseLens(a->lens, &a->o.lens);  // checked by CLI11 above
    a->o.axis_tolerance_rad = dvs::degToRad(a->axis_tolerance_deg);
    if (a->no_camera_prior)
      a->o.camera_aspect_tolerance = a->o.camera_principal_tolerance = a->o.lens_tangential_tolerance = 0;
    dvs::checkOutputPath(a->out, a->start.empty() ? std::vector<std::string>{a->data}
                                                  : std::vector<std::string>{a->data, a->start});
    if (!a->start.empty() && dvs::isNetMethod(a->method))
      throw std::invalid_argument("--start is a model to fit from: --method " + a->method + " trains a network");
    const dvs::Dataset d = dvs::readDataset(a->data);
    if (dvs::isNetMethod(a->method)) return learnNet(d, a->data, a->out, a->method, a->o.seed, a->quiet);
    const std::optional<dvs::Model> start =
        a->start.empty() ? std::nullopt : std::optional<dvs::Model>(dvs::readModel(a->start));
    dvs::parseLearnMethod(a->method, &a->o.method);  // checked by CLI11 above
    if (a->focal > 0) a->o.focal_hint = a->focal;
    if (!a->quiet) a->o.progress = dvs::app::learnProgressOnStderr();
    dvs::LearnSummary s;
    dvs::Model m;
    try {
      m = start ? dvs::learnFrom(*start, d, a->o, &s) : dvs::learn(d, a->o, &s);
    } catch (const std::invalid_argument& e) {
      if (!start) throw;
      throw std::invalid_argument("--start " + a->start + ": " + e.what());
    }
    nlohmann::json extra;
    extra["learned"] = {{"method", dvs::toString(a->o.method)},
                        {"seed", a->o.seed},
                        {"dataset", a->data},
                        {"samples", d.samples.size()},
                        {"observations", s.observations},
                        {"rejected", s.rejected},
                        {"train_mean_px", s.train_mean_px},
                        {"noise_px", s.noise_px},
                        {"starts_tried", s.starts_tried},
                        {"expected_ratio", dvs::app::jsonNumber(s.expected_ratio)},
                        {"samples_for_105", s.samples_for_105},
                        {"axes", s.axes},
                        {"camera_prior",
                         {{"aspect", a->o.camera_aspect_tolerance},
                          {"principal", a->o.camera_principal_tolerance},
                          {"tangential", a->o.lens_tangential_tolerance}}},
                        {"seconds", s.seconds},
                        {"warnings", s.warnings}};
    // each camera's own forecast (null: no detections to forecast), which dvs eval shows per camera
    if (!s.camera_expected_ratio.empty())
      extra["learned"]["camera_expected_ratio"] = dvs::app::jsonNumbers(s.camera_expected_ratio);
    // features training could not place: dvs eval reports them apart
    if (!s.unplaced_features.empty()) extra["unplaced_features"] = s.unplaced_features;
    if (start) extra["learned"]["start"] = a->start;
    extra["gauge"] = start ? "that of the start model, " + a->start
                           : "world = frame of the reference camera; features have unit RMS radius; joint 1 theta/d "
                             "and the last DH link are zero";
    for (const auto& st : s.stages)
      extra["learned"]["stages"].push_back({{"name", st.name},
                                            {"cost_before", st.cost_before},
                                            {"cost_after", st.cost_after},
                                            {"iterations", st.iterations},
                                            {"seconds", st.seconds}});
    dvs::writeModel(a->out, m, extra.dump());
    if (!a->quiet)
      std::cerr << "learned " << a->out << " from " << d.samples.size() << " samples in " << s.seconds << " s: "
                << "training error " << s.train_mean_px << " px (mean), " << s.rejected << " of " << s.observations
                << " observations rejected as outliers (in " << s.rejected_samples.size() << " samples)"
                << (s.distorted_cameras.empty() ? std::string()
                                                : "; lens distortion fitted for " +
                                                      std::to_string(s.distorted_cameras.size()) + " camera(s)")
                << "\n";
    return 0;
  };
});

}  // namespace
