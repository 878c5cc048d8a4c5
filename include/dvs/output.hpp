// Safe outputs: every file a command writes goes through here.
//
// - An output path is checked before the work starts (checkOutputPath): it must be a new path
//   in an existing folder, or a regular file; never a device, FIFO, socket or folder (renaming
//   a temporary over /dev/null would replace the device), and never one of the inputs.
// - Files are written to a temporary beside the target and renamed into place
//   (writeFileAtomic in formats.hpp); a temporary is registered while it exists, so that
//   SIGINT, SIGTERM or SIGHUP remove it (installInterruptCleanup), and one left behind by a
//   SIGKILL is removed by the next write to the same path (its PID is no longer running).
// Errors are std::invalid_argument (a refused path) or std::runtime_error (an I/O failure),
// both naming the option and the path.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace dvs {

/// Refuses `path` as an output file unless it is absent (its folder existing) or a regular
/// file, and is not the same file (same device and inode) as any of `inputs`. `option`
/// names the argument in the message ("--out"). Throws std::invalid_argument.
void checkOutputPath(const std::string& path, const std::vector<std::string>& inputs = {},
                     const std::string& option = "--out");

/// The same for an output folder: absent (created later) or a folder; not an input file.
void checkOutputFolder(const std::string& path, const std::vector<std::string>& inputs = {},
                       const std::string& option = "--out");

/// Refuses two outputs that name the same path (after resolving "." "..", symbolic links and
/// the current folder), e.g. `--out a.jsonl --test-out ./a.jsonl`. Each entry is {option, path};
/// empty paths are skipped. Throws std::invalid_argument naming both options.
void checkDistinctOutputs(const std::vector<std::pair<std::string, std::string>>& outputs);

/// True for a name that may become part of a file name or generated XML (a camera, robot or
/// variant name): 1 to 64 of A-Z a-z 0-9 _ - . , not starting with '.' or '-'.
bool isPlainName(const std::string& name);

/// Blocks SIGINT, SIGTERM and SIGHUP in the calling thread (call it first in main, before any
/// thread starts, so every thread inherits the mask) and starts a thread that, on one of them,
/// removes every registered temporary and ends the process with status 128 + signal.
void installInterruptCleanup();

/// Registers `path` (a file or a folder) for removal on an interrupting signal while alive.
class ScopedTemporary {
 public:
  explicit ScopedTemporary(std::string path);
  ~ScopedTemporary();  ///< unregisters; removes the path unless committed
  ScopedTemporary(const ScopedTemporary&) = delete;
  ScopedTemporary& operator=(const ScopedTemporary&) = delete;
  const std::string& path() const { return path_; }
  /// Renames the temporary to `target` (atomic within a file system), holding the lock the
  /// signal cleanup takes, so an interruption sees either the temporary or the result.
  /// Throws std::runtime_error naming `target` on failure.
  void commitTo(const std::string& target);
  /// For a temporary folder: moves its entries into the folder `target` (one rename when
  /// `target` does not exist; else one rename per entry, replacing an entry of the same name),
  /// holding the cleanup lock, then removes the temporary. Throws std::runtime_error.
  void publishInto(const std::string& target);
  /// Unregisters without removing (the caller moved the contents elsewhere).
  void release();

 private:
  std::string path_;
  bool active_ = true;
};

/// "PATH.tmp.PID" for this process (a folder's path is first made absolute and normal, with no
/// trailing '/', so that its temporary lies beside it: "runs/a/" -> "/abs/runs/a.tmp.PID").
std::string temporaryPathFor(const std::string& path);

/// Removes "PREFIX<PID>" entries beside `prefix` (files or folders) whose PID is not a running
/// process: the remains of a killed run. Returns how many were removed.
int removeStaleTemporaries(const std::string& prefix);

}  // namespace dvs
