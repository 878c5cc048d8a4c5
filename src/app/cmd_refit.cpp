// dvs refit: online re-learning of one module of a model from a few new samples.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "dvs/evaluate.hpp"
#include "dvs/experiment.hpp"
#include "dvs/refit.hpp"

namespace {

// The part of d that model m can predict (its cameras and features).
dvs::Dataset knownPart(const dvs::Dataset& d, const dvs::Model& m) {
  dvs::Dataset out = d;
  out.features = std::min(d.features, m.numFeatures());
  out.cameras.resize(static_cast<std::size_t>(std::min(d.numCameras(), m.numCameras())));
  out.squares.clear();
  for (const dvs::Square& q : d.squares)
    if (*std::max_element(q.begin(), q.end()) < out.features) out.squares.push_back(q);
  for (dvs::Sample& s : out.samples) {
    std::vector<dvs::Observation> keep;
    for (const dvs::Observation& o : s.obs)
      if (o.camera < m.numCameras() && o.feature < m.numFeatures()) keep.push_back(o);
    s.obs = keep;
  }
  return out;
}

// The samples the model was learned from, as `dvs learn` recorded them (learned.dataset), when
// that file can be found: as written, else beside the model. Empty otherwise.
std::string trainingDataset(const std::string& model_path) {
  std::ifstream in(model_path);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("learned") || !j["learned"].is_object()) return "";
  const nlohmann::json& l = j["learned"];
  if (!l.contains("dataset") || !l["dataset"].is_string()) return "";
  const std::filesystem::path p = l["dataset"].get<std::string>();
  std::error_code ec;
  if (std::filesystem::is_regular_file(p, ec)) return p.string();
  const std::filesystem::path beside = std::filesystem::path(model_path).parent_path() / p;
  if (p.is_relative() && std::filesystem::is_regular_file(beside, ec)) return beside.string();
  return "";
}

struct RefitArgs {
  std::string model, data, out, forecast_at;
  std::vector<std::string> cameras;
  bool structure = false, kinematics = false, intrinsics = false, quiet = false;
};

