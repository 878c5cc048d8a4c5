// Joint logs and image time stamps of a real rig (recording.hpp): both log formats, nearest
// time-stamp matching, and every kind of bad row named by file and line.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "dvs/recording.hpp"
#include "test_paths.hpp"

namespace fs = std::filesystem;

namespace dvs::test {
namespace {

class Recording : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(DVS_BINARY_DIR) / "test_scratch" / "recording" / info->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  std::string write(const std::string& name, const std::string& text) const {
    fs::create_directories((dir_ / name).parent_path());
    std::ofstream((dir_ / name).string(), std::ios::binary) << text;
    return (dir_ / name).string();
  }
  /// The message of the FormatError that reading `text` as a joint log throws ("" if none).
  std::string logError(const std::string& name, const std::string& text, const JointLogOptions& o = {}) const {
    const std::string p = write(name, text);
    try {
      readJointLog(p, o);
    } catch (const FormatError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TEST_F(Recording, ReadsCsvWithAndWithoutHeader) {
  const JointLog a = readJointLog(write("a.csv", "t,q0,q1\n0.0,0.1,0.2\n# a comment\n\n0.01,0.11,-0.2\r\n"));
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a.dof, 2);
  EXPECT_DOUBLE_EQ(a.t[1], 0.01);
  EXPECT_DOUBLE_EQ(a.q[1][0], 0.11);
  EXPECT_DOUBLE_EQ(a.q[1][1], -0.2);
  EXPECT_EQ(a.line[1], 5);
  const JointLog b = readJointLog(write("b.txt", "1.5, 1, 2, 3\n1.6, 4, 5, 6\n"));
  ASSERT_EQ(b.size(), 2u);
  EXPECT_EQ(b.dof, 3);
  EXPECT_EQ(b.line[0], 1);
}

TEST_F(Recording, ReadsJsonLines) {
  const JointLog a = readJointLog(write("a.jsonl", "{\"t\":1,\"q\":[0.5,0.25],\"extra\":\"x\"}\n\n{\"t\":2,\"q\":[1,2]}\n"));
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a.dof, 2);
  EXPECT_EQ(a.line[1], 3);
  EXPECT_DOUBLE_EQ(a.q[0][1], 0.25);
  // recognised by content too
  EXPECT_EQ(readJointLog(write("a.log", "{\"t\":1,\"q\":[0.5]}\n")).dof, 1);
}

TEST_F(Recording, BadRowsNameFileAndLine) {
  const std::string gap = logError("gap.csv", "t,q0,q1\n0,1,2\n0.1,,2\n");
  EXPECT_NE(gap.find("gap.csv:3: column 2 (q0) is empty"), std::string::npos) << gap;
  const std::string order = logError("order.csv", "0,1,2\n0.2,1,2\n0.1,1,2\n");
  EXPECT_NE(order.find("order.csv:3: time stamp 0.1 is not after the previous one (0.2 on line 2)"), std::string::npos) << order;
  const std::string repeat = logError("repeat.csv", "0,1,2\n0,1,2\n");
  EXPECT_NE(repeat.find("repeat.csv:2: time stamp 0 is not after"), std::string::npos) << repeat;
  const std::string count = logError("count.csv", "0,1,2\n0.1,1,2,3\n");
  EXPECT_NE(count.find("count.csv:2: 3 joint angles, expected 2 (as on line 1)"), std::string::npos) << count;
  JointLogOptions six;
  six.dof = 6;
  const std::string dof = logError("dof.csv", "0,1,2\n", six);
  EXPECT_NE(dof.find("dof.csv:1: 2 joint angles, expected 6 (--dof)"), std::string::npos) << dof;
  const std::string word = logError("word.csv", "0,1,2\n0.1,1,x\n");
  EXPECT_NE(word.find("word.csv:2: column 3 (q1): 'x' is not a finite number"), std::string::npos) << word;
  const std::string nan = logError("nan.csv", "0,1,2\n0.1,1,nan\n");
  EXPECT_NE(nan.find("nan.csv:2: column 3 (q1)"), std::string::npos) << nan;
  JointLogOptions gaps;
  gaps.max_gap = 0.5;
  const std::string hole = logError("hole.csv", "0,1\n0.1,1\n2.1,1\n", gaps);
  EXPECT_NE(hole.find("hole.csv:3: a gap of 2 s after line 2"), std::string::npos) << hole;
  EXPECT_EQ(logError("fine.csv", "0,1\n0.1,1\n0.5,1\n", gaps), "");
  const std::string jnull = logError("null.jsonl", "{\"t\":0,\"q\":[1,2]}\n{\"t\":1,\"q\":[1,null]}\n");
  EXPECT_NE(jnull.find("null.jsonl:2: \"q[1]\" is null"), std::string::npos) << jnull;
  const std::string jbad = logError("bad.jsonl", "{\"t\":0,\"q\":[1,2]}\n{\"t\":1,\"q\":[1,2\n");
  EXPECT_NE(jbad.find("bad.jsonl:2: malformed JSON"), std::string::npos) << jbad;
  const std::string jorder = logError("order.jsonl", "{\"t\":3,\"q\":[1]}\n{\"t\":1,\"q\":[1]}\n");
  EXPECT_NE(jorder.find("order.jsonl:2: time stamp 1 is not after"), std::string::npos) << jorder;
  EXPECT_NE(logError("empty.csv", "t,q0\n").find("empty.csv: no joint states"), std::string::npos);
  EXPECT_THROW(readJointLog((dir_ / "absent.csv").string()), FormatError);
}

TEST_F(Recording, NearestEntryWithinTolerance) {
  const JointLog log = readJointLog(write("a.csv", "0,0\n0.1,1\n0.2,2\n0.4,3\n"));
  EXPECT_EQ(nearestEntry(log, 0.11, 0.02), 1);
  EXPECT_EQ(nearestEntry(log, 0.19, 0.02), 2);
  EXPECT_EQ(nearestEntry(log, -0.01, 0.02), 0);
  EXPECT_EQ(nearestEntry(log, 0.3, 0.02), -1);   // in the gap
  const JointLog two = readJointLog(write("b.csv", "0.25,0\n0.75,1\n"));
  EXPECT_EQ(nearestEntry(two, 0.5, 0.25), 0);    // a tie goes to the earlier entry, the tolerance is inclusive
  EXPECT_EQ(nearestEntry(two, 0.5, 0.2), -1);
  EXPECT_EQ(nearestEntry(log, 0.45, 0.02), -1);  // after the end
  EXPECT_EQ(nearestEntry(log, 0.41, 0.02), 3);
}

TEST_F(Recording, ImageStampsFromFileOrNames) {
  write("cam/stamps.csv", "file,t\nb.png,2.5\na.png,1.5\n");
  write("cam/a.png", "x");
  write("cam/b.png", "x");
  const auto s = readImageStamps((dir_ / "cam").string());
  ASSERT_EQ(s.size(), 2u);
  EXPECT_DOUBLE_EQ(s[0].t, 1.5);  // in time order
  EXPECT_EQ(fs::path(s[0].path).filename(), "a.png");

  write("named/1712345678.033.png", "x");
  write("named/1712345678.000.JPG", "x");
  write("named/notes.txt", "not an image");
  const auto n = readImageStamps((dir_ / "named").string());
  ASSERT_EQ(n.size(), 2u);
  EXPECT_DOUBLE_EQ(n[1].t, 1712345678.033);

  write("bad/frame_one.png", "x");
  try {
    readImageStamps((dir_ / "bad").string());
    FAIL() << "a name without a time was accepted";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("frame_one.png: no time stamp"), std::string::npos) << e.what();
  }
  write("missing/stamps.csv", "a.png,1\nb.png,2\n");
  write("missing/a.png", "x");
  try {
    readImageStamps((dir_ / "missing").string());
    FAIL() << "a missing image was accepted";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("stamps.csv:2: image 'b.png' does not exist"), std::string::npos) << e.what();
  }
  fs::create_directories(dir_ / "none");
  EXPECT_THROW(readImageStamps((dir_ / "none").string()), FormatError);
  EXPECT_THROW(readImageStamps((dir_ / "nowhere").string()), FormatError);
}

}  // namespace
}  // namespace dvs::test
