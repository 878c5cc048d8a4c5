#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "dvs/evaluate.hpp"

namespace dvs::app {
namespace {

double quantile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double x = p * (v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(x));
  const std::size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (x - i) * (v[j] - v[i]);
}

/// A controller's colour ("#rrggbb") and its line (colour and dash) in every plot of a run, by
/// its place in the scenario: the same controller is the same line throughout, and one whose
/// line lies on another's (two controllers converging alike) still shows through its dashes.
const char* controllerColor(std::size_t i) {
  static const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
  return colors[i % 5];
}
std::string controllerLine(std::size_t i) {
  return "lc rgb '" + std::string(controllerColor(i)) + "' dt " + std::to_string(i % 5 + 1);
}

/// Error-vs-step curves of one variant: per controller median and quartile band (trials
/// padded with their last finite error). Returns PNG bytes or "".
std::string plotCurves(const VariantResult& v, const std::string& dir, const std::string& tag) {
  std::ostringstream plot;
  plot << "set terminal pngcairo size 900,480 font 'sans,10'\nset output '" << dir << "/curves_" << tag << ".png'\n"
       << "set logscale y\nset xlabel 'control step'\nset ylabel 'mean feature error (px)'\nset grid\n"
       << "set key top right\nset title 'Feature error vs step: median and quartile band (" << v.name << ")'\n";
  std::vector<std::string> parts;
  for (std::size_t si = 0; si < v.stats.size(); ++si) {
    const ControllerStats& st = v.stats[si];
    std::vector<const TrialResult*> ts;
    std::size_t len = 0;
    for (const TrialResult& t : v.trials)
      if (t.controller == st.name && !t.error_px.empty()) {
        ts.push_back(&t);
        len = std::max(len, t.error_px.size());
      }
    if (ts.empty()) continue;
    const std::string data = dir + "/curve_" + tag + "_" + std::to_string(si) + ".dat";
    std::ofstream f(data);
    for (std::size_t k = 0; k < len; ++k) {
      std::vector<double> e;
      for (const TrialResult* t : ts) {
        double last = std::nan("");
        for (std::size_t i = 0; i < t->error_px.size() && i <= k; ++i)
          if (std::isfinite(t->error_px[i])) last = t->error_px[i];
        if (std::isfinite(last)) e.push_back(std::max(last, 1e-3));
      }
      if (e.empty()) continue;
      f << k << " " << median(e) << " " << quantile(e, 0.25) << " " << quantile(e, 0.75) << "\n";
    }
    parts.push_back("'" + data + "' using 1:3:4 with filledcurves fc rgb '" + controllerColor(si) +
                    "' fs transparent solid 0.12 notitle");
    parts.push_back("'" + data + "' using 1:2 with lines lw 2 " + controllerLine(si) + " title '" + st.name + "'");
  }
  if (parts.empty()) return {};
  parts.push_back("1 with lines lw 1 dt 3 lc rgb '#555555' title 'converged (1 px)'");
  plot << "plot ";
  for (std::size_t i = 0; i < parts.size(); ++i) plot << (i ? ", \\\n  " : "") << parts[i];
  plot << "\n";
  return runGnuplot(plot.str(), dir, "curves_" + tag);
}

/// Final-error distribution per controller (box of quartiles drawn as candlesticks).
std::string plotFinals(const VariantResult& v, const std::string& dir, const std::string& tag) {
  const std::string data = dir + "/finals_" + tag + ".dat";
  std::ofstream f(data);
  int i = 0;
  for (const ControllerStats& st : v.stats) {
    std::vector<double> e;
    for (const TrialResult& t : v.trials)
      if (t.controller == st.name && std::isfinite(t.final_px)) e.push_back(std::max(t.final_px, 1e-3));
    if (e.empty()) {
      ++i;
      continue;
    }
    // its colour in the other plots, as gnuplot's "rgb variable" takes it: 0xRRGGBB
    const long rgb = std::strtol(controllerColor(static_cast<std::size_t>(i)) + 1, nullptr, 16);
    f << i << " " << quantile(e, 0) << " " << quantile(e, 0.25) << " " << median(e) << " " << quantile(e, 0.75) << " "
      << quantile(e, 1) << " \"" << st.name << "\" " << rgb << "\n";
    ++i;
  }
  f.close();
  std::ostringstream plot;
  plot << "set terminal pngcairo size 900,360 font 'sans,10'\nset output '" << dir << "/finals_" << tag << ".png'\n"
       << "set logscale y\nset ylabel 'final error (px)'\nset grid ytics\n"
       << "set ytics (0.05, 0.1, 0.2, 0.3, 0.5, 1, 2, 3, 5, 10, 20, 50, 100, 200, 500)\nset boxwidth 0.4\nset xrange [-0.6:"
       << (static_cast<int>(v.stats.size()) - 0.4) << "]\nset title 'Final feature error per trial: min, quartiles, max ("
       << v.name << ")'\nplot '" << data
       << "' using 1:3:2:6:5:8:xticlabels(7) with candlesticks whiskerbars lw 1.5 lc rgb variable notitle, '' using 1:4:4:4:4 with "
          "candlesticks lt -1 lw 2 notitle\n";
  return runGnuplot(plot.str(), dir, "finals_" + tag);
}

/// The durable controller's timeline: each camera's error per frame against the detector's
/// threshold, the changes of the world, detections and refits, and the task error below.
std::string plotTimeline(const VariantResult& v, const std::string& dir, const std::string& tag) {
  const DurableLog& log = v.durable_log;
  if (log.frames.empty()) return {};
  const std::string data = dir + "/timeline_" + tag + ".dat";
  std::size_t cams = 0;
  for (const DurableFrame& f : log.frames) cams = std::max(cams, f.camera_px.size());
  {
    std::ofstream f(data);
    for (const DurableFrame& fr : log.frames) {
      f << fr.frame << " " << fr.threshold_px << " " << (std::isfinite(fr.task_px) ? std::max(fr.task_px, 1e-2) : NAN);
      for (std::size_t c = 0; c < cams; ++c)
        f << " " << (c < fr.camera_px.size() && std::isfinite(fr.camera_px[c]) ? std::max(fr.camera_px[c], 1e-2) : NAN);
      f << "\n";
    }
  }
  std::ostringstream plot;
  plot << "set terminal pngcairo size 1000,620 font 'sans,10'\nset output '" << dir << "/timeline_" << tag << ".png'\n"
       << "set termoption noenhanced\nset datafile missing 'nan'\nset multiplot layout 2,1\nset logscale y\nset grid ytics\nset key outside right\n";
  // a dashed line at each change (the controller's first frame after it), labelled
  int k = 0;
  for (const ChangeResult& c : v.changes) {
    const long at = c.frame;
    if (at < 0 || at > log.frames.back().frame) continue;
    ++k;
    plot << "set arrow " << k << " from " << at << ", graph 0 to " << at << ", graph 1 nohead dt 2 lc rgb '#aa3333'\n"
         << "set label " << k << " '" << toString(c.kinds) << "' at " << at
         << ", graph 0.95 left offset 0.3,0 font ',8' tc rgb '#aa3333'\n";
  }
  std::string marks = dir + "/timeline_events_" + tag + ".dat";
  {
    std::ofstream f(marks);
    using A = DurableAction;
    for (const DurableEvent& e : log.events)
      if (e.what == A::Detected || e.what == A::Refit || e.what == A::Escalated || e.what == A::Failed)
        f << e.frame << " " << (e.what == A::Detected ? 0 : e.what == A::Refit ? 1 : 2) << "\n";
  }
  plot << "set title 'durable: median error per camera and frame, under the model it had (" << v.name << ")'\n"
       << "set ylabel 'px'\nset yrange [0.02:300]\nplot '" << data << "' using 1:2 with lines dt 3 lw 2 lc rgb '#555555' title 'threshold'";
  // the cameras by name: the learned model's, then those the controller learned on the way
  std::vector<std::string> names;
  for (const Camera& c : v.learned.cameras) names.push_back(c.name);
  for (const DurableEvent& e : log.events)
    if (e.module == DurableModule::NewCamera)
      for (const std::string& n : e.cameras)
        if (std::find(names.begin(), names.end(), n) == names.end()) names.push_back(n);
  for (std::size_t c = 0; c < cams; ++c)
    plot << ", '' using 1:" << 4 + c << " with lines lw 1 title '"
         << (c < names.size() ? names[c] : "camera " + std::to_string(c)) << "'";
  const char* kinds[] = {"detected", "refit", "escalated or failed"};
  const int symbols[] = {7, 9, 5};
  for (int a = 0; a < 3; ++a)
    plot << ", '" << marks << "' using 1:($2==" << a << " ? 0.03 : 1/0) with points pt " << symbols[a]
         << " ps 1.2 lc rgb '#000000' title '" << kinds[a] << "'";
  plot << "\n";
  plot << "unset label\nset title 'durable: error to the target it servoed to (trials one after another)'\nset xlabel 'frame'\n"
       << "set yrange [0.05:1000]\nplot '" << data << "' using 1:3 with lines lw 1 lc rgb '#1f5fa8' title 'task error', "
       << "1 with lines dt 2 lc rgb '#555555' title 'converged (1 px)'\nunset multiplot\n";
  return runGnuplot(plot.str(), dir, "timeline_" + tag);
}

/// Final error of every trial, trial after trial, one curve per controller, the changes marked.
std::string plotTrialFinals(const VariantResult& v, const std::string& dir, const std::string& tag) {
  const std::string data = dir + "/trialfinals_" + tag + ".dat";
  {
    std::ofstream f(data);
    for (const ControllerStats& st : v.stats) {
      f << "# " << st.name << "\n";
      for (const TrialResult& t : v.trials)
        if (t.controller == st.name) f << t.trial << " " << (std::isfinite(t.final_px) ? std::max(t.final_px, 1e-2) : NAN) << "\n";
      f << "\n\n";
    }
  }
  std::ostringstream plot;
  plot << "set terminal pngcairo size 1000,380 font 'sans,10'\nset output '" << dir << "/trialfinals_" << tag << ".png'\n"
       << "set termoption noenhanced\nset datafile missing 'nan'\nset logscale y\nset grid ytics\nset key outside right\nset xlabel 'trial'\n"
       << "set ylabel 'final error (px)'\nset title 'Final error of each trial; dashed: a change of the world (" << v.name << ")'\n";
  int k = 0;
  for (const ChangeResult& c : v.changes) {
    ++k;
    const double x = c.step > 0 ? c.trial : c.trial - 0.5;  // during a trial: at it
    plot << "set arrow " << k << " from " << x << ", graph 0 to " << x
         << ", graph 1 nohead dt 2 lc rgb '#aa3333'\n";
  }
  plot << "plot ";
  for (std::size_t i = 0; i < v.stats.size(); ++i)
    plot << (i ? ", " : "") << "'" << data << "' index " << i << " using 1:2 with linespoints pt 7 ps 0.6 "
         << controllerLine(i) << " title '" << v.stats[i].name << "'";
  plot << ", 1 with lines dt 3 lc rgb '#555555' title 'converged (1 px)'\n";
  return runGnuplot(plot.str(), dir, "trialfinals_" + tag);
}

/// The per-change table of a run with changes during the task.
void changesTable(std::ostringstream& h, const VariantResult& v) {
  h << "<h3>Changes during the task</h3>\n<p>How <code>" << htmlEscape(v.durable_controller.empty() ? "(no durable controller)" : v.durable_controller)
    << "</code> handled each change: frames from the change until it was named, the module it re-learned first (green when "
       "it is the module that changed) and the one that held (when another), the frames its refits used, their time, and the mean error on "
    << (v.changes.empty() ? 0 : v.changes.front().heldout)
    << " held-out samples of the changed world, drawn at the end of the change's stretch of trials: the true model (the "
       "floor), the learned model without adaptation (on the cameras and features it knows), and the durable controller's "
       "model, with the ratio its last refit forecast (on the poses the task went to before the change).</p>\n"
       "<div class='scroll'><table class='compact'><tr><th rowspan='2'>change (when)</th>"
       "<th colspan='2' style='text-align:center'>detection</th><th colspan='4' style='text-align:center'>re-learning</th>"
       "<th colspan='5' style='text-align:center'>held-out error (px)</th>"
       "<th colspan='2' style='text-align:center'>trials after it</th></tr>\n<tr><th>named after (frames)</th><th>module first</th>"
       "<th>module held</th><th>refits / escalations</th><th>frames used</th><th>time (ms)</th><th>floor</th>"
       "<th>unadapted</th><th>durable</th><th>ratio</th><th>forecast</th><th>converged</th><th>outcome</th></tr>\n";
  for (const ChangeResult& c : v.changes) {
    const bool right = c.module_first == c.expected_module;
    // the module held has a column of its own
    const bool adapted = c.outcome == ChangeOutcome::Adapted;
    const std::string outcome = adapted ? std::string(toString(c.outcome)) : c.outcomeText();
    h << "<tr><td>" << htmlEscape(c.description) << "<br><small>"
      << atTrialText(c.trial, c.step) << "</small></td><td>"
      << (c.detected_after_frames < 0 ? std::string("never") : std::to_string(c.detected_after_frames)) << "</td><td class='"
      << (right ? "ok" : "bad") << "'>" << (c.module_first ? toString(*c.module_first) : "-") << "</td><td>"
      << (!c.module ? std::string("-")
                    : c.module == c.module_first ? std::string("<span style='color:#888'>the same</span>")
                                                 : std::string(toString(*c.module)))
      << (c.prior_scale > 1 ? "<br><small>moved further than a bump: prior " + fixedText(c.prior_scale, 0) + "x wider</small>" : "")
      << (c.stopped == DurableStop::None ? "" : "<br><small>stopped: " + std::string(toString(c.stopped)) + "</small>")
      << "</td><td>" << c.refits << " / " << c.escalations << "</td><td>" << c.samples_used << "</td><td>"
      << fixedText(1000 * c.refit_seconds, 1) << "</td><td>" << fixedText(c.floor_px, 3) << "</td><td>" << fixedText(c.stale_px, 2)
      << "</td><td>" << fixedText(c.after_px, 3) << "</td><td class='" << (c.ratioAfter() <= 1.2 ? "ok" : "bad") << "'>"
      << fixedText(c.ratioAfter(), 2) << "</td><td>" << fixedText(c.forecast_ratio, 2) << "</td><td>" << c.converged_after << " / " << c.trials_after << "</td><td class='"
      << (adapted ? "ok" : "bad") << "' style='text-align:left'>" << htmlEscape(outcome)
      << "</td></tr>\n";
  }
  h << "</table></div>\n";
  if (!v.durable_log.events.empty()) {
    h << "<details><summary>Everything the durable controller did (" << v.durable_log.events.size()
      << " events)</summary><div class='wide'><table><tr><th>frame</th><th>trial</th><th>what</th><th>module</th>"
         "<th>cameras</th><th>frames</th><th>before px</th><th>after px</th><th>detail</th></tr>\n";
    for (const DurableEvent& e : v.durable_log.events) {
      std::string cams;
      for (const std::string& c : e.cameras) cams += (cams.empty() ? "" : ", ") + c;
      h << "<tr><td>" << e.frame << "</td><td>" << e.trial << "</td><td>" << toString(e.what) << "</td><td>" << toString(e.module)
        << "</td><td>" << htmlEscape(cams) << "</td><td>" << e.samples << "</td><td>" << fixedText(e.before_px, 3) << "</td><td>"
        << fixedText(e.after_px, 3) << "</td><td style='text-align:left'>" << htmlEscape(e.detail) << "</td></tr>\n";
    }
    h << "</table></div></details>\n";
  }
}

std::string imgTag(const std::string& bytes, const std::string& mime, const std::string& alt, int width = 0) {
  if (bytes.empty()) return "<p><em>(" + htmlEscape(alt) + ": not available)</em></p>";
  return "<img alt='" + htmlEscape(alt) + "' " + (width ? "width='" + std::to_string(width) + "' " : std::string()) +
         "src='data:" + mime + ";base64," + base64(bytes) + "'>";
}

}  // namespace

