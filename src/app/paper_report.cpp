// dvs run on a paper scenario: the tables and figures of the paper, with its numbers beside.
#include "paper_report.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "adapt_report.hpp"
#include "bench.hpp"
#include "dvs/adaptation.hpp"
#include "dvs/formats.hpp"
#include "dvs/paper.hpp"
#include "plugins.hpp"
#include "report.hpp"


namespace fs = std::filesystem;
using json = nlohmann::json;

namespace dvs::app {
namespace {

// The paper's Table II in the form available here: issue 9's summary of Gothoskar et al.,
// "DURableVS", ICRA 2022, Table II (simulation): the range over its environments and
// training-set sizes of each method family's mean test reconstruction error (pixels).
struct PaperRange {
  const char* family;
  double lo, hi;
};
const PaperRange kPaperTable2[] = {{"nn", 3.5, 85}, {"ablation", 3, 31}, {"dvs", 0.36, 0.64}};
const char* kPaperSource =
    "Gothoskar et al., DURableVS, ICRA 2022, Table II (simulation), as summarised in issue 9: NN1-NN4 3.5-85 px, "
    "DVS-NoFull and DVS-OnlyFull 3-31 px, DVS 0.36-0.64 px (ranges over the paper's environments and sample sizes; "
    "its per-cell figures were not available offline here)";

const PaperRange& paperRange(const std::string& method) {
  if (method.rfind("nn", 0) == 0) return kPaperTable2[0];
  if (method == "dvs") return kPaperTable2[2];
  return kPaperTable2[1];
}

/// Mean and spread of one (environment, samples, method) over seeds.
struct CellStats {
  std::string environment, method;
  int samples = 0;
  int seeds = 0, failed = 0;
  double mean = NAN, sd = NAN, min = NAN, max = NAN, floor = NAN;
};

std::vector<CellStats> aggregate(const std::vector<PaperCell>& cells, const std::vector<std::string>& methods) {
  std::map<std::tuple<std::string, int, std::string>, std::vector<const PaperCell*>> g;
  std::vector<std::tuple<std::string, int, std::string>> order;
  for (const PaperCell& c : cells) {
    auto k = std::make_tuple(c.environment, c.samples, c.method);
    if (!g.count(k)) order.push_back(k);
    g[k].push_back(&c);
  }
  std::vector<CellStats> out;
  for (const auto& k : order) {
    CellStats s;
    std::tie(s.environment, s.samples, s.method) = k;
    std::vector<double> v, fl;
    for (const PaperCell* c : g[k]) {
      ++s.seeds;
      if (std::isfinite(c->test_mean_px))
        v.push_back(c->test_mean_px);
      else
        ++s.failed;
      if (std::isfinite(c->floor_px)) fl.push_back(c->floor_px);
    }
    if (!v.empty()) {
      double sum = 0, sq = 0;
      for (double x : v) sum += x;
      s.mean = sum / v.size();
      for (double x : v) sq += (x - s.mean) * (x - s.mean);
      s.sd = v.size() > 1 ? std::sqrt(sq / (v.size() - 1)) : 0.0;
      s.min = *std::min_element(v.begin(), v.end());
      s.max = *std::max_element(v.begin(), v.end());
    }
    if (!fl.empty()) {
      double sum = 0;
      for (double x : fl) sum += x;
      s.floor = sum / fl.size();
    }
    out.push_back(s);
  }
  (void)methods;
  return out;
}

/// Methods of one (environment, samples) ordered by measured mean error, "a < b < c".
std::string ordering(const std::vector<CellStats>& st, const std::string& env, int n) {
  std::vector<const CellStats*> v;
  for (const CellStats& s : st)
    if (s.environment == env && s.samples == n) v.push_back(&s);
  std::stable_sort(v.begin(), v.end(), [](const CellStats* a, const CellStats* b) {
    const double x = std::isfinite(a->mean) ? a->mean : HUGE_VAL, y = std::isfinite(b->mean) ? b->mean : HUGE_VAL;
    return x < y;
  });
  std::string o;
  for (const CellStats* s : v) o += (o.empty() ? "" : " < ") + s->method;
  return o;
}

std::string cellsCsv(const std::vector<PaperCell>& cells) {
  std::ostringstream os;
  os.precision(6);
  os << "environment,samples,method,seed,test_mean_px,floor_px\n";
  for (const PaperCell& c : cells) {
    os << c.environment << "," << c.samples << "," << c.method << "," << c.seed << ",";
    if (!std::isnan(c.test_mean_px)) os << c.test_mean_px;
    os << ",";
    if (std::isfinite(c.floor_px)) os << c.floor_px;
    os << "\n";
  }
  return os.str();
}

json cellsJson(const std::vector<PaperCell>& cells, const std::vector<CellStats>& st) {
  json rows = json::array();
  for (const PaperCell& c : cells)
    rows.push_back({{"environment", c.environment}, {"samples", c.samples}, {"method", c.method}, {"seed", c.seed},
                    {"test_mean_px", jsonNumber(c.test_mean_px)}, {"floor_px", jsonNumber(c.floor_px)},
                    {"train_mean_px", jsonNumber(c.train_mean_px)}, {"seconds", c.seconds}, {"error", c.error}});
  json agg = json::array();
  for (const CellStats& s : st) {
    const PaperRange& p = paperRange(s.method);
    agg.push_back({{"environment", s.environment}, {"samples", s.samples}, {"method", s.method}, {"seeds", s.seeds},
                   {"failed", s.failed}, {"mean_px", jsonNumber(s.mean)}, {"sd_px", jsonNumber(s.sd)}, {"min_px", jsonNumber(s.min)},
                   {"max_px", jsonNumber(s.max)}, {"floor_px", jsonNumber(s.floor)},
                   {"ratio_to_floor", jsonNumber(s.mean / s.floor)}, {"paper_range_px", {p.lo, p.hi}}});
  }
  return {{"rows", rows}, {"summary", agg}, {"paper_source", kPaperSource}};
}

/// Log-log error-versus-samples curves, one per method (mean over seeds), and the floor.
std::string plotEfficiency(const std::vector<CellStats>& st, const std::vector<std::string>& methods,
                           const std::string& dir) {
  if (std::system("command -v gnuplot > /dev/null 2>&1") != 0) return {};
  std::vector<std::string> parts;
  const char* colors[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#d62728"};
  std::map<int, double> floor;
  for (std::size_t mi = 0; mi < methods.size(); ++mi) {
    const std::string data = dir + "/eff_" + std::to_string(mi) + ".dat";
    std::ofstream f(data);
    int rows = 0;
    for (const CellStats& s : st)
      if (s.method == methods[mi] && std::isfinite(s.mean)) {
        f << s.samples << " " << std::max(s.mean, 1e-3) << " " << std::max(s.min, 1e-3) << " " << std::max(s.max, 1e-3)
          << "\n";
        ++rows;
        if (std::isfinite(s.floor)) floor[s.samples] = s.floor;
      }
    if (!rows) continue;
    const std::string col = colors[mi % 7];
    parts.push_back("'" + data + "' using 1:2:3:4 with yerrorlines lw 2 pt 7 lc rgb '" + col + "' title '" + methods[mi] + "'");
  }
  if (parts.empty()) return {};
  if (!floor.empty()) {
    std::ofstream f(dir + "/eff_floor.dat");
    for (const auto& kv : floor) f << kv.first << " " << kv.second << "\n";
    parts.push_back("'" + dir + "/eff_floor.dat' using 1:2 with lines dt 2 lw 2 lc rgb '#555555' title 'noise floor (true model)'");
  }
  std::ostringstream gp;
  gp << "set terminal pngcairo size 900,560 font 'sans,10'\nset output '" << dir << "/efficiency.png'\n"
     << "set logscale xy\nset xlabel 'training samples'\nset ylabel 'held-out mean pixel error (px)'\nset grid\n"
     << "set key outside right\nset title 'Data efficiency: held-out error vs training samples (mean, min-max over seeds)'\n"
     << "plot " ;
  for (std::size_t i = 0; i < parts.size(); ++i) gp << (i ? ", \\\n  " : "") << parts[i];
  gp << "\n";
  return runGnuplot(gp.str(), dir, "efficiency");
}

std::string tableHtml(const std::vector<CellStats>& st, const PaperSpec& spec, bool with_paper) {
  std::ostringstream h;
  h << "<div class='wide'><table><tr><th>environment</th><th>samples</th><th>noise floor (px)</th>";
  for (const std::string& m : spec.methods) h << "<th>" << htmlEscape(m) << "</th>";
  h << "</tr>\n";
  std::vector<std::pair<std::string, int>> keys;
  for (const CellStats& s : st)
    if (std::find(keys.begin(), keys.end(), std::make_pair(s.environment, s.samples)) == keys.end())
      keys.emplace_back(s.environment, s.samples);
  for (const auto& k : keys) {
    double floor = NAN;
    for (const CellStats& s : st)
      if (s.environment == k.first && s.samples == k.second) floor = s.floor;
    h << "<tr><td>" << htmlEscape(k.first) << "</td><td>" << k.second << "</td><td>" << fixedText(floor, 3) << "</td>";
    for (const std::string& m : spec.methods) {
      const CellStats* c = nullptr;
      for (const CellStats& s : st)
        if (s.environment == k.first && s.samples == k.second && s.method == m) c = &s;
      if (!c) {
        h << "<td></td>";
        continue;
      }
      h << "<td>" << fixedText(c->mean, 3) << (c->seeds > 1 ? " &plusmn; " + fixedText(c->sd, 3) : std::string());
      if (std::isfinite(c->floor) && std::isfinite(c->mean)) h << "<br><small>x" << fixedText(c->mean / c->floor, 2) << "</small>";
      if (c->failed) h << "<br><small>" << c->failed << " failed</small>";
      h << "</td>";
    }
    h << "</tr>\n";
  }
  if (with_paper) {
    h << "<tr><td colspan='3'><em>paper (range, simulation)</em></td>";
    for (const std::string& m : spec.methods) {
      const PaperRange& p = paperRange(m);
      h << "<td><em>" << fixedText(p.lo, 2) << "&ndash;" << fixedText(p.hi, 2) << "</em></td>";
    }
    h << "</tr>\n";
  }
  h << "</table></div>\n";
  return h.str();
}

}  // namespace

int runPaper(const std::string& path, const std::string& out_dir, const std::string& backend, bool quiet,
             const ScenarioRunner& run_scenario) {
  const auto t_run = std::chrono::steady_clock::now();
  const PaperSpec spec = loadPaperSpec(path);
  // Fig. 3a-c's file is checked before any work starts
  const AdaptationOptions adapt_options = spec.adaptation.empty() ? AdaptationOptions() : loadAdaptationSpec(spec.adaptation);
  fs::create_directories(out_dir);
  const std::string scratch = (fs::path(out_dir) / ".work").string();
  fs::create_directories(scratch);
  auto say = [&](const std::string& s) {
    if (!quiet) std::cerr << "  " << s << "\n";
  };
  if (!quiet) std::cerr << "dvs run: paper scenario " << spec.name << " (seed " << spec.seed << ")\n";

  // Table II and the efficiency figure.
  PaperHooks hooks;
  hooks.make_world = appWorldFactory(backend, quiet);
#if DVS_TORCH_ENABLED
  hooks.train_net = trainNetWithTorch;
#endif
  hooks.progress = say;
  const PaperTables t = runPaperTables(spec, hooks);
  const std::vector<CellStats> st2 = aggregate(t.table2, spec.methods), ste = aggregate(t.efficiency, spec.methods);
  json j2 = cellsJson(t.table2, st2);
  json orderings = json::object();
  for (const CellStats& s : st2) {
    const std::string key = s.environment + "/" + std::to_string(s.samples);
    if (!orderings.contains(key)) orderings[key] = ordering(st2, s.environment, s.samples);
  }
  j2["ordering"] = orderings;
  j2["seconds"] = t.seconds;
  j2["world"] = t.backend;
  std::vector<std::string> written;  // what the run wrote, said at the end
  const auto write = [&](const std::string& name, const std::string& text) {
    writeFileAtomic((fs::path(out_dir) / name).string(), text);
    written.push_back(name);
  };
  write("table2.csv", cellsCsv(t.table2));
  write("table2.json", j2.dump(1) + "\n");
  std::string eff_png;
  if (!t.efficiency.empty()) {
    write("efficiency.csv", cellsCsv(t.efficiency));
    write("efficiency.json", cellsJson(t.efficiency, ste).dump(1) + "\n");
    eff_png = plotEfficiency(ste, spec.methods, scratch);
  }

  // Table III: dvs bench's timings, the paper's beside.
  json j3 = json::object();
  std::string table3_html;
  if (spec.table3) {
    if (!quiet) std::cerr << "  Table III (dvs bench)...\n";
    const json b = measureBench(false, spec.seed, false);
    std::ostringstream csv, h;
    csv << "query,dvs_seconds,paper_seconds\n";
    h << "<div class='wide'><table><tr><th>query</th><th>dvs (median)</th><th>paper (PyTorch)</th></tr>\n";
    json rows = json::array();
    for (const BenchRow& r : benchRows()) {
      if (!b.contains(r.key)) continue;
      const double s = b[r.key].get<double>();
      csv << r.key << "," << s << ",";
      if (r.paper_seconds > 0) csv << r.paper_seconds;
      csv << "\n";
      rows.push_back({{"query", r.key}, {"label", r.label}, {"dvs_seconds", s},
                      {"paper_seconds", r.paper_seconds > 0 ? json(r.paper_seconds) : json(nullptr)}});
      h << "<tr><td>" << htmlEscape(r.label) << "</td><td>" << humanSeconds(s) << "</td><td>"
        << (r.paper_seconds > 0 ? humanSeconds(r.paper_seconds) : std::string()) << "</td></tr>\n";
    }
    h << "</table></div>\n";
    j3 = {{"rows", rows}, {"paper_source", "Gothoskar et al., DURableVS, ICRA 2022, Table III (PyTorch)"}};
    write("table3.csv", csv.str());
    write("table3.json", j3.dump(1) + "\n");
    table3_html = h.str();
  }

  // Fig. 3d: the servo comparison, a scenario of its own; and Fig. 3a-c where it exists.
  std::string fig3d_html, adapt_html;
  if (!spec.fig3d.empty()) {
    if (!quiet) std::cerr << "  Fig. 3d: " << spec.fig3d << "\n";
    const std::string dir = (fs::path(out_dir) / "fig3d").string();
    const int rc = run_scenario(spec.fig3d, dir);
    if (fs::exists(dir)) written.push_back("fig3d/");
    std::ostringstream csv, h;
    csv << "variant,controller,trials,converged,success_rate,median_final_px\n";
    h << "<p>From <code>" << htmlEscape(spec.fig3d) << "</code>; full report: <a href='fig3d/report.html'>fig3d/report.html</a>.</p>\n"
      << "<div class='wide'><table><tr><th>variant</th><th>controller</th><th>converged</th>"
         "<th>median final error (px)</th></tr>\n";
    json rows = json::array();
    if (rc == 0 && fs::exists(dir + "/summary.json")) {
      const json s = json::parse(readFile(dir + "/summary.json"));
      for (const json& v : s["variants"])
        for (auto it = v["controllers"].begin(); it != v["controllers"].end(); ++it) {
          const json& c = it.value();
          const double med = c["median_final_px"].is_number() ? c["median_final_px"].get<double>() : NAN;
          csv << v["name"].get<std::string>() << "," << it.key() << "," << c["trials"] << "," << c["converged"] << ","
              << c["success_rate"] << ",";
          if (std::isfinite(med)) csv << med;
          csv << "\n";
          rows.push_back({{"variant", v["name"]}, {"controller", it.key()}, {"trials", c["trials"]},
                          {"converged", c["converged"]}, {"success_rate", c["success_rate"]},
                          {"median_final_px", jsonNumber(med)}});
          h << "<tr><td>" << htmlEscape(v["name"].get<std::string>()) << "</td><td>" << htmlEscape(it.key()) << "</td><td>"
            << c["converged"].get<int>() << "/" << c["trials"].get<int>() << "</td><td>" << fixedText(med, 3) << "</td></tr>\n";
        }
    } else {
      h << "<tr><td colspan='4'>the servo scenario failed (exit " << rc << ")</td></tr>\n";
    }
    h << "</table></div>\n";
    write("fig3d.csv", csv.str());
    write("fig3d.json", json({{"scenario", spec.fig3d}, {"exit_code", rc}, {"rows", rows}}).dump(1) + "\n");
    fig3d_html = h.str();
  }
  if (!spec.adaptation.empty()) {
    // Fig. 3a-c: the online-adaptation experiment (dvs adapt's), in this process
    say("Fig. 3a-c: " + spec.adaptation);
    const AdaptationOptions& ao = adapt_options;
    const AdaptationResult ar = runAdaptation(ao, [&](const std::string& line) { say("  " + line); });
    write("fig3abc.csv", ar.csv(SampleChoice::Random));
    if (ao.plans())
      write("fig3abc_planned.csv", ar.csv(SampleChoice::Planned));
    write("fig3abc.json",
          json({{"scenario", spec.adaptation}, {"seeds", ao.seeds}, {"curves", adaptationCurves(ar)},
                {"refits_without_a_model", adaptationFailures(ar)}}).dump(1) + "\n");
    adapt_html = "<p>From <code>" + htmlEscape(spec.adaptation) + "</code>; every refit is a row of fig3abc.csv "
                 "(robot,change,seed,new_samples,test_mean_px,floor_px). The paper: a moved or added camera and a new "
                 "marker served again from 2 new samples, changed links from about 25.</p>\n" +
                 adaptationHtml(ar, ao, scratch);
  }

  // The report.
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_run).count();
  std::ostringstream h;
  h << "<!doctype html><html><head><meta charset='utf-8'><title>" << htmlEscape(spec.name) << "</title><style>" << kPageCss
    << "body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse;margin:1em 0}"
    << "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}th{background:#f4f4f4}td:first-child{text-align:left}"
    << "small{color:#666}</style></head><body>\n<h1>" << htmlEscape(spec.name) << ": the paper's evaluation</h1>\n<p>"
    << htmlEscape(spec.description) << "</p>\n<p>Scenario <code>" << htmlEscape(spec.path) << "</code>, seed " << spec.seed << " ("
    << spec.seeds << " seeds), world " << htmlEscape(t.backend) << ", " << fixedText(seconds, 0) << " s in all.</p>\n";
  h << "<h2>Table II: held-out reconstruction error (px)</h2>\n<p>Mean pixel distance between predicted and detected "
    << "features on " << spec.test_samples << " held-out samples, mean &plusmn; standard deviation over seeds; "
    << "<small>xR</small> is the ratio to the noise floor (the true model on the same samples). The last row: "
    << htmlEscape(kPaperSource) << ".</p>\n"
    << tableHtml(st2, spec, true);
  h << "<p>Ordering as measured (mean over seeds):</p><ul>\n";
  for (auto it = orderings.begin(); it != orderings.end(); ++it)
    h << "<li>" << htmlEscape(it.key()) << ": " << htmlEscape(it.value().get<std::string>()) << "</li>\n";
  h << "</ul>\n";
  if (!t.efficiency.empty()) {
    h << "<h2>Data efficiency</h2>\n<p>Environment " << htmlEscape(spec.efficiency_environment) << ", "
      << spec.efficiency_seeds << " seed(s); a method that could not learn from so few samples has no point.</p>\n";
    if (!eff_png.empty())
      h << "<img alt='efficiency' src='data:image/png;base64," << base64(eff_png) << "'>\n";
    else
      h << "<p><em>gnuplot is not installed: no figure (install gnuplot-nox); the numbers are below.</em></p>\n";
    h << tableHtml(ste, spec, false);
  }
  if (spec.table3) h << "<h2>Table III: time per query</h2>\n" << table3_html;
  h << "<h2>Fig. 3a&ndash;c: online adaptation</h2>\n"
    << (adapt_html.empty() ? "<p><em>Not run: the paper scenario names no adaptation scenario.</em></p>\n" : adapt_html);
  h << "<h2>Fig. 3d: servoing, learned model vs calibrated ViSP</h2>\n"
    << (fig3d_html.empty() ? "<p><em>Not run: the paper scenario names no servo scenario.</em></p>\n" : fig3d_html);
  h << "</body></html>\n";
  write("report.html", h.str());
  std::error_code ec;
  fs::remove_all(scratch, ec);
  if (!quiet) {
    std::cerr << "dvs run: wrote in " << out_dir << ":";
    for (const std::string& name : written) std::cerr << " " << name;
    std::cerr << " (" << fixedText(seconds, 0) << " s)\n";
  }
  return 0;
}

}  // namespace dvs::app
