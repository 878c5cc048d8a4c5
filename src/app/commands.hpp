// Registry of dvs subcommands. Each cmd_*.cpp defines one command and registers it with a
// static CommandRegistrar, so adding a command touches no other file.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace dvs {
struct LearnProgress;
}

namespace dvs::app {

/// A command adds itself to the CLI app and returns the function to run when chosen.
/// The function returns the process exit code; it may throw (main prints the message).
struct Command {
  std::string name;
  std::function<std::function<int()>(CLI::App& sub)> setup;
  std::string description;
};

std::vector<Command>& commandRegistry();

struct CommandRegistrar {
  CommandRegistrar(std::string name, std::string description, std::function<std::function<int()>(CLI::App&)> setup) {
    commandRegistry().push_back({std::move(name), std::move(setup), std::move(description)});
  }
};

/// True when stderr is a terminal (progress bars are drawn only then).
bool stderrIsTerminal();

/// The learner's progress drawn on stderr: its lines, and a redrawn progress line when stderr
/// is a terminal (for dvs::LearnOptions::progress).
std::function<void(const dvs::LearnProgress&)> learnProgressOnStderr();

/// The strings of `items` with `sep` between them (a message's list).
inline std::string joined(const std::vector<std::string>& items, const std::string& sep) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? sep : std::string()) + items[i];
  return out;
}

}  // namespace dvs::app
