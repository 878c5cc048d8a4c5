// dvs: learn, evaluate and use DurableVS models; simulate, servo and report.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <unistd.h>

#include "commands.hpp"
#include "dvs/output.hpp"

namespace dvs::app {
std::vector<Command>& commandRegistry() {
  static std::vector<Command> r;
  return r;
}
bool stderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }
}  // namespace dvs::app

int main(int argc, char** argv) {
  using namespace dvs::app;
  dvs::installInterruptCleanup();  // first: every thread started later inherits the signal mask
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
  // the first word that is not an option must be a command
  if (argc > 1 && argv[1][0] != '-' &&
      std::none_of(reg.begin(), reg.end(), [&](const Command& c) { return c.name == argv[1]; })) {
    std::string names;
    for (const Command& c : reg) names += (names.empty() ? "" : ", ") + c.name;
    std::cerr << "dvs: error: unknown command '" << argv[1] << "' (commands: " << names << "; dvs --help)\n";
    return 2;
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
