// The HTML report of `dvs run`: one self-contained file (plots and images as base64 data
// URIs) with error-versus-step curves per controller (median and quartile band, log scale,
// drawn by gnuplot), final errors, success rates, learning summaries, timings, one camera's
// view at start / target / end, and an animation of one trial (ffmpeg, animated GIF).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "dvs/servo.hpp"

namespace dvs::app {

struct ControllerStats {
  std::string name;
  int trials = 0, converged = 0;
  double success_rate = 0, median_final_px = 0, mean_final_px = 0, median_steps = 0, control_us_mean = 0;
  std::map<std::string, int> reasons;  ///< stop reason -> count
};

/// Statistics of one controller's trials (final errors that are NaN are left out of the
/// means and medians; a trial that never started counts as not converged).
ControllerStats summarizeTrials(const std::string& name, const std::vector<TrialResult>& trials);

struct VariantReport {
  std::string name, robot;
  std::vector<std::string> learning_lines;  ///< stage summaries, warnings
  int samples = 0, rejected = 0;
  double learn_seconds = 0, train_mean_px = 0, test_mean_px = 0, test_median_px = 0;
  double collect_seconds = 0, servo_seconds = 0;
  std::vector<std::string> events;
  std::string calibration;  ///< how the calibrated baseline was calibrated
  std::vector<ControllerStats> stats;
  std::vector<TrialResult> trials;           ///< every controller's trials
  std::string view_caption;
  std::string png_start, png_target, png_end;  ///< PNG bytes (empty: no image)
  std::string gif;                             ///< animated GIF bytes (empty: none)
};

struct RunReport {
  std::string scenario, description, backend;
  unsigned long long seed = 0;
  double seconds = 0;
  std::vector<VariantReport> variants;
};

/// Renders the report; uses `scratch_dir` (must exist) for gnuplot's files. When gnuplot is
/// missing, the report says so in place of the plots.
std::string renderReportHtml(const RunReport& r, const std::string& scratch_dir);

/// PNG of an RGB image with the current detections (green) and target pixels (red crosses)
/// drawn, and a caption. Empty when the image is empty.
std::string drawViewPng(const Image& img, const std::vector<Observation>& current, const std::vector<Observation>& target,
                        int camera, const std::string& caption);

/// An animated GIF of PNG frames (ffmpeg); empty when ffmpeg fails or is missing.
std::string makeGif(const std::vector<std::string>& png_frames, const std::string& scratch_dir, int fps = 8);

std::string base64(const std::string& bytes);

}  // namespace dvs::app
