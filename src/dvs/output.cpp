#include "dvs/output.hpp"

#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "dvs/formats.hpp"

namespace fs = std::filesystem;

namespace dvs {
namespace {

// Leaked on purpose: the cleanup thread may use them while static destructors run.
std::mutex& registryMutex() {
  static auto* m = new std::mutex;
  return *m;
}
std::set<std::string>& registry() {
  static auto* r = new std::set<std::string>;
  return *r;
}

std::string kindOf(mode_t m) {
  if (S_ISDIR(m)) return "a folder";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISSOCK(m)) return "a socket";
  return "not a regular file";
}

std::string parentOf(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  return p.empty() ? "." : p.string();
}

void checkNotAnInput(const struct stat& st, const std::string& path, const std::vector<std::string>& inputs,
                     const std::string& option) {
  for (const std::string& in : inputs) {
    struct stat si {};
    if (::stat(in.c_str(), &si) == 0 && si.st_dev == st.st_dev && si.st_ino == st.st_ino)
      throw std::invalid_argument(option + " " + path + ": is the input " + in +
                                  "; refusing to overwrite an input (write to another path)");
  }
}

void checkParent(const std::string& path, const std::string& option) {
  const std::string dir = parentOf(path);
  struct stat sd {};
  if (::stat(dir.c_str(), &sd) != 0 || !S_ISDIR(sd.st_mode))
    throw std::invalid_argument(option + " " + path + ": the folder " + dir + " does not exist");
}

}  // namespace

void checkOutputPath(const std::string& path, const std::vector<std::string>& inputs, const std::string& option) {
  if (path.empty()) throw std::invalid_argument(option + ": empty path");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode))
      throw std::invalid_argument(option + " " + path + ": is " + kindOf(st.st_mode) +
                                  ", not a regular file; refusing to replace it (give a file path)");
    checkNotAnInput(st, path, inputs, option);
    return;
  }
  if (errno != ENOENT) throw std::invalid_argument(option + " " + path + ": " + std::strerror(errno));
  checkParent(path, option);
}

void checkOutputFolder(const std::string& path, const std::vector<std::string>& inputs, const std::string& option) {
  if (path.empty()) throw std::invalid_argument(option + ": empty path");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode))
      throw std::invalid_argument(option + " " + path + ": is " +
                                  (S_ISREG(st.st_mode) ? std::string("a file") : kindOf(st.st_mode)) +
                                  ", not a folder; refusing to replace it");
    checkNotAnInput(st, path, inputs, option);
    return;
  }
  if (errno != ENOENT) throw std::invalid_argument(option + " " + path + ": " + std::strerror(errno));
}

void checkDistinctOutputs(const std::vector<std::pair<std::string, std::string>>& outputs) {
  std::vector<std::string> canon(outputs.size());
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    if (outputs[i].second.empty()) continue;
    std::error_code ec;
    canon[i] = fs::weakly_canonical(fs::absolute(outputs[i].second, ec), ec).string();
    if (ec) canon[i] = outputs[i].second;
    for (std::size_t k = 0; k < i; ++k)
      if (!canon[k].empty() && canon[k] == canon[i])
        throw std::invalid_argument(outputs[i].first + " " + outputs[i].second + ": the same file as " +
                                    outputs[k].first + " " + outputs[k].second + "; give each output its own path");
  }
}

bool isPlainName(const std::string& s) {
  return !s.empty() && s.size() <= 64 && s[0] != '.' && s[0] != '-' &&
         s.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-.") == std::string::npos;
}

void installInterruptCleanup() {
  static bool installed = false;
  if (installed) return;
  installed = true;
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread([set] {
    int sig = 0;
    while (sigwait(&set, &sig) != 0) {
    }
    std::lock_guard<std::mutex> lock(registryMutex());  // no commit is half done
    for (const std::string& p : registry()) {
      std::error_code ec;
      fs::remove_all(p, ec);
      std::fprintf(stderr, "dvs: interrupted: removed %s\n", p.c_str());
    }
    std::fprintf(stderr, "dvs: interrupted by signal %d (%s)\n", sig, strsignal(sig));
    std::fflush(stderr);
    ::_exit(128 + sig);
  }).detach();
}

ScopedTemporary::ScopedTemporary(std::string path) : path_(std::move(path)) {
  std::lock_guard<std::mutex> lock(registryMutex());
  registry().insert(path_);
}

ScopedTemporary::~ScopedTemporary() {
  if (!active_) return;
  std::lock_guard<std::mutex> lock(registryMutex());
  registry().erase(path_);
  std::error_code ec;
  fs::remove_all(path_, ec);
}

void ScopedTemporary::commitTo(const std::string& target) {
  std::lock_guard<std::mutex> lock(registryMutex());
  if (std::rename(path_.c_str(), target.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    throw std::runtime_error(target + ": cannot move the temporary " + path_ + " into place: " + why);
  }
  registry().erase(path_);
  active_ = false;
}

void ScopedTemporary::publishInto(const std::string& target) {
  std::lock_guard<std::mutex> lock(registryMutex());
  std::error_code ec;
  if (!fs::exists(target, ec)) {
    if (std::rename(path_.c_str(), target.c_str()) != 0)
      throw std::runtime_error(target + ": cannot move " + path_ + " into place: " + std::strerror(errno));
  } else {
    for (const fs::directory_entry& e : fs::directory_iterator(path_)) {
      const fs::path to = fs::path(target) / e.path().filename();
      if (e.is_directory() && fs::is_directory(to)) fs::remove_all(to);
      if (std::rename(e.path().c_str(), to.c_str()) != 0)
        throw std::runtime_error(to.string() + ": cannot move " + e.path().string() + " into place: " +
                                 std::strerror(errno));
    }
    fs::remove_all(path_, ec);
  }
  registry().erase(path_);
  active_ = false;
}

void ScopedTemporary::release() {
  std::lock_guard<std::mutex> lock(registryMutex());
  registry().erase(path_);
  active_ = false;
}

std::string temporaryPathFor(const std::string& path) {
  std::string p = path;
  const std::string name = fs::path(p).filename().string();
  if (p.empty() || p.back() == '/' || name == "." || name == "..") {  // beside the folder, not inside
    p = fs::absolute(p).lexically_normal().string();
    while (p.size() > 1 && p.back() == '/') p.pop_back();
  }
  return p + ".tmp." + std::to_string(::getpid());
}

int removeStaleTemporaries(const std::string& prefix) {
  const fs::path p(prefix);
  const std::string dir = parentOf(prefix), stem = p.filename().string();
  int removed = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= stem.size() || name.compare(0, stem.size(), stem) != 0) continue;
    const std::string digits = name.substr(stem.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(digits));
    if (pid == ::getpid() || pid <= 0) continue;
    if (::kill(pid, 0) == 0 || errno != ESRCH) continue;  // still running (or not ours to judge)
    std::error_code rec;
    if (fs::remove_all(it->path(), rec) > 0 && !rec) ++removed;
  }
  return removed;
}

void writeFileAtomic(const std::string& path, const std::string& content) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    throw std::runtime_error(path + ": is " + kindOf(st.st_mode) + ", not a regular file; refusing to replace it");
  removeStaleTemporaries(path + ".tmp.");
  ScopedTemporary tmp(temporaryPathFor(path));
  {
    std::ofstream out(tmp.path(), std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path + ": cannot write (cannot create " + tmp.path() + ")");
    out << content;
    out.flush();
    if (!out) throw std::runtime_error(path + ": write failed (disk full?)");
  }
  tmp.commitTo(path);
}

}  // namespace dvs
