// Reading JSON input files with errors that say where (internal: the readers of models, nets,
// targets and JSON Lines files share it).
//
// Every error is a dvs::FormatError reading "FILE:LINE: ...": a syntax error as
// dvs::jsonSyntaxError names it, and a value nlohmann refuses in valid syntax (a number beyond
// a double, 1e999) with the key that holds it ("\"cameras[1].fx\": bad JSON value ...").
#pragma once

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "dvs/formats.hpp"

namespace dvs {

/// Parses `text`, read from `path`. `line` > 0: `text` is that line of a JSON Lines file, and
/// errors name it; 0: `text` is the whole file, and errors name the line of `text` they are on.
nlohmann::json parseJsonText(const std::string& text, const std::string& path, std::size_t line = 0);

/// Reads the whole file `path` and parses it (parseJsonText). `kind` names it when it cannot
/// be opened ("PATH: cannot open KIND file").
nlohmann::json readJsonFile(const std::string& path, const std::string& kind);

/// The whole contents of the file `path`; "PATH: cannot open KIND file" when it cannot be opened.
std::string readWholeFile(const std::string& path, const std::string& kind);

}  // namespace dvs
