// dvs infer: joints from image for every sample of a dataset.
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "dvs/infer.hpp"

namespace {

struct InferArgs {
  std::string model, data, out, start = "mean";
};

dvs::app::CommandRegistrar infer_command("infer", "Infer the joints from the detections of every sample (joints from image)",
                               [](CLI::App& app) {
  auto a = std::make_shared<InferArgs>();
  app.add_option("--model", a->model, "model file")->required();
  app.add_option("--data", a->data, "dataset (its recorded joints, if any, give the joint error)")->required();
  app.add_option("--out", a->out, "JSON Lines output: one line per sample")->required();
  app.add_option("--start", a->start, "initial guess: mean (the dataset's mean joints: independent samples, as babbling gives) | "
                 "previous (the last solution, for consecutive frames of one motion; an arm has several joint "
                 "solutions for one pose, and from a distant sample the previous one may lead to another)")
      ->capture_default_str()
      ->check(CLI::IsMember({"previous", "mean"}));
  return [a]() {
    dvs::checkOutputPath(a->out, {a->model, a->data});
    const dvs::Model m = dvs::readModel(a->model);
    const dvs::Dataset d = dvs::readDataset(a->data);
    dvs::checkCompatible(m, d, a->model, a->data);
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(m.dof());
    for (const auto& s : d.samples) mean += s.q;
    if (!d.samples.empty()) mean /= static_cast<double>(d.samples.size());
    Eigen::VectorXd q0 = mean;
    std::ostringstream out;
    double sum_err = 0;
    int n_ok = 0;
    for (std::size_t k = 0; k < d.samples.size(); ++k) {
      const auto& s = d.samples[k];
      nlohmann::json j;
      j["sample"] = k;
      if (s.obs.empty()) {
        j["ok"] = false;
        j["reason"] = "nothing detected";
        out << j.dump() << "\n";
        continue;
      }
      const dvs::InferResult r = dvs::jointsFromImage(m, s.obs, a->start == "mean" ? mean : q0);
      j["q"] = std::vector<double>(r.q.data(), r.q.data() + r.q.size());
      j["ok"] = r.ok;
      j["mean_px"] = r.mean_px;
      j["used"] = r.used;
      const double jerr = (r.q - s.q).cwiseAbs().maxCoeff();
      j["joint_error_max_rad"] = jerr;
      j["joint_error_rms_rad"] = std::sqrt((r.q - s.q).squaredNorm() / r.q.size());
      if (r.ok) {
        q0 = r.q;
        sum_err += j["joint_error_rms_rad"].get<double>();
        ++n_ok;
      }
      out << j.dump() << "\n";
    }
    dvs::writeFileAtomic(a->out, out.str());
    std::cerr << "inferred " << n_ok << " of " << d.samples.size() << " samples; mean RMS joint error "
              << (n_ok ? sum_err / n_ok : 0.0) << " rad\n";
    return 0;
  };
});

}  // namespace
