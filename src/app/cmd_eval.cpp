// dvs eval: reconstruction error of a model on a dataset.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/net.hpp"

namespace {

nlohmann::json statsJson(const dvs::ErrorStats& s) {
  return {{"count", s.count}, {"mean", s.mean}, {"median", s.median}, {"rms", s.rms}, {"max", s.max},
          {"behind_camera", s.behind}};
}

struct EvalArgs {
  std::string model, data;
  bool json = false;
  bool per_feature = false;
};

dvs::app::CommandRegistrar eval_command("eval", "Pixel error (mean, median, RMS) of a model on a dataset, overall and per camera, beside the error its learner forecast",
                               [](CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  app.add_option("--model", a->model, "model file (durablevs-model/1 or /2) or trained network (durablevs-net/1)")->required();
  app.add_option("--data", a->data, "dataset")->required();
  app.add_flag("--json", a->json, "print one JSON object");
  app.add_flag("--per-feature", a->per_feature, "also break the error down per feature");
  return [a]() {
    dvs::Dataset d = dvs::readDataset(a->data);
    dvs::Evaluation ev;
    std::vector<std::string> names;
    std::vector<int> unplaced;
    dvs::ErrorStats ev_apart;
    std::vector<dvs::RadialProfile> radial;  // a model's residuals against the distance from the principal point
    dvs::LearnedForecast forecast;  // what dvs learn forecast for new samples
    if (dvs::jsonFileFormat(a->model) == "durablevs-net/1") {
      const dvs::PixelNet net = dvs::readNet(a->model);
      dvs::checkCompatible(net, d, a->model, a->data);
      ev = dvs::evaluateNet(net, d);
    } else {
      const dvs::Model m = dvs::readModel(a->model);
      dvs::checkCompatible(m, d, a->model, a->data);
      // features training could not place predict nothing: judged apart, not in the figures
      unplaced = dvs::readUnplacedFeatures(a->model);
      dvs::Dataset apart;
      d = dvs::withoutFeatures(d, unplaced, &apart);
      ev = dvs::evaluate(m, d);
      ev_apart = dvs::evaluate(m, apart).overall;
      radial = dvs::radialProfiles(m, d);
      forecast = dvs::readLearnedForecast(a->model);
    }
    // measured far above what the training data forecast, and above the model's error on them:
    // these detections are not like them
    const bool unlike = forecast.known() && ev.overall.count > 0 && ev.overall.mean > 1.5 * forecast.usualPx();
    for (const dvs::CameraInfo& c : d.cameras) names.push_back(c.name);
    const int cameras = d.numCameras();
    if (a->json) {
      nlohmann::json j;
      j["overall"] = statsJson(ev.overall);
      if (!unplaced.empty()) j["unplaced_features"] = {{"features", unplaced}, {"stats", statsJson(ev_apart)}};
      if (forecast.known())
        j["forecast"] = {{"mean_px", forecast.meanPx()},
                         {"ratio", forecast.expected_ratio},
                         {"noise_px", forecast.noise_px},
                         {"train_mean_px", std::isfinite(forecast.train_mean_px) ? nlohmann::json(forecast.train_mean_px)
                                                                                 : nlohmann::json(nullptr)},
                         {"far_above", unlike}};
      for (int c = 0; c < cameras; ++c) {
        auto s = statsJson(ev.per_camera[c]);
        s["name"] = names[c];
        if (std::isfinite(forecast.cameraMeanPx(c))) s["forecast_mean_px"] = forecast.cameraMeanPx(c);
        j["cameras"].push_back(s);
      }
      if (a->per_feature)
        for (const auto& s : ev.per_feature) j["features"].push_back(statsJson(s));
      for (std::size_t c = 0; c < radial.size(); ++c) {
        nlohmann::json bins = nlohmann::json::array();
        for (const auto& b : radial[c].bins)
          bins.push_back({{"from_px", b.from_px}, {"to_px", b.to_px}, {"count", b.count}, {"radial_px", b.radial_px},
                          {"sem_px", b.sem_px}});
        j["cameras"][c]["radial"] = {{"bins", bins}, {"lens_like", radial[c].lens_like}};
      }
      std::cout << j.dump(1) << "\n";
    } else {
      // the forecast beside the mean, per camera, when the model file has one
      const bool per_camera_forecast = forecast.known() && forecast.camera_expected_ratio.size() == static_cast<std::size_t>(cameras);
      const auto forecastCell = [](double px) {
        char b[32];
        if (std::isfinite(px))
          std::snprintf(b, sizeof b, " %11.4f", px);
        else
          std::snprintf(b, sizeof b, " %11s", "-");
        return std::string(b);
      };
      std::printf("%-12s %8s %10s %10s %10s%s\n", "camera", "obs", "mean px", "median px", "rms px",
                  per_camera_forecast ? " forecast px" : "");
      for (int c = 0; c < cameras; ++c) {
        const auto& s = ev.per_camera[c];
        std::printf("%-12s %8zu %10.4f %10.4f %10.4f%s\n", names[c].c_str(), s.count, s.mean, s.median, s.rms,
                    per_camera_forecast ? forecastCell(forecast.cameraMeanPx(c)).c_str() : "");
      }
      std::printf("%-12s %8zu %10.4f %10.4f %10.4f%s\n", "all", ev.overall.count, ev.overall.mean, ev.overall.median,
                  ev.overall.rms, per_camera_forecast ? forecastCell(forecast.meanPx()).c_str() : "");
      if (forecast.known()) {
        std::printf("forecast by training: %.4f px (%.3fx its detections' noise, sigma %.4f px per axis)\n",
                    forecast.meanPx(), forecast.expected_ratio, forecast.noise_px);
        if (forecast.usualPx() > forecast.meanPx())
          std::printf("its error on its own training detections: %.4f px (mean), above that forecast, is its usual "
                      "error here: the model lacks something its data hold everywhere (a lens?), or the noise level "
                      "read from them is low (a few detections per view, as of one tag)\n",
                      forecast.train_mean_px);
        if (unlike)
          std::printf("the error here is %.1fx that %s: these detections are not like the training data's (a "
                      "changed world, noisier detections, or configurations far from those trained on)\n",
                      ev.overall.mean / forecast.usualPx(),
                      forecast.usualPx() > forecast.meanPx() ? "training error" : "forecast");
      }
      if (!unplaced.empty()) {
        std::string list;
        for (int f : unplaced) list += (list.empty() ? "" : ", ") + std::to_string(f);
        std::printf("not counted: %zu observations of feature(s) %s, which training could not place (mean %.4f px)\n",
                    ev_apart.count, list.c_str(), ev_apart.mean);
      }
      // a lens the model lacks: the residuals bend with the distance from the principal point
      // (not said when the error is far above the forecast: any misfit bends them then)
      for (std::size_t c = 0; c < radial.size(); ++c) {
        if (!radial[c].lens_like || unlike) continue;
        std::printf("%s: the residuals have a radial pattern (mean outward residual by distance from the principal "
                    "point:",
                    names[c].c_str());
        for (const auto& b : radial[c].bins)
          std::printf(" %.0f-%.0f px %+.2f", b.from_px, b.to_px, b.radial_px);
        std::printf("); a lens distortion the model lacks? learn with --lens on\n");
      }
      if (a->per_feature)
        for (std::size_t j = 0; j < ev.per_feature.size(); ++j) {
          const auto& s = ev.per_feature[j];
          std::printf("feature %-4zu %8zu %10.4f %10.4f %10.4f\n", j, s.count, s.mean, s.median, s.rms);
        }
    }
    return 0;
  };
});

}  // namespace
