// dvs sweep: the learner over many synthetic datasets (arms x markers x cameras x noise levels x
// seeds) from a file such as scenarios/learner.yaml; writes DIR/sweep.csv, DIR/summary.json and
// DIR/report.html.
#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "report.hpp"
#include "sweep_report.hpp"
#include "dvs/formats.hpp"
#include "dvs/sweep.hpp"

namespace {

struct SweepArgs {
  std::string spec, out, baseline;
  int seeds = 0;
  int jobs = 0;
  bool quiet = false, truth_start = false;
};

dvs::app::CommandRegistrar sweep_command(
    "sweep",
    "Learn many synthetic datasets (arms x markers x cameras x noise x seeds) and judge each model against the noise "
    "floor: how a change to the learner is checked",
    [](CLI::App& app) {
      auto a = std::make_shared<SweepArgs>();
      app.footer(
          "Each dataset is a synthetic world from its seed, learned as dvs learn would and judged on held-out samples:\n"
          "its ratio is the learned model's mean error over the true model's on the same detections (1 = the noise\n"
          "floor). Datasets are learned side by side (--jobs); the numbers do not depend on it.\n"
          "Example: dvs sweep scenarios/learner.yaml --out out/learner   (288 datasets, about 2 minutes on 2 cores)");
      app.add_option("spec", a->spec, "sweep file, e.g. scenarios/learner.yaml")->required();
      app.add_option("--out", a->out, "folder for sweep.csv (one row per dataset), summary.json and report.html")
          ->required();
      app.add_option("--seeds", a->seeds, "override the number of seeds per (robot, setup, noise level)")
          ->check(CLI::Range(1, 1000));
      app.add_option("--jobs", a->jobs, "datasets learned at once (default: the machine's cores, at most 8)")
          ->check(CLI::Range(1, 64));
      app.add_option("--baseline", a->baseline,
                     "a sweep.csv of an earlier run (before a change to the learner): each dataset is compared with "
                     "its own there, in summary.json, the report and on stderr");
      app.add_flag("--truth-start", a->truth_start,
                   "also learn each dataset from its true model (sweep.truth_start): a dataset above 1.10x whose fit "
                   "from the truth is above too is one its samples do not determine better, whatever the start");
      app.add_flag("--quiet,-q", a->quiet, "print nothing");
      return [a]() {
        dvs::SweepOptions o = dvs::loadSweepSpec(a->spec);
        if (a->seeds > 0) o.seeds = a->seeds;
        if (a->truth_start) o.truth_start = true;
        // read first: a baseline that cannot be read costs no sweep
        const std::vector<dvs::SweepRow> before = a->baseline.empty() ? std::vector<dvs::SweepRow>{}
                                                                      : dvs::readSweepCsv(a->baseline);
        o.jobs = a->jobs > 0 ? a->jobs : static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
        std::filesystem::create_directories(a->out);
        if (!a->quiet)
          std::cerr << "dvs sweep: " << o.count() << " datasets of " << o.train_samples << " samples, " << o.jobs
                    << (o.jobs == 1 ? " job" : " jobs") << "\n";
        const dvs::SweepResult r =
            dvs::runSweep(o, [&](const std::string& line) { if (!a->quiet) std::cerr << "  " << line << "\n"; });
        const nlohmann::json summary = dvs::app::sweepSummary(r, o);
        nlohmann::json s = {{"spec", a->spec},
                            {"seed", o.seed},
                            {"seeds", o.seeds},
                            {"train_samples", o.train_samples},
                            {"test_samples", o.test_samples}};
        s.update(summary);
        std::optional<dvs::SweepComparison> cmp;
        if (!a->baseline.empty()) {
          cmp = dvs::compareSweeps(r, before, o);
          s["baseline"] = dvs::app::comparisonJson(*cmp, a->baseline);
        }
        const std::string scratch = a->out + "/.work";
        std::filesystem::create_directories(scratch);
        std::ostringstream h;
        h << "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>DurableVS learner sweep</title><style>"
          << dvs::app::kPageCss
          << "body{font-family:sans-serif;max-width:1000px;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}th{background:#eee}"
             "td:first-child{text-align:left}.ok{background:#dfd}.bad{background:#fdd}</style></head><body>\n"
             "<h1>The learner over many datasets: "
          << dvs::app::htmlEscape(a->spec) << "</h1>\n"
          << dvs::app::sweepHtml(r, o, summary, scratch) << (cmp ? dvs::app::comparisonHtml(*cmp, a->baseline) : std::string())
          << "<p style='color:#777'>Written by <code>dvs sweep</code>; every dataset is a row of sweep.csv.</p>"
             "</body></html>\n";
        std::error_code ec;
        std::filesystem::remove_all(scratch, ec);
        // the files, each whole or not at all
        dvs::writeFileAtomic(a->out + "/sweep.csv", r.csv());
        dvs::writeFileAtomic(a->out + "/summary.json", s.dump(2) + "\n");
        dvs::writeFileAtomic(a->out + "/report.html", h.str());
        if (!a->quiet) {
          std::cerr << std::fixed << std::setprecision(3);
          for (std::size_t k = 0; k < o.setups.size(); ++k) {
            const nlohmann::json& j = summary["setups"][k];
            std::cerr << "  " << std::left << std::setw(18) << o.setups[k].name() << std::right << " "
                      << j["learned"].get<int>() << "/" << j["datasets"].get<int>() << " learned, mean "
                      << dvs::app::fixedText(j["mean_ratio"].is_number() ? j["mean_ratio"].get<double>() : NAN, 3)
                      << ", max "
                      << dvs::app::fixedText(j["max_ratio"].is_number() ? j["max_ratio"].get<double>() : NAN, 3)
                      << ", " << j["above_1_10"].get<int>() << " above 1.10x";
            if (j.contains("from_the_true_model"))
              std::cerr << " (" << j["from_the_true_model"]["above_1_10_learned_and_from_the_true_model"].get<int>()
                        << " of them from the true model too)";
            std::cerr << "\n";
          }
          if (summary.contains("learner_misses"))
            std::cerr << "  the learner's misses (refused or above 1.10x, within it from the true model): "
                      << summary["learner_misses"].size() << (summary["learner_misses"].empty() ? "" : ", in summary.json")
                      << "\n";
          if (cmp) {
            std::cerr << "  against " << a->baseline << " (ratio now - before, over the datasets learned in both):\n";
            for (const dvs::SweepDelta& d : cmp->setups) std::cerr << "    " << dvs::app::deltaText(d) << "\n";
            std::cerr << "    " << dvs::app::deltaText(cmp->all) << "\n";
            if (cmp->unpaired) std::cerr << "    " << cmp->unpaired << " datasets are not in the baseline\n";
          }
          std::cerr << "wrote " << a->out << "/{sweep.csv,summary.json,report.html} (" << r.rows.size()
                    << " datasets)\n";
        }
        return 0;
      };
    });

}  // namespace
