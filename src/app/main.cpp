// dvs: learn, evaluate and use DurableVS models; simulate, servo and report.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <unistd.h>

#include "commands.hpp"

namespace dvs::app {
std::vector<Command>& commandRegistry() {
  static std::vector<Command> r;
  return r;
}
bool stderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }
}  // namespace dvs::app

int main(int argc, char** argv) {
  using namespace dvs::app;
  CLI::App app{
      "dvs - DurableVS: learn a robot + camera model from joint angles and pixel detections, with no calibration,\n"
      "and servo with it. Run 'dvs COMMAND --help' for the options of one command."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "dvs 0.1.0");
  auto& reg = commandRegistry();
  std::sort(reg.begin(), reg.end(), [](const Command& a, const Command& b) { return a.name < b.name; });
  std::function<int()> run;
  for (Command& c : reg) {
    CLI::App* sub = app.add_subcommand(c.name, c.description);
    auto fn = c.setup(*sub);
    sub->callback([fn, &run] { run = fn; });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return run ? run() : 1;
  } catch (const std::exception& e) {
    std::cerr << "dvs: error: " << e.what() << "\n";
    return 2;
  }
}
