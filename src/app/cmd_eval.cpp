// dvs eval: reconstruction error of a model on a dataset.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "dvs/evaluate.hpp"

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

dvs::app::CommandRegistrar reg("eval", "Pixel error (mean, median, RMS) of a model on a dataset, overall and per camera",
                               [](CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  app.add_option("--model", a->model, "model file")->required();
  app.add_option("--data", a->data, "dataset")->required();
  app.add_flag("--json", a->json, "print one JSON object");
  app.add_flag("--per-feature", a->per_feature, "also break the error down per feature");
  return [a]() {
    const dvs::Model m = dvs::readModel(a->model);
    const dvs::Dataset d = dvs::readDataset(a->data);
    dvs::checkCompatible(m, d, a->model, a->data);
    const dvs::Evaluation ev = dvs::evaluate(m, d);
    if (a->json) {
      nlohmann::json j;
      j["overall"] = statsJson(ev.overall);
      for (int c = 0; c < m.numCameras(); ++c) {
        auto s = statsJson(ev.per_camera[c]);
        s["name"] = m.cameras[c].name;
        j["cameras"].push_back(s);
      }
      if (a->per_feature)
        for (const auto& s : ev.per_feature) j["features"].push_back(statsJson(s));
      std::cout << j.dump(1) << "\n";
    } else {
      std::printf("%-12s %8s %10s %10s %10s\n", "camera", "obs", "mean px", "median px", "rms px");
      for (int c = 0; c < m.numCameras(); ++c) {
        const auto& s = ev.per_camera[c];
        std::printf("%-12s %8zu %10.4f %10.4f %10.4f\n", m.cameras[c].name.c_str(), s.count, s.mean, s.median, s.rms);
      }
      std::printf("%-12s %8zu %10.4f %10.4f %10.4f\n", "all", ev.overall.count, ev.overall.mean, ev.overall.median,
                  ev.overall.rms);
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
