// Outputs (dvs/output.hpp): paths checked before the work, atomic writes a reader never sees
// half done, temporaries removed on an interrupting signal or by the next run when their
// writer died, and names that may become file names.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "dvs/formats.hpp"
#include "dvs/output.hpp"
#include "scratch_dir.hpp"

namespace fs = std::filesystem;

namespace dvs::test {
namespace {

class Output : public ScratchDir {
 protected:
  Output() : ScratchDir("output") {}
};

// Outputs: a device, FIFO or folder is refused, never replaced; an input is never overwritten.
TEST_F(Output, OutputPathsAreCheckedBeforeTheWork) {
  EXPECT_THROW(checkOutputPath("/dev/null"), std::invalid_argument);
  EXPECT_THROW(writeFileAtomic("/dev/null", "x"), std::runtime_error);
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
  ASSERT_EQ(::mkfifo(path("fifo").c_str(), 0600), 0);
  try {
    checkOutputPath(path("fifo"), {}, "--truth-out");
    ADD_FAILURE() << "a FIFO accepted as an output";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--truth-out " + path("fifo") + ": is a FIFO"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_fifo(path("fifo")));
  fs::create_directories(path("folder"));
  EXPECT_THROW(checkOutputPath(path("folder")), std::invalid_argument);
  checkOutputFolder(path("folder"));
  checkOutputFolder(path("new_folder"));
  const std::string in = write("in.jsonl", "data");
  EXPECT_THROW(checkOutputPath(path("./in.jsonl"), {in}), std::invalid_argument);
  EXPECT_THROW(checkOutputFolder(in), std::invalid_argument);
  checkOutputPath(path("other.jsonl"), {in});
  checkOutputPath(in);  // a regular file that is no input may be replaced
  EXPECT_THROW(checkOutputPath(path("no/such/x.json")), std::invalid_argument);
  EXPECT_THROW(checkDistinctOutputs({{"--out", path("a")}, {"--test-out", path("./a")}}), std::invalid_argument);
  checkDistinctOutputs({{"--out", path("a")}, {"--test-out", ""}, {"--truth-out", path("b")}});
}

// A temporary left by a killed writer (its PID no longer runs) is removed by the next write;
// one of a running process is not.
TEST_F(Output, StaleTemporariesOfDeadWritersAreRemoved) {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);
  write("m.json.tmp." + std::to_string(child), "half");
  write("m.json.tmp.1", "pid 1 runs");  // init: alive
  write("m.json.tmp.x1", "not a temporary of ours");
  writeFileAtomic(path("m.json"), "whole");
  EXPECT_EQ(files(), (std::vector<std::string>{"m.json", "m.json.tmp.1", "m.json.tmp.x1"}));
}

// SIGTERM while a temporary exists: the process removes it and ends with status 128 + 15.
TEST_F(Output, InterruptRemovesRegisteredTemporaries) {
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const std::string tmp = path("out.json.tmp.child"), folder = path("run.tmp.child");
  const pid_t child = ::fork();
  if (child == 0) {
    installInterruptCleanup();
    ScopedTemporary t(tmp), f(folder);
    std::ofstream(tmp) << "half written";
    fs::create_directories(folder + "/inner");
    std::ofstream(folder + "/inner/x") << "x";
    const char c = 1;
    if (::write(ready[1], &c, 1) != 1) ::_exit(3);
    for (;;) ::pause();
  }
  ASSERT_GT(child, 0);
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  EXPECT_TRUE(fs::exists(tmp));
  ::kill(child, SIGTERM);
  int st = 0;
  ASSERT_EQ(::waitpid(child, &st, 0), child);
  ::close(ready[0]);
  ::close(ready[1]);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGTERM);
  EXPECT_FALSE(fs::exists(tmp));
  EXPECT_FALSE(fs::exists(folder));
}

// ---------------------------------------------------------------------------------------------
// Atomic writes

TEST_F(Output, AtomicWriteLeavesNoTemporaryFile) {
  writeFileAtomic(path("a.txt"), "first");
  writeFileAtomic(path("a.txt"), "second, longer");
  std::ifstream in(path("a.txt"));
  std::string s;
  std::getline(in, s);
  EXPECT_EQ(s, "second, longer");
  EXPECT_EQ(files(), std::vector<std::string>{"a.txt"});
}

TEST_F(Output, FailedAtomicWriteKeepsTheOldTarget) {
  // Into a folder that does not exist: throws naming the path, creates nothing.
  const std::string nowhere = path("no/such/folder/m.json");
  try {
    writeFileAtomic(nowhere, "x");
    ADD_FAILURE() << "no error writing into a missing folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(nowhere), std::string::npos) << e.what();
  }
  // The target is a (non-empty) folder: the rename fails; the folder is untouched and no
  // temporary file is left.
  fs::create_directories(path("target"));
  write("target/inside", "keep");
  EXPECT_THROW(writeFileAtomic(path("target"), "new content"), std::runtime_error);
  EXPECT_TRUE(fs::is_directory(path("target")));
  EXPECT_EQ(files(), std::vector<std::string>{"target"});
}

// A reader never sees a half-written target: while one thread rewrites the file with two
// large, self-checking contents, another reads it and always finds one of them, whole.
TEST_F(Output, ReaderNeverSeesAHalfWrittenFile) {
  const std::string target = path("big.txt");
  const std::string a = std::string(1 << 20, 'a') + "END-A", b = std::string(1 << 19, 'b') + "END-B";
  writeFileAtomic(target, a);
  std::atomic<bool> done{false};
  std::atomic<int> reads{0}, torn{0};
  std::thread reader([&] {
    while (!done.load() || reads.load() < 20) {
      std::ifstream in(target, std::ios::binary);
      std::stringstream s;
      s << in.rdbuf();
      const std::string t = s.str();
      if (t != a && t != b) ++torn;
      ++reads;
    }
  });
  for (int i = 0; i < 60; ++i) writeFileAtomic(target, i % 2 ? a : b);
  done = true;
  reader.join();
  EXPECT_EQ(torn.load(), 0) << "of " << reads.load() << " reads";
  EXPECT_GE(reads.load(), 20);
  EXPECT_EQ(files(), std::vector<std::string>{"big.txt"});
}

TEST_F(Output, TemporariesLieBesideTheirTargetAndFoldersArePublishedWhole) {
  const std::string pid = std::to_string(::getpid());
  EXPECT_EQ(temporaryPathFor(path("m.json")), path("m.json") + ".tmp." + pid);
  EXPECT_EQ(temporaryPathFor(path("run") + "/"), path("run") + ".tmp." + pid);  // no trailing '/'
  write("run_old", "");
  fs::create_directories(path("run"));
  write("run/keep.txt", "old");
  write("run/report.html", "old");
  {
    ScopedTemporary t(temporaryPathFor(path("run")));
    fs::create_directories(t.path());
    std::ofstream(t.path() + "/report.html") << "new";
    std::ofstream(t.path() + "/summary.json") << "{}";
    t.publishInto(path("run"));
  }
  std::ifstream in(path("run/report.html"));
  std::string s;
  in >> s;
  EXPECT_EQ(s, "new");  // replaced
  EXPECT_TRUE(fs::exists(path("run/keep.txt")));  // an entry the run did not write stays
  EXPECT_TRUE(fs::exists(path("run/summary.json")));
  EXPECT_EQ(files(), (std::vector<std::string>{"run", "run_old"}));  // no temporary left
  {
    ScopedTemporary dropped(path("x.tmp"));
    write("x.tmp", "half");
  }  // not committed: removed
  EXPECT_FALSE(fs::exists(path("x.tmp")));
}

TEST(OutputNames, PlainNamesOnly) {
  for (const char* ok : {"left", "cam_2", "ur5-a.b", "A9"}) EXPECT_TRUE(isPlainName(ok)) << ok;
  for (const char* bad : {"", ".hidden", "-x", "a/b", "a b", "<cam>", "x\\y"}) EXPECT_FALSE(isPlainName(bad)) << bad;
  EXPECT_TRUE(isPlainName(std::string(64, 'a')));
  EXPECT_FALSE(isPlainName(std::string(65, 'a')));
}

}  // namespace
}  // namespace dvs::test
