#include "sweep_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <tuple>

#include "report.hpp"

namespace dvs::app {
namespace {

constexpr double kTarget = kSweepTargetRatio;

// The datasets of one group and what they gave.
struct Group {
  int datasets = 0, learned = 0, above = 0, forecasts = 0;
  double sum = 0, max = -HUGE_VAL, forecast = 0, seconds = 0;
  const SweepRow* worst = nullptr;
  // SweepOptions::truth_start: the fits from the true model, their sum, those above the target,
  // and the datasets above it whose fit from the truth is above it too
  int truth_fits = 0, truth_above = 0, above_from_truth = 0;
  double truth_sum = 0;
  // the noise level stage A read over the truth's (the judge's reference)
  int reads = 0;
  double read_sum = 0, read_min = HUGE_VAL, read_max = -HUGE_VAL;
  void add(const SweepRow& r) {
    ++datasets;
    seconds += r.seconds;
    if (std::isfinite(r.truth_start_ratio)) {
      ++truth_fits;
      truth_sum += r.truth_start_ratio;
      truth_above += r.truth_start_ratio > kTarget;
    }
    if (!r.learned || !std::isfinite(r.ratio())) return;
    if (std::isfinite(r.noise_read_px) && r.noise_px > 0) {
      const double q = r.noise_read_px / r.noise_px;
      ++reads;
      read_sum += q;
      read_min = std::min(read_min, q);
      read_max = std::max(read_max, q);
    }
    ++learned;
    sum += r.ratio();
    above += r.ratio() > kTarget;
    above_from_truth += r.ratio() > kTarget && r.truth_start_ratio > kTarget;
    if (r.ratio() > max) {
      max = r.ratio();
      worst = &r;
    }
    if (std::isfinite(r.forecast_ratio)) {
      forecast += r.forecast_ratio;
      ++forecasts;
    }
  }
  double mean() const { return learned ? sum / learned : std::nan(""); }
  nlohmann::json json() const {
    nlohmann::json j = {{"datasets", datasets}, {"learned", learned}, {"refused", datasets - learned},
                        {"above_1_10", above}, {"mean_seconds", datasets ? seconds / datasets : 0.0}};
    j["mean_ratio"] = jsonNumber(mean());
    j["max_ratio"] = jsonNumber(learned ? max : std::nan(""));
    j["mean_forecast_ratio"] = jsonNumber(forecasts ? forecast / forecasts : std::nan(""));
    if (worst) j["worst"] = {{"robot", worst->robot}, {"noise_px", worst->noise_px}, {"seed", worst->seed}};
    if (reads > 0)
      j["noise_read"] = {{"mean_ratio", read_sum / reads}, {"min_ratio", read_min}, {"max_ratio", read_max}};
    if (truth_fits > 0)
      j["from_the_true_model"] = {{"fitted", truth_fits},
                                  {"mean_ratio", jsonNumber(truth_sum / truth_fits)},
                                  {"above_1_10", truth_above},
                                  {"above_1_10_learned_and_from_the_true_model", above_from_truth}};
    return j;
  }
};

// "1.172 (baxter, 0.1 px, seed 8)" from a group's summary
std::string worstText(const nlohmann::json& j) {
  if (!j.contains("worst")) return "-";
  std::ostringstream s;
  s << fixedText(j["max_ratio"].get<double>(), 3) << " <small>(" << htmlEscape(j["worst"]["robot"].get<std::string>())
    << ", " << j["worst"]["noise_px"].get<double>() << " px, seed " << j["worst"]["seed"].get<std::uint64_t>()
    << ")</small>";
  return s.str();
}

// "ur5, tag, 2 cameras, 1 px, seed 10" from a dataset's entry in summary.json (escaped)
std::string datasetText(const nlohmann::json& j) {
  std::ostringstream t;
  t << htmlEscape(j["robot"].get<std::string>()) << ", " << htmlEscape(SweepSetup{j["marker"], j["cameras"]}.name())
    << ", " << j["noise_px"].get<double>() << " px, seed " << j["seed"].get<std::uint64_t>();
  return t.str();
}

}  // namespace

nlohmann::json sweepSummary(const SweepResult& r, const SweepOptions& o) {
  Group all;
  std::vector<Group> per_setup(o.setups.size());
  std::map<std::tuple<std::size_t, std::size_t, std::size_t>, Group> per_group;  // setup, robot, noise
  nlohmann::json refusals = nlohmann::json::array(), misses = nlohmann::json::array();
  for (const SweepRow& row : r.rows) {
    const std::size_t si = o.setupIndex(row.setup);
    const auto ri = static_cast<std::size_t>(std::find(o.robots.begin(), o.robots.end(), row.robot) - o.robots.begin());
    const auto ni =
        static_cast<std::size_t>(std::find(o.noise_px.begin(), o.noise_px.end(), row.noise_px) - o.noise_px.begin());
    all.add(row);
    if (si < per_setup.size()) per_setup[si].add(row);
    per_group[{si, ri, ni}].add(row);
    const nlohmann::json where = {{"robot", row.robot}, {"marker", row.setup.marker}, {"cameras", row.setup.cameras},
                                  {"noise_px", row.noise_px}, {"seed", row.seed}};
    if (!row.learned) {
      refusals.push_back(where);
      refusals.back()["reason"] = row.refused;
    }
    // refused or above the target, yet within it from the true model: the learner's starts missed
    const bool missed = !row.learned || !(row.ratio() <= kTarget);
    if (missed && row.truth_start_ratio <= kTarget) {
      misses.push_back(where);
      misses.back()["ratio"] = row.learned ? jsonNumber(row.ratio()) : nlohmann::json();
      misses.back()["truth_start_ratio"] = row.truth_start_ratio;
    }
  }
  nlohmann::json setups = nlohmann::json::array(), groups = nlohmann::json::array();
  for (std::size_t s = 0; s < o.setups.size(); ++s) {
    nlohmann::json j = per_setup[s].json();
    j["marker"] = o.setups[s].marker;
    j["cameras"] = o.setups[s].cameras;
    setups.push_back(j);
  }
  for (const auto& [k, g] : per_group) {
    const auto& [s, rb, n] = k;
    if (s >= o.setups.size() || rb >= o.robots.size() || n >= o.noise_px.size()) continue;
    nlohmann::json j = g.json();
    j["marker"] = o.setups[s].marker;
    j["cameras"] = o.setups[s].cameras;
    j["robot"] = o.robots[rb];
    j["noise_px"] = o.noise_px[n];
    groups.push_back(j);
  }
  nlohmann::json out = all.json();
  out["target_ratio"] = kTarget;
  out["setups"] = setups;
  out["groups"] = groups;
  out["refusals"] = refusals;
  if (o.truth_start) out["learner_misses"] = misses;
  return out;
}

std::string sweepHtml(const SweepResult& r, const SweepOptions& o, const nlohmann::json& s, const std::string& dir) {
  std::ostringstream h;
  h << "<p>Each dataset: a synthetic world from its seed (the arm, the cameras looking at the marker, pixel noise, "
    << o.drop_rate * 100 << "% of the detections dropped"
    << (o.outlier_rate > 0 ? ", " + fixedText(100 * o.outlier_rate, 1) + "% of the training detections wrong"
                           : std::string())
    << "), " << o.train_samples << " babbled samples to learn from and "
    << o.test_samples << " held out. The ratio is the learned model's mean error on the held-out samples over the "
    << "true model's on the same detections (1 = the noise floor); the target is " << fixedText(kTarget, 2)
    << "x or less in every dataset. A refusal (<code>dvs learn</code> says why and writes no model) is a dataset "
    << "too.</p>\n";
  if (o.truth_start)
    h << "<p>Each dataset is also learned from its true model (the same fit, started at the truth): a dataset "
      << "above " << fixedText(kTarget, 2) << "x whose fit from the true model is above too is one whose samples do "
      << "not determine the model better, whatever the start; one whose fit from the truth is within is one the "
      << "learner's own starts missed.</p>\n";
  // every dataset a point: x the setup (robots side by side, noise levels within), y its ratio
  const bool gnuplot = std::system("command -v gnuplot > /dev/null 2>&1") == 0;
  if (gnuplot && !r.rows.empty()) {
    // the y axis up to the worst ratio (at least 1.3, at most 3); a ratio beyond it and a
    // refusal are drawn at the top
    double top = 1.3;
    for (const SweepRow& row : r.rows)
      if (row.learned && std::isfinite(row.ratio())) top = std::max(top, std::min(3.0, 1.05 * row.ratio()));
    const double at_top = top / 1.01;
    // the x of a dataset's column: its setup, then its robot, then its noise level within
    const double width = 0.7, slot = width / static_cast<double>(o.robots.size() * o.noise_px.size());
    auto columnX = [&](std::size_t si, std::size_t rb, std::size_t ni) {
      return static_cast<double>(si) - width / 2 + slot * (static_cast<double>(rb * o.noise_px.size() + ni) + 0.5);
    };
    const std::string data = dir + "/sweep.dat";
    {
      std::ofstream f(data);
      // one block per robot of its learned datasets, then one of every refusal
      for (std::size_t ri = 0; ri <= o.robots.size(); ++ri) {
        for (const SweepRow& row : r.rows) {
          if (ri < o.robots.size() ? (row.robot != o.robots[ri] || !row.learned) : row.learned) continue;
          const std::size_t si = o.setupIndex(row.setup);
          const auto rb = std::find(o.robots.begin(), o.robots.end(), row.robot) - o.robots.begin();
          const auto ni = std::find(o.noise_px.begin(), o.noise_px.end(), row.noise_px) - o.noise_px.begin();
          const double x = columnX(si, static_cast<std::size_t>(rb), static_cast<std::size_t>(ni));
          f << x << " " << (row.learned ? std::min(row.ratio(), at_top) : at_top) << "\n";
        }
        f << "0 -1\n\n\n";  // never empty (gnuplot refuses an empty block); below the axis
      }
    }
    std::ostringstream g;
    g << "set terminal pngcairo size 900,420 font 'sans,9'\nset output '" << dir << "/sweep.png'\n"
      << "set termoption noenhanced\nset logscale y\nset yrange [0.97:" << top << "]\n"
      << "set ytics (1, 1.05, 1.1, 1.2, 1.3, 1.5, 2, 3)\nset grid ytics\nset xrange [-0.5:"
      << static_cast<double>(o.setups.size()) - 0.5 << "]\nset xtics (";
    for (std::size_t k = 0; k < o.setups.size(); ++k) g << (k ? ", " : "") << "'" << o.setups[k].name() << "' " << k;
    g << ")\n";
    // the noise level of each column, under the first setup's (the others repeat its order)
    int label = 0;
    for (std::size_t rb = 0; rb < o.robots.size(); ++rb)
      for (std::size_t ni = 0; ni < o.noise_px.size(); ++ni)
        g << "set label " << ++label << " '" << o.noise_px[ni] << "' at " << columnX(0, rb, ni)
          << ", graph 0.03 center font ',7' textcolor rgb '#666666'\n";
    g << "set label " << ++label << " 'noise (px):' at " << -width / 2 - 0.02
      << ", graph 0.03 right font ',7' textcolor rgb '#666666'\n";
    g << "set ylabel 'ratio to the noise floor'\nset key top left\n"
      << "plot " << kTarget << " with lines dt 2 lw 2 lc rgb '#cc2222' title '" << fixedText(kTarget, 2) << "x'";
    for (std::size_t ri = 0; ri < o.robots.size(); ++ri)
      g << ", '" << data << "' index " << ri << " using 1:2 with points pt 7 ps 0.6 lc " << ri + 1 << " title '"
        << o.robots[ri] << "'";
    g << ", '" << data << "' index " << o.robots.size() << " using 1:2 with points pt 2 ps 1.2 lw 2 lc rgb '#cc2222' "
      << "title 'refused'\n";
    const std::string png = runGnuplot(g.str(), dir, "sweep");
    if (!png.empty()) {
      h << "<img alt='every dataset&#39;s ratio to the floor' src='data:image/png;base64," << base64(png) << "'>\n"
        << "<p><small>Every dataset a point: within a setup, the robots side by side, the noise levels (";
      for (std::size_t i = 0; i < o.noise_px.size(); ++i) h << (i ? ", " : "") << o.noise_px[i];
      h << " px, labelled under the first setup) from left to right in each. A refusal, and a ratio above " << fixedText(top, 2)
        << ", are drawn at the top.</small></p>\n";
    }
  } else if (!gnuplot) {
    h << "<p>(gnuplot is not installed: no plot.)</p>\n";
  }
  // a group's cells: datasets, refused, mean and max ratio, above the target, forecast, time
  auto number = [](const nlohmann::json& x, int digits) {
    return x.is_number() ? fixedText(x.get<double>(), digits) : std::string("-");
  };
  auto row = [&](const nlohmann::json& j) {
    const int learned = j["learned"], datasets = j["datasets"], above = j["above_1_10"];
    std::ostringstream t;
    t << "<td>" << datasets << "</td><td class='" << (learned == datasets ? "ok" : "bad") << "'>" << datasets - learned
      << "</td><td>" << number(j["mean_ratio"], 3) << "</td><td>" << number(j["max_ratio"], 3) << "</td><td class='"
      << (above == 0 ? "ok" : "bad") << "'>" << above << "</td>";
    if (o.truth_start) {
      const nlohmann::json t0 = j.value("from_the_true_model", nlohmann::json::object());
      t << "<td>" << number(t0.value("mean_ratio", nlohmann::json()), 3) << "</td><td>"
        << t0.value("above_1_10_learned_and_from_the_true_model", 0) << "</td>";
    }
    t << "<td>" << number(j["mean_forecast_ratio"], 3) << "</td><td>" << number(j["mean_seconds"], 2) << "</td>";
    return t.str();
  };
  const std::string head =
      std::string("<th>datasets</th><th>refused</th><th>mean ratio</th><th>max ratio</th><th>above 1.10x</th>") +
      (o.truth_start ? "<th>mean ratio from the true model</th><th>above 1.10x from it too</th>" : "") +
      "<th>mean forecast</th><th>learn (s)</th>";
  h << "<h2>Per setup</h2>\n<div class='wide'><table><tr><th>setup</th>" << head << "<th>worst dataset</th></tr>\n";
  for (std::size_t k = 0; k < o.setups.size(); ++k)
    h << "<tr><td>" << htmlEscape(o.setups[k].name()) << "</td>" << row(s["setups"][k]) << "<td>"
      << worstText(s["setups"][k]) << "</td></tr>\n";
  h << "<tr><td><b>all</b></td>" << row(s) << "<td>" << worstText(s) << "</td></tr>\n</table></div>\n";
  h << "<h2>Per setup, robot and noise level</h2>\n<div class='wide'><table><tr><th>setup</th><th>robot</th>"
       "<th>noise (px)</th>"
    << head << "</tr>\n";
  for (const nlohmann::json& j : s["groups"])
    h << "<tr><td>" << htmlEscape(SweepSetup{j["marker"], j["cameras"]}.name()) << "</td><td>"
      << htmlEscape(j["robot"].get<std::string>()) << "</td><td>" << j["noise_px"].get<double>() << "</td>" << row(j)
      << "</tr>\n";
  h << "</table></div>\n";
  // the judge's reference: the noise level stage A read, against the truth's
  h << "<h2>The noise level the learner read</h2>\n<p>Stage A's free poses read the detections' noise, and the judge "
    << "holds each fit to it: a level read high lets a poor fit pass. Per setup, the level read over the true one "
    << "(learned datasets):</p>\n<div class='wide'><table><tr><th>setup</th><th>mean</th><th>lowest</th>"
       "<th>highest</th></tr>\n";
  for (std::size_t k = 0; k <= o.setups.size(); ++k) {
    const nlohmann::json& j = k < o.setups.size() ? s["setups"][k] : s;
    if (!j.contains("noise_read")) continue;
    const nlohmann::json& q = j["noise_read"];
    h << "<tr><td>" << (k < o.setups.size() ? htmlEscape(o.setups[k].name()) : std::string("<b>all</b>")) << "</td><td>"
      << fixedText(q["mean_ratio"].get<double>(), 3) << "</td><td>" << fixedText(q["min_ratio"].get<double>(), 3)
      << "</td><td>" << fixedText(q["max_ratio"].get<double>(), 3) << "</td></tr>\n";
  }
  h << "</table></div>\n";
  if (!s["refusals"].empty()) {
    h << "<h2>Refused</h2>\n<ul>\n";
    for (const nlohmann::json& j : s["refusals"])
      h << "<li>" << datasetText(j) << ": " << htmlEscape(j["reason"].get<std::string>()) << "</li>\n";
    h << "</ul>\n";
  }
  if (s.contains("learner_misses")) {
    h << "<h2>The learner's misses</h2>\n";
    if (s["learner_misses"].empty()) {
      h << "<p>None: every dataset refused or above " << fixedText(kTarget, 2)
        << "x is so from its true model too.</p>\n";
    } else {
      h << "<p>Refused or above " << fixedText(kTarget, 2) << "x, yet within it from the true model: datasets whose "
        << "samples determine the model, which the learner's own starts missed.</p>\n<ul>\n";
      for (const nlohmann::json& j : s["learner_misses"])
        h << "<li>" << datasetText(j) << ": "
          << (j["ratio"].is_number() ? fixedText(j["ratio"].get<double>(), 3) + "x" : std::string("refused"))
          << ", from the true model " << fixedText(j["truth_start_ratio"].get<double>(), 3) << "x</li>\n";
      h << "</ul>\n";
    }
  }
  return h.str();
}

nlohmann::json comparisonJson(const SweepComparison& c, const std::string& baseline) {
  auto one = [](const SweepDelta& d) {
    return nlohmann::json{{"setup", d.setup},
                          {"paired", d.paired},
                          {"changed", d.changed},
                          {"both_learned", d.both_learned},
                          {"mean_delta", jsonNumber(d.mean_delta)},
                          {"se_delta", jsonNumber(d.se_delta)},
                          {"worst_rise", jsonNumber(d.worst_rise)},
                          {"worst", d.worst},
                          {"newly_refused", d.newly_refused},
                          {"newly_learned", d.newly_learned},
                          {"newly_above_1_10", d.newly_above},
                          {"newly_within_1_10", d.newly_within}};
  };
  nlohmann::json setups = nlohmann::json::array();
  for (const SweepDelta& d : c.setups) setups.push_back(one(d));
  return {{"file", baseline}, {"setups", setups}, {"all", one(c.all)}, {"unpaired", c.unpaired}};
}

std::string deltaText(const SweepDelta& d) {
  std::ostringstream s;
  s << d.setup << ": " << d.changed << " of " << d.paired << " changed";
  if (d.both_learned > 0 && d.changed > 0) {
    s << ", mean " << (d.mean_delta >= 0 ? "+" : "") << fixedText(d.mean_delta, 4);
    if (std::isfinite(d.se_delta)) s << " +- " << fixedText(d.se_delta, 4);
    if (d.worst_rise > 0) s << ", worst rise +" << fixedText(d.worst_rise, 4) << " (" << d.worst << ")";
    else s << ", no rise";
  }
  if (d.newly_refused) s << ", " << d.newly_refused << " newly refused";
  if (d.newly_learned) s << ", " << d.newly_learned << " newly learned";
  if (d.newly_above) s << ", " << d.newly_above << " newly above 1.10x";
  if (d.newly_within) s << ", " << d.newly_within << " newly within 1.10x";
  return s.str();
}

std::string comparisonHtml(const SweepComparison& c, const std::string& baseline) {
  std::ostringstream h;
  h << "<h2>Against the baseline</h2>\n<p>Each dataset against the same dataset of <code>" << htmlEscape(baseline)
    << "</code> (same robot, setup, noise level and seed): the ratio now less the ratio there, over the datasets "
       "learned in both; its mean with its standard error, and the largest rise.";
  if (c.unpaired) h << " " << c.unpaired << " datasets of this sweep are not in the baseline.";
  h << "</p>\n<div class='wide'><table><tr><th>setup</th><th>paired</th><th>changed</th><th>mean change</th>"
       "<th>largest rise</th><th>newly refused</th><th>newly learned</th><th>newly above 1.10x</th>"
       "<th>newly within</th></tr>\n";
  auto row = [&](const SweepDelta& d) {
    h << "<tr><td>" << htmlEscape(d.setup) << "</td><td>" << d.paired << "</td><td>" << d.changed << "</td><td>";
    if (d.both_learned) {
      h << (d.mean_delta >= 0 ? "+" : "") << fixedText(d.mean_delta, 4);
      if (std::isfinite(d.se_delta)) h << " &plusmn; " << fixedText(d.se_delta, 4);
      h << "</td><td class='" << (d.worst_rise > 0.01 ? "bad" : "ok") << "'>";
      if (d.worst_rise > 0) h << "+" << fixedText(d.worst_rise, 4) << " <small>(" << htmlEscape(d.worst) << ")</small>";
      else h << "none";
    } else {
      h << "-</td><td>-";
    }
    h << "</td><td class='" << (d.newly_refused ? "bad" : "ok") << "'>" << d.newly_refused << "</td><td>"
      << d.newly_learned << "</td><td class='" << (d.newly_above ? "bad" : "ok") << "'>" << d.newly_above
      << "</td><td>" << d.newly_within << "</td></tr>\n";
  };
  for (const SweepDelta& d : c.setups) row(d);
  row(c.all);
  h << "</table></div>\n";
  return h.str();
}

}  // namespace dvs::app