dvs::app::CommandRegistrar refit_command(
    "refit",
    "Re-learn only some modules of a model (a bumped camera, a new marker, changed links) from a few new samples",
    [](CLI::App& app) {
      auto a = std::make_shared<RefitArgs>();
      app.add_option("--model", a->model, "the model to update")->required();
      app.add_option("--data", a->data,
                     "new samples, taken after the change; cameras and features beyond the model's are new ones "
                     "(an added camera, a swapped marker) and are learned too")
          ->required();
      app.add_option("--out", a->out, "updated model to write")->required();
      app.add_option("--camera", a->cameras, "re-learn this camera's pose (name or index; repeatable): a bumped camera");
      app.add_flag("--intrinsics", a->intrinsics, "with --camera: also its intrinsics (a new or refocused camera)");
      app.add_flag("--structure", a->structure, "re-learn the features on the end effector (a new marker or tool)");
      app.add_flag("--kinematics", a->kinematics, "re-learn the base and the DH table (changed links)");
      app.add_option("--forecast-at", a->forecast_at,
                     "a dataset whose joint configurations stand for where the robot goes (e.g. the training "
                     "samples): forecast the updated model's error on new samples there, print it, and keep it in "
                     "the model (learned.expected_ratio, as dvs learn does) for dvs servo and dvs eval. Default: "
                     "the samples the model was learned from (its learned.dataset), when that file is found");
      app.add_flag("--quiet,-q", a->quiet, "print nothing");
      return [a]() {
        // where the forecast is made: as asked, else the model's training samples when found
        std::string forecast_at = a->forecast_at, forecast_why;
        if (forecast_at.empty()) {
          forecast_at = trainingDataset(a->model);
          forecast_why = " (the samples the model was learned from)";
        }
        dvs::checkOutputPath(a->out, {a->model, a->data, forecast_at});
        const dvs::Model m = dvs::readModel(a->model);
        const dvs::Dataset d = dvs::readDataset(a->data);
        dvs::RefitModules which;
        which.structure = a->structure;
        which.kinematics = a->kinematics;
        which.intrinsics = a->intrinsics;
        for (const std::string& c : a->cameras) {
          try {
            which.cameras.push_back(dvs::cameraIndex(m, c));
          } catch (const std::invalid_argument& e) {
            throw std::invalid_argument("--camera " + c.substr(0, 80) + ": the model " + a->model + " has " + e.what());
          }
        }
        dvs::LearnOptions o;
        if (!a->quiet) o.progress = dvs::app::learnProgressOnStderr();
        if (d.dof != m.dof())
          throw dvs::FormatError(a->data + ": dof " + std::to_string(d.dof) + " does not match the model's " +
                                 std::to_string(m.dof()) + " (" + a->model + ")");
        const double before = dvs::evaluate(m, knownPart(d, m)).overall.mean;
        // the forecast's configurations, over the model's own forecast (1: not known)
        dvs::RefitForecast where;
        const dvs::LearnedForecast had = dvs::readLearnedForecast(a->model);
        if (!forecast_at.empty()) {
          try {
            const dvs::Dataset at = dvs::readDataset(forecast_at);
            if (at.dof != m.dof())
              throw dvs::FormatError(forecast_at + ": dof " + std::to_string(at.dof) + " does not match the model's " +
                                     std::to_string(m.dof()) + " (" + a->model + ")");
            if (at.samples.empty()) throw dvs::FormatError(forecast_at + ": no samples: no configurations to forecast at");
            for (const dvs::Sample& x : at.samples) where.at.push_back(x.q);
            if (had.expected_ratio >= 1) where.model_ratio = had.expected_ratio;
          } catch (const std::exception& e) {
            if (!a->forecast_at.empty()) throw;  // asked for: an error
            if (!a->quiet)
              std::cerr << "dvs refit: no forecast: the model's training samples " << forecast_at
                        << " cannot be read (" << e.what() << "); give --forecast-at\n";
            forecast_at.clear();
          }
        } else if (!a->quiet) {
          std::cerr << "dvs refit: no forecast of the updated model's error: the model names no training samples "
                       "that can be found; give --forecast-at DATASET (e.g. those samples)\n";
        }
        dvs::LearnSummary s;
        dvs::Model out;
        try {
          out = dvs::refit(m, d, which, o, &s, where);
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument(a->data + ": " + e.what());
        }
        // as for learn: a model that does not explain the data it was fitted to is not written
        if (!std::isfinite(s.train_mean_px) || s.train_mean_px > 5.0)
          throw std::runtime_error("refit: the updated model does not explain the new samples (error " +
                                   std::to_string(before) + " -> " + std::to_string(s.train_mean_px) +
                                   " px, mean); nothing written. Are the samples from this robot and these cameras?");
        // nor one that explains them far worse than the detections' noise (as learn judges its
        // fits): the modules chosen are not those that changed, or not all of them
        const double noise_mean = dvs::forecastMeanPx(had.noise_px, 1.0);
        if (std::isfinite(noise_mean) && s.train_mean_px > dvs::farAboveNoisePx(had.noise_px)) {
          std::vector<std::string> chose, others;
          for (int c : which.cameras)
            chose.push_back("camera " + m.cameras[c].name + (which.intrinsics ? "'s pose and intrinsics" : "'s pose"));
          if (which.structure) chose.push_back("the structure");
          if (which.kinematics) chose.push_back("the kinematics");
          if (!which.kinematics) others.push_back("changed links (--kinematics)");
          if (!which.structure)
            others.push_back("a tool adapter or a changed last link, which the learned model keeps in the structure "
                             "(--structure)");
          if (static_cast<int>(which.cameras.size()) < m.numCameras()) others.push_back("a moved camera (--camera NAME)");
          std::ostringstream why;
          why.precision(3);
          why << "refit: " << (chose.empty() ? std::string("the new modules") : dvs::app::joined(chose, ", "))
              << " do not explain the new samples: error " << before << " -> " << s.train_mean_px << " px (mean), "
              << s.train_mean_px / noise_mean << "x the detections' noise (" << noise_mean << " px mean, the model's "
              << had.noise_px << " px per axis); nothing written. Another module may have changed too";
          if (!others.empty()) why << ": " << dvs::app::joined(others, "; or ");
          why << ". Or the detections are noisier than the model's.";
          throw std::runtime_error(why.str());
        }
        nlohmann::json extra;
        extra["refit"] = {{"from", a->model}, {"dataset", a->data}, {"samples", d.samples.size()},
                          {"error_before_px", before}, {"new_cameras", out.numCameras() - m.numCameras()},
                          {"new_features", out.numFeatures() - m.numFeatures()}, {"error_after_px", s.train_mean_px}, {"rejected", s.rejected}};
        // new features the samples do not place (seen once) are kept as guesses, marked unplaced
        // as learn marks them: dvs eval reports them apart
        std::vector<int> unplaced = dvs::readUnplacedFeatures(a->model);
        unplaced.insert(unplaced.end(), s.unplaced_features.begin(), s.unplaced_features.end());
        if (!unplaced.empty()) extra["unplaced_features"] = unplaced;
        const bool forecast = std::isfinite(s.expected_ratio);
        if (forecast) {
          // as dvs learn keeps its forecast; the noise level is the old model's (the refit does
          // not estimate one)
          nlohmann::json cams = nlohmann::json::array();
          for (double r : s.camera_expected_ratio) cams.push_back(std::isfinite(r) ? nlohmann::json(r) : nlohmann::json(nullptr));
          extra["learned"] = {{"expected_ratio", s.expected_ratio}, {"camera_expected_ratio", cams},
                              {"train_mean_px", s.train_mean_px}, {"forecast_at", forecast_at}};
          if (std::isfinite(had.noise_px)) extra["learned"]["noise_px"] = had.noise_px;
        }
        dvs::writeModel(a->out, out, extra.dump());
        if (!a->quiet) {
          std::cerr << "refit " << a->out << " from " << d.samples.size() << " samples: error on them " << before
                    << " -> " << s.train_mean_px << " px (mean), " << s.rejected << " detections set aside"
                    << (s.unplaced_features.empty() ? std::string()
                                                    : ", " + std::to_string(s.unplaced_features.size()) +
                                                          " new feature(s) it could not place (seen once or from "
                                                          "one viewpoint: marked unplaced)");
          if (s.prior_scale > 1)
            std::cerr << "; the samples make a change larger than a bump likelier: the small-change prior's spreads "
                      << s.prior_scale << "x wider";
          std::cerr << "\n";
        }
        if (!a->quiet && forecast) {
          std::ostringstream line;
          line.precision(4);
          line << "forecast on new samples at the " << where.at.size() << " configurations of " << forecast_at << forecast_why << ": "
               << s.expected_ratio << "x the noise floor (";
          if (had.expected_ratio >= 1) line << "the model's own: " << had.expected_ratio << "x";
          else line << "the model has no forecast of its own: taken as 1x";
          line << "); per camera:";
          for (std::size_t c = 0; c < s.camera_expected_ratio.size(); ++c) {
            line << " " << out.cameras[c].name << " ";
            if (std::isfinite(s.camera_expected_ratio[c])) line << s.camera_expected_ratio[c] << "x";
            else line << "- (sees nothing there)";
          }
          if (s.expected_ratio > 1.2)
            line << "\nwarning: the new samples determine the module poorly: its forecast error on new samples is "
                 << s.expected_ratio << "x the noise floor; more samples of the changed world would lower it";
          std::cerr << line.str() << "\n";
        }
        return 0;
      };
    });

}  // namespace
