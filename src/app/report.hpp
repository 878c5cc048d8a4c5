// The HTML report of `dvs run`: one self-contained file (plots and images as base64 data
// URIs) with error-versus-step curves per controller (median and quartile band, log scale,
// drawn by gnuplot), final errors, success rates, learning summaries, timings, one camera's
// view at start / target / end, and an animation of one trial (ffmpeg, animated GIF).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dvs/runner.hpp"

namespace dvs::app {

/// Renders the report; uses `scratch_dir` (must exist) for gnuplot's files. When gnuplot is
/// missing, the report says so in place of the plots.
std::string renderReportHtml(const RunResult& r, const std::string& scratch_dir);

/// PNG of an RGB image with the current detections (green) and target pixels (red crosses)
/// drawn, and a caption. Empty when the image is empty.
std::string drawViewPng(const Image& img, const std::vector<Observation>& current, const std::vector<Observation>& target,
                        int camera, const std::string& caption);

/// An animated GIF of PNG frames (ffmpeg); empty when ffmpeg fails or is missing.
std::string makeGif(const std::vector<std::string>& png_frames, const std::string& scratch_dir, int fps = 8);

std::string base64(const std::string& bytes);

/// A string quoted for sh (for the gnuplot and ffmpeg command lines).
std::string shellQuote(const std::string& s);

/// Writes a gnuplot script to `dir`/`name`.gp and runs it (its output appended to
/// `dir`/gnuplot.log); returns the bytes of the PNG it was told to write, `dir`/`name`.png
/// (empty when gnuplot fails).
std::string runGnuplot(const std::string& script, const std::string& dir, const std::string& name);

/// The bytes of a file (empty when it cannot be read).
std::string readFile(const std::string& path);

/// Text made safe for HTML (&, <, >, and ' for attribute values).
std::string htmlEscape(const std::string& s);

/// The CSS every report page starts with (dvs run, dvs adapt, dvs paper): the text keeps a margin
/// in a narrow window, an image is never wider than the page, and a table wider than the page
/// scrolls in its box (<div class='wide'>), so that the page itself never scrolls sideways
/// (looked at in headless chromium at 800 px).
inline constexpr const char* kPageCss =
    "body{padding:0 1em}img{max-width:100%;height:auto;box-sizing:border-box}div.wide{overflow-x:auto}"
    "td:first-child,th:first-child{text-align:left}";

/// x for a person, with `digits` digits after the point: "n/a" when x is NaN, "inf" or "-inf".
std::string fixedText(double x, int digits = 2);

/// x as a JSON number, or null when it is not finite (JSON has no NaN or infinity).
nlohmann::json jsonNumber(double x);
/// A durable event's module as JSON: its name, or null when it has none.
nlohmann::json jsonModule(const std::optional<DurableModule>& m);
/// A JSON array of jsonNumber(x) for each x.
nlohmann::json jsonNumbers(const std::vector<double>& xs);

}  // namespace dvs::app