std::string readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

std::string shellQuote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

std::string runGnuplot(const std::string& script, const std::string& dir, const std::string& name) {
  const std::string gp = dir + "/" + name + ".gp";
  std::ofstream(gp) << script;
  const std::string cmd = "gnuplot " + shellQuote(gp) + " >> " + shellQuote(dir + "/gnuplot.log") + " 2>&1";
  if (std::system(cmd.c_str()) != 0) return {};
  return readFile(dir + "/" + name + ".png");
}

std::string htmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '\'') o += "&#39;";
    else o += c;
  }
  return o;
}

std::string fixedText(double x, int digits) {
  if (std::isnan(x)) return "n/a";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << x;
  return os.str();
}

nlohmann::json jsonNumber(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

nlohmann::json jsonModule(const std::optional<DurableModule>& m) {
  return m ? nlohmann::json(toString(*m)) : nlohmann::json(nullptr);
}

nlohmann::json jsonNumbers(const std::vector<double>& xs) {
  nlohmann::json a = nlohmann::json::array();
  for (const double x : xs) a.push_back(jsonNumber(x));
  return a;
}

std::string base64(const std::string& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(in[i]) << 16) | (static_cast<unsigned char>(in[i + 1]) << 8) |
                       static_cast<unsigned char>(in[i + 2]);
    out += t[(v >> 18) & 63];
    out += t[(v >> 12) & 63];
    out += t[(v >> 6) & 63];
    out += t[v & 63];
  }
  if (i < in.size()) {
    unsigned v = static_cast<unsigned char>(in[i]) << 16;
    if (i + 1 < in.size()) v |= static_cast<unsigned char>(in[i + 1]) << 8;
    out += t[(v >> 18) & 63];
    out += t[(v >> 12) & 63];
    out += i + 1 < in.size() ? t[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string drawViewPng(const Image& img, const std::vector<Observation>& current, const std::vector<Observation>& target,
                        int camera, const std::string& caption) {
  if (img.width <= 0 || img.height <= 0 || img.rgb.size() != static_cast<std::size_t>(img.width * img.height * 3))
    return {};
  cv::Mat rgb(img.height, img.width, CV_8UC3, const_cast<std::uint8_t*>(img.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  // Sized for the report, which shows a 640-pixel view a third of the page wide (about half
  // size) and the animation at 3/4: the caption reads like the page's small print there.
  const double s = img.width / 640.0;
  const int thick = std::max(1, static_cast<int>(std::lround(2 * s)));
  for (const Observation& o : target)
    if (o.camera == camera)
      cv::drawMarker(bgr, cv::Point2d(o.u, o.v), cv::Scalar(40, 40, 230), cv::MARKER_CROSS,
                     std::max(8, static_cast<int>(std::lround(20 * s))), thick);
  for (const Observation& o : current)
    if (o.camera == camera)
      cv::circle(bgr, cv::Point2d(o.u, o.v), std::max(3, static_cast<int>(std::lround(6 * s))), cv::Scalar(60, 200, 60), thick);
  // A long caption (dvs detect's overlays name the file and the joint log's line) is made
  // smaller until it fits the width.
  const int margin = static_cast<int>(std::lround(8 * s));
  double font = 0.85 * s;
  int baseline = 0;
  const int wide = cv::getTextSize(caption, cv::FONT_HERSHEY_SIMPLEX, font, thick, &baseline).width;
  if (wide > img.width - 2 * margin) font *= static_cast<double>(img.width - 2 * margin) / wide;
  font = std::max(font, 0.35);
  const int bar = std::max(16, static_cast<int>(std::lround(40 * font)));  // 34 px at 640 px wide
  cv::rectangle(bgr, cv::Point(0, 0), cv::Point(img.width, bar), cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(bgr, caption, cv::Point(margin, bar * 3 / 4), cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255),
              font < 0.6 ? 1 : thick, cv::LINE_AA);
  std::vector<unsigned char> buf;
  cv::imencode(".png", bgr, buf);
  return std::string(buf.begin(), buf.end());
}

std::string makeGif(const std::vector<std::string>& frames, const std::string& dir, int fps) {
  if (frames.empty()) return {};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    std::ostringstream name;
    name << dir << "/frame_" << std::setw(4) << std::setfill('0') << i << ".png";
    std::ofstream(name.str(), std::ios::binary) << frames[i];
  }
  const std::string out = dir + "/trial.gif";
  const std::string cmd = "ffmpeg -y -loglevel error -framerate " + std::to_string(fps) + " -i " +
                          shellQuote(dir + "/frame_%04d.png") +
                          " -vf 'scale=480:-1:flags=lanczos,split[a][b];[a]palettegen=max_colors=64[p];[b][p]paletteuse' "
                          "-loop 0 " + shellQuote(out) + " > " + shellQuote(dir + "/ffmpeg.log") + " 2>&1";
  if (std::system(cmd.c_str()) != 0) return {};
  return readFile(out);
}

std::string renderReportHtml(const RunResult& r, const std::string& dir) {
  const bool have_gnuplot = std::system("command -v gnuplot > /dev/null 2>&1") == 0;
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>DurableVS run: " << htmlEscape(r.scenario)
    << "</title>\n<style>" << kPageCss << "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}"
       "th{background:#eee}td:first-child{text-align:left}.ok{color:#1a7f1a}.bad{color:#b22}"
       "img{border:1px solid #ccc}.views img{width:32%}code{background:#f4f4f4}"
       ".scroll{overflow-x:auto;width:min(96vw,1400px);margin-left:calc(50% - min(48vw,700px))}"
       ".scroll table{margin:1em auto}table.compact td,table.compact th{padding:3px 5px;font-size:0.85em}"
       "table.compact td:first-child{min-width:14em}</style></head><body>\n";
  h << "<h1>DurableVS run: " << htmlEscape(r.scenario) << "</h1>\n";
  if (!r.description.empty()) h << "<p>" << htmlEscape(r.description) << "</p>\n";
  h << "<p>Seed <code>" << r.seed << "</code>, world <code>" << htmlEscape(r.backend) << "</code>, total time "
    << fixedText(r.seconds, 1) << " s. Converged = mean feature error below the tolerance for the settle steps.</p>\n";
  int vi = 0;
  for (const VariantResult& v : r.variants) {
    const std::string tag = std::to_string(vi++);
    h << "<h2>" << htmlEscape(v.name) << " (robot " << htmlEscape(v.robot) << ")</h2>\n";
    if (!v.events.empty()) {
      h << "<p>World changes:</p><ul>";
      for (const auto& e : v.events) h << "<li>" << htmlEscape(e) << "</li>";
      h << "</ul>\n";
    }
    if (!v.calibration.empty()) h << "<p>Calibrated baseline: " << htmlEscape(v.calibration) << "</p>\n";
    h << "<h3>Servo results</h3>\n<div class='wide'><table><tr><th>controller</th><th>trials</th><th>converged</th>"
         "<th>success rate</th><th>median final px</th><th>mean final px</th><th>median steps</th>"
         "<th>control step (us)</th><th>stop reasons</th></tr>\n";
    for (const ControllerStats& s : v.stats) {
      std::map<std::string, int> named;  // in the order of their names
      for (const auto& [why, n] : s.reasons) named[toString(why.first, why.second)] = n;
      std::string reasons;
      for (const auto& kv : named) reasons += (reasons.empty() ? "" : ", ") + kv.first + " " + std::to_string(kv.second);
      h << "<tr><td>" << htmlEscape(s.name) << "</td><td>" << s.trials << "</td><td>" << s.converged << "</td><td class='"
        << (s.success_rate >= 0.96 ? "ok" : "bad") << "'>" << fixedText(100 * s.success_rate, 0) << "%</td><td>"
        << fixedText(s.median_final_px, 3) << "</td><td>" << fixedText(s.mean_final_px, 3) << "</td><td>" << fixedText(s.median_steps, 0)
        << "</td><td>" << fixedText(s.control_us_mean, 0) << "</td><td>" << htmlEscape(reasons) << "</td></tr>\n";
    }
    h << "</table></div>\n";
    if (!v.changes.empty()) {
      changesTable(h, v);
      if (have_gnuplot) {
        h << imgTag(plotTimeline(v, dir, tag), "image/png", "durable timeline") << "\n";
        h << imgTag(plotTrialFinals(v, dir, tag), "image/png", "final error per trial") << "\n";
      }
    }
    if (have_gnuplot) {
      h << imgTag(plotCurves(v, dir, tag), "image/png", "error curves") << "\n";
      h << imgTag(plotFinals(v, dir, tag), "image/png", "final errors") << "\n";
    } else {
      h << "<p><em>gnuplot is not installed: no plots (install gnuplot-nox).</em></p>\n";
    }
    h << "<h3>Learning</h3>\n<p>" << v.samples << " samples collected in " << fixedText(v.collect_seconds, 1)
      << " s; learned in " << fixedText(v.learn_seconds, 1) << " s; " << v.learn.rejected
      << " observations rejected as outliers. Training mean error " << fixedText(v.learn.train_mean_px, 3)
      << " px; held-out reconstruction error mean " << fixedText(v.test_mean_px, 3) << " px, median "
      << fixedText(v.test_median_px, 3) << " px";
    if (std::isfinite(v.learn.forecastMeanPx())) {
      h << " (forecast from the training data alone: " << fixedText(v.learn.expected_ratio, 3)
        << "x the detection noise's mean of " << fixedText(forecastMeanPx(v.learn.noise_px, 1.0), 3) << " px, that is "
        << fixedText(v.learn.forecastMeanPx(), 3) << " px";
      // per camera: the whole can hide a camera that sees the marker in few samples
      const std::vector<double>& cr = v.learn.camera_expected_ratio;
      if (cr.size() > 1 && cr.size() == v.learned.cameras.size())
        for (std::size_t c = 0; c < cr.size(); ++c)
          h << (c ? ", " : "; per camera: ") << htmlEscape(v.learned.cameras[c].name) << " " << fixedText(cr[c], 3) << "x";
      h << ")";
    }
    h << ". Servo trials took " << fixedText(v.servo_seconds, 1) << " s.";
    if (!v.collect_rounds.empty()) {
      h << " Collected until the forecast was 1.05x the noise floor:";
      for (std::size_t k = 0; k < v.collect_rounds.size(); ++k) {
        const CollectRound& c = v.collect_rounds[k];
        h << (k ? "; " : " ") << c.samples << " samples, forecast " << fixedText(c.expected_ratio, 3) << "x";
        if (c.samples_for_105 > c.samples) h << " (asked for " << c.samples_for_105 << ")";
      }
      h << ".";
    }
    h << "</p>\n<pre>";
    if (!v.learned_ok) h << htmlEscape("learning failed: " + v.learn_error) << "\n";
    for (const StageSummary& st : v.learn.stages) h << htmlEscape(st.brief()) << "\n";
    for (const std::string& w : v.learn.warnings) h << htmlEscape("warning: " + w) << "\n";
    h << "</pre>\n";
    auto png = [&](const ViewFrame& f) { return drawViewPng(f.image, f.detections, v.view_target, v.view_camera, f.caption); };
    const std::string png_start = png(v.view_start), png_target = png(v.view_goal), png_end = png(v.view_end);
    std::vector<std::string> frames;
    for (const ViewFrame& f : v.animation) frames.push_back(png(f));
    for (int i = 0; i < 6 && !frames.empty(); ++i) frames.push_back(frames.back());  // linger on the end
    const std::string gif = frames.empty() ? std::string() : makeGif(frames, dir);
    if (!png_start.empty() || !gif.empty()) {
      h << "<h3>One trial, seen by one camera</h3>\n<p>" << htmlEscape(v.view_caption)
        << " Green circles: detections; red crosses: the target.</p>\n<div class='views'>"
        << imgTag(png_start, "image/png", "start") << " " << imgTag(png_target, "image/png", "target") << " "
        << imgTag(png_end, "image/png", "end") << "</div>\n";
      if (!gif.empty()) h << "<p>Animation of the trial:</p>" << imgTag(gif, "image/gif", "animation") << "\n";
    }
  }
  h << "<p style='color:#777'>Written by <code>dvs run</code>. Every number above is in summary.json; every step of every "
       "trial in trials.csv.</p></body></html>\n";
  return h.str();
}

}  // namespace dvs::app
