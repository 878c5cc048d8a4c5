#include "adapt_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "report.hpp"

namespace dvs::app {
namespace {

struct Acc {
  double sum = 0, lo = HUGE_VAL, hi = -HUGE_VAL, secs = 0;
  int n = 0, total = 0, unplaced = 0;  // unplaced: seeds with new features seen once (judged apart)
  int wide = 0;  // seeds whose refit chose the prior's wide size (a larger change than a bump)
  double forecast = 0;  // the refits' forecasts, over the fn seeds that have one and a ratio
  int fn = 0;
  std::vector<std::uint64_t> failed;  // seeds whose refit gave no model
  std::string failed_why;             // the first of them's reason (the others differ in counts)
};

// A refit from new samples that gave no model (0 samples have none by design for a new module).
bool noModel(const AdaptationRow& row) { return row.new_samples > 0 && !std::isfinite(row.ratio()); }
using Key = std::tuple<std::string, std::string, int, SampleChoice>;  // robot, change, new samples, sampling

std::map<Key, Acc> accumulate(const AdaptationResult& r) {
  std::map<Key, Acc> acc;
  for (const AdaptationRow& row : r.rows) {
    Acc& a = acc[{row.robot, toString(row.change), row.new_samples, row.sampling}];
    ++a.total;
    a.unplaced += row.unplaced > 0;
    a.wide += row.prior_scale > 1;
    if (noModel(row)) {
      if (a.failed.empty()) a.failed_why = row.note;
      a.failed.push_back(row.seed);
    }
    if (!std::isfinite(row.ratio())) continue;
    a.sum += row.ratio();
    a.lo = std::min(a.lo, row.ratio());
    a.hi = std::max(a.hi, row.ratio());
    a.secs += row.refit_seconds;
    ++a.n;
    if (std::isfinite(row.forecast_ratio)) {
      a.forecast += row.forecast_ratio;
      ++a.fn;
    }
  }
  return acc;
}

/// Issue 8's target for a change: (samples, ratio) pairs.
std::vector<std::pair<int, double>> targets(const std::string& change) {
  if (change == "camera_moved") return {{2, 1.2}, {10, 1.05}};
  if (change == "camera_added" || change == "marker_swapped") return {{2, 1.5}, {5, 1.1}};
  if (change == "kinematics_changed") return {{10, 1.2}};
  return {};
}

}  // namespace

nlohmann::json adaptationCurves(const AdaptationResult& r) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [k, a] : accumulate(r)) {
    nlohmann::json e = {{"robot", std::get<0>(k)},       {"change", std::get<1>(k)},
                        {"new_samples", std::get<2>(k)}, {"sampling", toString(std::get<3>(k))},
                        {"seeds", a.total},              {"seeds_with_a_model", a.n},
                        {"seeds_with_unplaced_features", a.unplaced},
                        {"seeds_with_the_wide_prior", a.wide}};
    if (a.n) {
      e["mean_ratio"] = a.sum / a.n;
      e["min_ratio"] = a.lo;
      e["max_ratio"] = a.hi;
      e["mean_refit_ms"] = 1000 * a.secs / a.n;
    }
    if (a.fn) e["mean_forecast_ratio"] = a.forecast / a.fn;
    out.push_back(e);
  }
  return out;
}

nlohmann::json adaptationFailures(const AdaptationResult& r) {
  nlohmann::json out = nlohmann::json::array();
  for (const AdaptationRow& row : r.rows)
    if (noModel(row))
      out.push_back({{"robot", row.robot},
                     {"change", toString(row.change)},
                     {"sampling", toString(row.sampling)},
                     {"new_samples", row.new_samples},
                     {"seed", row.seed},
                     {"why", row.note}});
  return out;
}

