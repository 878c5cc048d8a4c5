// dvs adapt: the online-adaptation experiment (the paper's Fig. 3a-c) from a file such as
// scenarios/adaptation.yaml; writes DIR/adaptation.csv, DIR/summary.json and DIR/report.html.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "adapt_report.hpp"
#include "commands.hpp"
#include "report.hpp"
#include "dvs/adaptation.hpp"
#include "dvs/formats.hpp"

namespace {

struct AdaptArgs {
  std::string scenario, out;
  int seeds = 0;
  bool quiet = false, from_true_model = false;
};

dvs::app::CommandRegistrar adapt_command(
    "adapt",
    "The online-adaptation experiment (Fig. 3a-c): learn, change the world, refit one module from 0, 1, 2, ... new "
    "samples",
    [](CLI::App& app) {
      auto a = std::make_shared<AdaptArgs>();
      app.add_option("scenario", a->scenario, "experiment file, e.g. scenarios/adaptation.yaml")->required();
      app.add_option("--out", a->out,
                     "folder for adaptation.csv (random samples; adaptation_planned.csv for planned ones), "
                     "summary.json and report.html")
          ->required();
      app.add_option("--seeds", a->seeds, "override the number of seeds per robot");
      app.add_flag("--from-true-model", a->from_true_model,
                   "refit the true first model instead of one learned from the training samples "
                   "(adaptation.from_true_model): what the new samples alone allow, without the learned model's "
                   "own error");
      app.add_flag("--quiet,-q", a->quiet, "print nothing");
      return [a]() {
        dvs::AdaptationOptions o = dvs::loadAdaptationSpec(a->scenario);
        if (a->seeds > 0) o.seeds = a->seeds;
        if (a->from_true_model) o.from_true_model = true;
        std::filesystem::create_directories(a->out);
        const dvs::AdaptationResult r =
            dvs::runAdaptation(o, [&](const std::string& line) { if (!a->quiet) std::cerr << line << "\n"; });
        dvs::writeFileAtomic(a->out + "/adaptation.csv", r.csv(dvs::SampleChoice::Random));
        const bool planned = o.plans();
        if (planned) dvs::writeFileAtomic(a->out + "/adaptation_planned.csv", r.csv(dvs::SampleChoice::Planned));
        nlohmann::json s = {{"scenario", a->scenario}, {"seed", o.seed}, {"seeds", o.seeds},
                            {"train_samples", o.train_samples}, {"test_samples", o.test_samples},
                            {"from_true_model", o.from_true_model},
                            {"curves", dvs::app::adaptationCurves(r)},
                            {"refits_without_a_model", dvs::app::adaptationFailures(r)}};
        dvs::writeFileAtomic(a->out + "/summary.json", s.dump(2) + "\n");
        // the report: the curves with their spread over seeds
        const std::string scratch = a->out + "/.work";
        std::filesystem::create_directories(scratch);
        std::ostringstream h;
        h << "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>DurableVS adaptation</title><style>"
          << dvs::app::kPageCss
          << "body{font-family:sans-serif;max-width:1250px;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}th{background:#eee}"
             "td:first-child,td:nth-child(2){text-align:left}</style></head><body>\n<h1>Online adaptation (Fig. 3a-c): "
          << dvs::app::htmlEscape(a->scenario) << "</h1>\n"
          << dvs::app::adaptationHtml(r, o, scratch) << "<p style='color:#777'>Written by <code>dvs adapt</code>; every "
          << "refit is a row of adaptation.csv.</p></body></html>\n";
        dvs::writeFileAtomic(a->out + "/report.html", h.str());
        std::error_code ec;
        std::filesystem::remove_all(scratch, ec);
        if (const std::size_t nf = s["refits_without_a_model"].size(); nf && !a->quiet)
          std::cerr << nf << " refit(s) gave no model: listed in report.html and summary.json "
                    << "(refits_without_a_model)\n";
        if (!a->quiet)
          std::cerr << "wrote " << a->out << "/{adaptation.csv" << (planned ? ",adaptation_planned.csv" : "")
                    << ",summary.json,report.html} (" << r.rows.size() << " rows)\n";
        return 0;
      };
    });

}  // namespace
