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

namespace {
// Levenshtein distance, for the nearest option to a misspelled one.
std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// "--dta" -> "--data": the command's long option nearest to an unknown one, when it is near
// (at most 2 edits, and fewer than half its letters); empty otherwise.
std::string nearestOption(const CLI::App& cmd, const std::string& arg) {
  const std::string word = arg.substr(0, arg.find('='));
  std::string best;
  std::size_t best_d = 3;
  for (const CLI::Option* o : cmd.get_options())
    for (const std::string& name : o->get_lnames()) {
      const std::size_t d = editDistance(word, "--" + name);
      if (d < best_d && 2 * d + 2 < word.size()) best = "--" + name, best_d = d;
    }
  return best;
}

// A command line CLI11 refused, told as a person would want it: the command, the options it did
// not know first (in the order given, each with its nearest option), then what CLI11 says;
// exit status 2, as for every other error.
int optionError(const CLI::App& app, const CLI::ParseError& e, const std::vector<std::string>& argv) {
  const std::vector<const CLI::App*> used = app.get_subcommands([](const CLI::App*) { return true; });
  const CLI::App* cmd = nullptr;
  for (const CLI::App* s : used)
    if (s->parsed()) cmd = s;
  const std::string who = cmd ? "dvs " + cmd->get_name() : std::string("dvs");
  std::vector<std::string> unknowns;
  // CLI11 keeps what it did not know in no stable order: take them in the command line's
  std::vector<std::string> left = app.remaining(true);
  for (const std::string& arg : argv) {
    if (std::find(left.begin(), left.end(), arg) == left.end() || arg.size() < 2 || arg[0] != '-') continue;
    const std::string near = cmd ? nearestOption(*cmd, arg) : std::string();
    unknowns.push_back("unknown option '" + arg + "'" + (near.empty() ? "" : " (did you mean " + near + "?)"));
  }
  const std::string unknown = joined(unknowns, ", ");
  const bool extras_only = dynamic_cast<const CLI::ExtrasError*>(&e) != nullptr;
  std::cerr << who << ": error: ";
  if (!unknown.empty()) std::cerr << unknown << (extras_only ? "" : "; ");
  if (unknown.empty() || !extras_only) std::cerr << e.what();
  std::cerr << "\nRun '" << who << " --help' for its options.\n";
  return 2;
}
}  // namespace
}  // namespace dvs::app

int main(int argc, char** argv) {
  using namespace dvs::app;
  dvs::installInterruptCleanup();  // first: every thread started later inherits the signal mask
  CLI::App app{
      "dvs - DurableVS: learn a robot + camera model from joint angles and pixel detections, with no calibration,\n"
      "and servo with it. Run 'dvs COMMAND --help' for the options of one command."};
  app.name("dvs");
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
  if (argc == 1) {  // no command: what the commands are
    std::cerr << app.help();
    return 2;
  }
  // the first word that is not an option must be a command
  if (argv[1][0] != '-' &&
      std::none_of(reg.begin(), reg.end(), [&](const Command& c) { return c.name == argv[1]; })) {
    std::string names;
    for (const Command& c : reg) names += (names.empty() ? "" : ", ") + c.name;
    std::cerr << "dvs: error: unknown command '" << argv[1] << "' (commands: " << names << "; dvs --help)\n";
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    return optionError(app, e, std::vector<std::string>(argv + 1, argv + argc));
  }
  try {
    return run ? run() : 1;
  } catch (const std::exception& e) {
    std::cerr << "dvs: error: " << e.what() << "\n";
    return 2;
  }
}