std::string adaptationHtml(const AdaptationResult& r, const AdaptationOptions& o, const std::string& dir) {
  const std::map<Key, Acc> acc = accumulate(r);
  std::vector<std::string> robots, changes;
  std::set<int> ns;
  const std::vector<SampleChoice>& samplings = o.sampling;
  for (const auto& [k, a] : acc) {
    if (std::find(robots.begin(), robots.end(), std::get<0>(k)) == robots.end()) robots.push_back(std::get<0>(k));
    if (std::find(changes.begin(), changes.end(), std::get<1>(k)) == changes.end()) changes.push_back(std::get<1>(k));
    ns.insert(std::get<2>(k));
  }
  // the changes in their usual order (camera moved, added, refocused, marker, kinematics)
  auto order = [](const std::string& c) {
    const std::vector<ChangeKind>& all = allChangeKinds();
    for (std::size_t i = 0; i < all.size(); ++i)
      if (toString(all[i]) == c) return i;
    return all.size();
  };
  std::sort(changes.begin(), changes.end(), [&](const std::string& a, const std::string& b) { return order(a) < order(b); });
  std::ostringstream h;
  if (o.from_true_model)
    h << "<p><b>Refitted from the true first model</b> (<code>from_true_model</code>), not one learned from the "
      << "training samples: what the new samples alone allow, without the learned model's own error.</p>\n";
  h << "<p>Learned from " << o.train_samples << " samples, the world changed, one module re-learned from n new samples; "
    << "ratio of the mean error on " << o.test_samples << " held-out samples of the changed world to the true model's "
    << "on the same samples (1 = the noise floor). Mean over " << o.seeds << " seeds; bars: min to max. Red ticks: "
    << "the targets. A mean above the frame is an open triangle at its top, with its value. n = 0 (the old model; none for a new camera or marker) is in the table only.";
  if (o.bump_scale != 1)
    h << " A moved camera's shift and turn are " << o.bump_scale << " times the issue's bump (1-3 cm, 1-3 degrees).";
  if (samplings.size() > 1 || samplings[0] == SampleChoice::Planned)
    h << " <b>random</b>: the n samples babbled at random (the paper's measure); <b>planned</b>: the n chosen by "
      << "the system, with the old model alone, from " << o.candidates << " babbled configurations of the changed world "
      << "(the most informative for the module first; the known cameras and features stand in for new ones).";
  h << "</p>\n";
  const bool gnuplot = std::system("command -v gnuplot > /dev/null 2>&1") == 0;
  if (gnuplot && !changes.empty()) {
    const std::string data = dir + "/adaptation.dat", png = dir + "/adaptation.png";
    {
      std::ofstream f(data);
      for (const std::string& c : changes)
        for (std::size_t ri = 0; ri < robots.size(); ++ri)
          for (std::size_t si = 0; si < samplings.size(); ++si) {
            f << "# " << c << " " << robots[ri] << " " << toString(samplings[si]) << "\n";
            for (int n : ns) {
              const auto it = acc.find({robots[ri], c, n, samplings[si]});
              if (n == 0 || it == acc.end() || it->second.n == 0) continue;  // n = 0: in the table
              // samples shifted a little per curve (log x), so that the bars do not overlap
              const double x = n * (0.96 + 0.025 * static_cast<double>(ri * samplings.size() + si));
              f << x << " " << it->second.sum / it->second.n << " " << it->second.lo << " " << it->second.hi << "\n";
            }
            f << "\n\n";
          }
    }
    const int cols = 3, rows = (static_cast<int>(changes.size()) + cols - 1) / cols;
    std::ostringstream g;
    g << "set terminal pngcairo size 1200," << 330 * rows << " font 'sans,9'\nset output '" << png << "'\n"
      << "set termoption noenhanced\nset multiplot layout " << rows << "," << cols << "\nset logscale y\n"
      << "set yrange [0.97:3.2]\nset ytics (1, 1.1, 1.2, 1.5, 2, 3)\nset grid ytics\nset logscale x\n"
      << "set xrange [0.8:32]\nset xtics (1, 2, 3, 5, 10, 15, 25)\nset xlabel 'new samples'\n"
      << "set ylabel 'ratio to the floor'\nset key top right\n";
    int block = 0;
    for (std::size_t ci = 0; ci < changes.size(); ++ci) {
      g << "unset arrow\n";
      int k = 0;
      for (const auto& [n, ratio] : targets(changes[ci]))
        g << "set arrow " << ++k << " from " << n * 0.85 << "," << ratio << " to " << n * 1.15 << "," << ratio
          << " nohead lw 2 dt 2 lc rgb '#cc2222'\n";
      g << "set title '" << changes[ci] << "'\nplot 1 with lines dt 2 lc rgb '#555555' notitle";
      for (std::size_t ri = 0; ri < robots.size(); ++ri)
        for (std::size_t si = 0; si < samplings.size(); ++si, ++block)
          g << ", '" << data << "' index " << block << " using 1:($2 > 3.2 ? 1/0 : $2):3:4 with yerrorlines pt "
            << (si ? 6 : 7) << " ps 0.7 lc " << ri + 1 << (si ? " dt 2" : "") << " title '" << robots[ri]
            << (samplings.size() > 1 ? " " + toString(samplings[si]) : std::string()) << "'"
            // a mean above the frame: an open triangle at its top edge, with the mean written
            << ", '' index " << block << " using 1:($2 > 3.2 ? 2.95 : 1/0):(sprintf('%.3g', $2)) with labels point "
            << "pt 8 ps 0.9 lc " << ri + 1 << " tc lt " << ri + 1 << " offset 0,-0.9 font ',8' notitle";
      g << "\n";
    }
    g << "unset multiplot\n";
    const std::string bytes = runGnuplot(g.str(), dir, "adaptation");
    if (!bytes.empty()) h << "<img alt='adaptation curves' src='data:image/png;base64," << base64(bytes) << "'>\n";
    // the refits' forecasts against what was measured, every cell a point (seeds' means)
    const std::string fdata = dir + "/adaptation_forecast.dat";
    bool any = false;
    {
      std::ofstream f(fdata);
      for (const std::string& c : changes) {
        f << "# " << c << "\n";
        for (const auto& [k, a] : acc)
          if (std::get<1>(k) == c && std::get<2>(k) > 0 && a.n > 0 && a.fn > 0) {
            f << a.forecast / a.fn << " " << a.sum / a.n << "\n";
            any = true;
          }
        f << "\n\n";
      }
    }
    if (any) {
      std::ostringstream fg;
      fg << "set terminal pngcairo size 560,480 font 'sans,9'\nset output '" << dir << "/adaptation_forecast.png'\n"
         << "set termoption noenhanced\nset logscale xy\nset xrange [0.98:4]\nset yrange [0.98:4]\n"
         << "set xtics (1, 1.1, 1.2, 1.5, 2, 3)\nset ytics (1, 1.1, 1.2, 1.5, 2, 3)\nset grid\nset size square\n"
         << "set xlabel 'forecast by the refit (ratio to the floor)'\nset ylabel 'measured on held-out samples'\n"
         << "set title 'each cell of the table (the mean over its seeds)'\nset key top left\n"
         << "plot x with lines dt 2 lc rgb '#555555' title 'measured = forecast'";
      for (std::size_t ci = 0; ci < changes.size(); ++ci)
        fg << ", '" << fdata << "' index " << ci << " using 1:2 with points pt 7 ps 0.8 lc " << ci + 1 << " title '"
           << changes[ci] << "'";
      fg << "\n";
      const std::string fbytes = runGnuplot(fg.str(), dir, "adaptation_forecast");
      if (!fbytes.empty())
        h << "<p>What each refit forecast of its own error (from its samples' information and the small-change prior, "
             "at the candidates' configurations), against the error measured on the held-out samples; points above "
             "the line: worse than forecast. Cells beyond the axes (a module its samples do not determine, forecast "
             "far above the floor but below what is measured) are left out.</p>\n<img alt='forecast against "
             "measured' src='data:image/png;base64,"
          << base64(fbytes) << "'>\n";
    }
  } else if (!gnuplot) {
    h << "<p><em>gnuplot is not installed: no figure (install gnuplot-nox); the numbers are below.</em></p>\n";
  }
  h << "<div class='wide'><table><tr><th rowspan='2'>robot</th><th rowspan='2'>change</th><th rowspan='2'>new "
       "samples</th><th colspan='"
    << ns.size() << "' style='text-align:center'>ratio to the floor from n new samples</th></tr>\n<tr>";
  for (int n : ns) h << "<th>n = " << n << "</th>";
  h << "</tr>\n";
  for (const std::string& rb : robots)
    for (const std::string& c : changes)
      for (SampleChoice sc : samplings) {
      h << "<tr><td>" << htmlEscape(rb) << "</td><td>" << htmlEscape(c) << "</td><td style='text-align:left'>"
        << toString(sc) << "</td>";
      for (int n : ns) {
        const auto it = acc.find({rb, c, n, sc});
        if (it == acc.end() || (it->second.n == 0 && it->second.failed.empty())) h << "<td>-</td>";
        else if (it->second.n == 0)
          h << "<td><small><b>no model " << it->second.failed.size() << "</b></small></td>";
        else
          h << "<td>" << fixedText(it->second.sum / it->second.n, 2) << " <small>(" << fixedText(it->second.lo, 2) << "&ndash;"
            << fixedText(it->second.hi, 2) << ")"
            << (it->second.fn ? "<br>forecast " + fixedText(it->second.forecast / it->second.fn, 2) : std::string())
            << (it->second.unplaced ? " &dagger;" + std::to_string(it->second.unplaced) : std::string())
            << (it->second.wide ? "<br>wide " + std::to_string(it->second.wide) : std::string())
            << (it->second.failed.empty() ? std::string() : "<br><b>no model " + std::to_string(it->second.failed.size()) + "</b>")
            << "</small></td>";
      }
      h << "</tr>\n";
    }
  h << "</table></div>\n<p><small>forecast: what the refits forecast of their ratio, from their samples' information "
       "and the small-change prior, at the candidates' configurations (first order; the seeds' mean). "
       "&dagger;k: in k seeds some new features were seen only once in the n samples; the "
       "refit marks them unplaced and, as <code>dvs eval</code> does, they are judged apart (left out of the ratio, "
       "the floor on the same detections). wide k: in k seeds the samples made a change larger than a bump likelier, "
       "and the refit took the small-change prior " << o.prior.wide << " times wider. no model k: in k seeds the "
       "refit gave no model (listed below); the cell's figures are over the other seeds.</small></p>\n";
  // the refits that gave no model, cell by cell in the table's order, with their seeds and the
  // first one's reason (a reader must not take 19 seeds for 20)
  std::ostringstream failed;
  std::size_t nfailed = 0;
  for (const std::string& rb : robots)
    for (const std::string& c : changes)
      for (SampleChoice sc : samplings)
        for (int n : ns) {
          const auto it = acc.find({rb, c, n, sc});
          if (it == acc.end() || it->second.failed.empty()) continue;
          const Acc& a = it->second;
          nfailed += a.failed.size();
          failed << "<tr><td>" << htmlEscape(rb) << "</td><td>" << c << "</td><td>" << toString(sc) << "</td><td>" << n
                 << "</td><td style='text-align:left'>" << a.failed.size() << ":";
          for (std::uint64_t seed : a.failed) failed << " " << seed;
          failed << "</td><td style='text-align:left'>"
                 << htmlEscape(a.failed_why.empty() ? "(no reason given)" : a.failed_why) << "</td></tr>\n";
        }
  if (nfailed)
    h << "<h3>Refits that gave no model (" << nfailed << ")</h3>\n<div class='wide'><table><tr><th>robot</th>"
      << "<th>change</th><th>samples</th><th>n</th><th>seeds</th><th>why (the first of them)</th></tr>\n"
      << failed.str() << "</table></div>\n";
  return h.str();
}

}  // namespace dvs::app
