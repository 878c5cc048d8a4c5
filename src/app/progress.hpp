// The one progress bar of the dvs tool (learn, collect, run): a line on stderr redrawn in
// place, only when stderr is a terminal; the core reports progress through callbacks and
// never prints.
#pragma once

#include <algorithm>
#include <cstdio>
#include <string>

namespace dvs::app {

class ProgressBar {
 public:
  /// Draws only when `on` (a terminal, and not --quiet).
  explicit ProgressBar(bool on) : on_(on) {}
  ~ProgressBar() { finish(); }
  /// Redraws "  label [#####.....] done/total detail"; `label` names the work ("collect",
  /// "servo", a learning stage).
  void draw(const std::string& label, long done, long total, const std::string& detail = "") {
    if (!on_) return;
    const int w = 30;
    const int k = total > 0 ? static_cast<int>(w * std::min(done, total) / total) : w;
    std::fprintf(stderr, "\r  %-8s [%s%s] %ld/%ld %-40.40s", label.c_str(), std::string(static_cast<std::size_t>(k), '#').c_str(),
                 std::string(static_cast<std::size_t>(w - k), '.').c_str(), done, total, detail.c_str());
    std::fflush(stderr);
    drawn_ = true;
  }
  /// Ends the line (before other output, or when the work is done).
  void finish() {
    if (on_ && drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
  }

 private:
  bool on_;
  bool drawn_ = false;
};

}  // namespace dvs::app
