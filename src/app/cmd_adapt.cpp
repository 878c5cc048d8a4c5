// dvs adapt: the online-adaptation experiment (the paper's Fig. 3a-c) from a file such as
// scenarios/adaptation.yaml; writes DIR/adaptation.csv and DIR/summary.json.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "dvs/adaptation.hpp"
#include "dvs/formats.hpp"

namespace {

struct AdaptArgs {
  std::string scenario, out;
  int seeds = 0;
  bool quiet = false;
};

// Per robot, change and sample count: mean, min and max ratio to the floor over the seeds.
nlohmann::json summarize(const dvs::AdaptationResult& r) {
  struct Acc {
    double sum = 0, lo = HUGE_VAL, hi = -HUGE_VAL, secs = 0;
    int n = 0, total = 0;
  };
  std::map<std::tuple<std::string, std::string, int>, Acc> acc;
  for (const dvs::AdaptationRow& row : r.rows) {
    Acc& a = acc[{row.robot, dvs::toString(row.change), row.new_samples}];
    ++a.total;
    if (!std::isfinite(row.ratio())) continue;
    a.sum += row.ratio();
    a.lo = std::min(a.lo, row.ratio());
    a.hi = std::max(a.hi, row.ratio());
    a.secs += row.refit_seconds;
    ++a.n;
  }
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [k, a] : acc) {
    nlohmann::json e = {{"robot", std::get<0>(k)}, {"change", std::get<1>(k)}, {"new_samples", std::get<2>(k)},
                        {"seeds", a.total}, {"seeds_with_a_model", a.n}};
    if (a.n) {
      e["mean_ratio"] = a.sum / a.n;
      e["min_ratio"] = a.lo;
      e["max_ratio"] = a.hi;
      e["mean_refit_ms"] = 1000 * a.secs / a.n;
    }
    out.push_back(e);
  }
  return out;
}

dvs::app::CommandRegistrar reg(
    "adapt",
    "The online-adaptation experiment (Fig. 3a-c): learn, change the world, refit one module from 0, 1, 2, ... new "
    "samples",
    [](CLI::App& app) {
      auto a = std::make_shared<AdaptArgs>();
      app.add_option("scenario", a->scenario, "experiment file, e.g. scenarios/adaptation.yaml")->required();
      app.add_option("--out", a->out, "folder for adaptation.csv and summary.json")->required();
      app.add_option("--seeds", a->seeds, "override the number of seeds per robot");
      app.add_flag("--quiet", a->quiet, "print nothing");
      return [a]() {
        dvs::AdaptationOptions o = dvs::loadAdaptationSpec(a->scenario);
        if (a->seeds > 0) o.seeds = a->seeds;
        std::filesystem::create_directories(a->out);
        const dvs::AdaptationResult r =
            dvs::runAdaptation(o, [&](const std::string& line) { if (!a->quiet) std::cerr << line << "\n"; });
        dvs::writeFileAtomic(a->out + "/adaptation.csv", r.csv());
        nlohmann::json s = {{"scenario", a->scenario}, {"seed", o.seed}, {"seeds", o.seeds},
                            {"train_samples", o.train_samples}, {"test_samples", o.test_samples},
                            {"curves", summarize(r)}};
        dvs::writeFileAtomic(a->out + "/summary.json", s.dump(2) + "\n");
        if (!a->quiet) std::cerr << "wrote " << a->out << "/adaptation.csv (" << r.rows.size() << " rows)\n";
        return 0;
      };
    });

}  // namespace
