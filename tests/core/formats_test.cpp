// Dataset and model files (FORMATS.md): round trips, every kind of bad input, atomic writes.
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

#include <nlohmann/json.hpp>

#include "dvs/formats.hpp"
#include "dvs/json_file.hpp"
#include "scratch_dir.hpp"
#include "test_models.hpp"

namespace fs = std::filesystem;

namespace dvs::test {
namespace {

// Scratch files under test_scratch/formats/<test name>.
class Formats : public ScratchDir {
 protected:
  Formats() : ScratchDir("formats") {}
};

const char* kHeader =
    R"({"format":"durablevs-dataset/1","dof":2,"features":3,"cameras":[{"name":"left","width":640,"height":480},{"name":"right","width":320,"height":240}]})";

// Reading `text` as a dataset throws a FormatError whose message starts with "FILE:LINE:" and
// contains `needle`.
::testing::AssertionResult datasetFails(const std::string& file, int line, const std::string& needle) {
  try {
    readDataset(file);
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    const std::string where = file + ":" + std::to_string(line) + ":";
    if (msg.rfind(where, 0) != 0)
      return ::testing::AssertionFailure() << "message does not start with " << where << ": " << msg;
    if (msg.find(needle) == std::string::npos)
      return ::testing::AssertionFailure() << "message lacks \"" << needle << "\": " << msg;
    return ::testing::AssertionSuccess() << msg;
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure() << "threw a non-FormatError: " << e.what();
  }
  return ::testing::AssertionFailure() << "no error for " << file;
}

::testing::AssertionResult modelFails(const std::string& file, const std::string& needle) {
  try {
    readModel(file);
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    if (msg.rfind(file + ":", 0) != 0)
      return ::testing::AssertionFailure() << "message does not start with " << file << ": " << msg;
    if (msg.find(needle) == std::string::npos)
      return ::testing::AssertionFailure() << "message lacks \"" << needle << "\": " << msg;
    return ::testing::AssertionSuccess() << msg;
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure() << "threw a non-FormatError: " << e.what();
  }
  return ::testing::AssertionFailure() << "no error for " << file;
}

// ---------------------------------------------------------------------------------------------
// Round trips

TEST_F(Formats, DatasetRoundTrip) {
  Dataset d;
  d.dof = 7;
  d.features = 5;
  d.cameras = {{"a", 640, 480}, {"b", 1280, 720}, {"c with \"quotes\"", 100, 50}};
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int s = 0; s < 20; ++s) {
    Sample smp;
    smp.q = randomJoints(7, 3.0, rng);
    smp.t = s == 0 ? 0.0 : 0.1 * s;
    if (s % 7 != 3)  // some samples see nothing
      for (int k = 0; k < 6; ++k) smp.obs.push_back({k % 3, (k + s) % 5, 300 + 100 * u(rng), 200 + 50 * u(rng)});
    d.samples.push_back(smp);
  }
  writeDataset(path("d.jsonl"), d);
  const Dataset r = readDataset(path("d.jsonl"));
  ASSERT_EQ(r.dof, 7);
  ASSERT_EQ(r.features, 5);
  ASSERT_EQ(r.numCameras(), 3);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(r.cameras[c].name, d.cameras[c].name);
    EXPECT_EQ(r.cameras[c].width, d.cameras[c].width);
    EXPECT_EQ(r.cameras[c].height, d.cameras[c].height);
  }
  ASSERT_EQ(r.samples.size(), d.samples.size());
  EXPECT_EQ(r.numObservations(), d.numObservations());
  for (std::size_t s = 0; s < d.samples.size(); ++s) {
    EXPECT_EQ(r.samples[s].q, d.samples[s].q) << "joints are written with 17 digits: exact";
    EXPECT_NEAR(r.samples[s].t, d.samples[s].t, 1e-9);
    ASSERT_EQ(r.samples[s].obs.size(), d.samples[s].obs.size());
    for (std::size_t k = 0; k < d.samples[s].obs.size(); ++k) {
      const Observation &a = r.samples[s].obs[k], &b = d.samples[s].obs[k];
      EXPECT_EQ(a.camera, b.camera);
      EXPECT_EQ(a.feature, b.feature);
      // Pixels are written with 10 significant digits: < 1e-6 px for images below 10^4 px.
      EXPECT_NEAR(a.u, b.u, 1e-6);
      EXPECT_NEAR(a.v, b.v, 1e-6);
    }
  }
  EXPECT_EQ(files(), std::vector<std::string>{"d.jsonl"});
}

TEST_F(Formats, DatasetReaderAcceptsFormatsExtras) {
  // Unknown keys ignored, blank lines skipped, a sample with nothing detected, "t" read.
  const std::string f = write("d.jsonl", std::string(kHeader) +
                                             "\n\n{\"q\":[0.5,-1],\"obs\":[[1,2,10.5,20.25]],\"t\":3.5,\"extra\":{}}\n"
                                             "{\"q\":[0,0],\"obs\":[]}\n");
  const Dataset d = readDataset(f);
  ASSERT_EQ(d.samples.size(), 2u);
  EXPECT_EQ(d.samples[0].q, Eigen::Vector2d(0.5, -1));
  EXPECT_EQ(d.samples[0].t, 3.5);
  ASSERT_EQ(d.samples[0].obs.size(), 1u);
  EXPECT_EQ(d.samples[0].obs[0].camera, 1);
  EXPECT_EQ(d.samples[0].obs[0].feature, 2);
  EXPECT_EQ(d.samples[0].obs[0].u, 10.5);
  EXPECT_EQ(d.samples[0].obs[0].v, 20.25);
  EXPECT_TRUE(d.samples[1].obs.empty());
}

TEST_F(Formats, ModelRoundTrip) {
  const Model m = makeModel(baxterDh(), 3, 6, 9);
  writeModel(path("m.json"), m, R"({"gauge":"test","format":"overwritten"})");
  const Model r = readModel(path("m.json"));
  ASSERT_EQ(r.dof(), m.dof());
  ASSERT_EQ(r.numFeatures(), m.numFeatures());
  ASSERT_EQ(r.numCameras(), m.numCameras());
  // nlohmann writes doubles that read back exactly.
  EXPECT_EQ(r.toParams(), m.toParams());
  for (int c = 0; c < m.numCameras(); ++c) {
    EXPECT_EQ(r.cameras[c].name, m.cameras[c].name);
    EXPECT_EQ(r.cameras[c].width, m.cameras[c].width);
    EXPECT_EQ(r.cameras[c].height, m.cameras[c].height);
  }
  std::ifstream in(path("m.json"));
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("\"gauge\""), std::string::npos) << "extra keys are merged in";
  EXPECT_NE(text.str().find("\"durablevs-model/1\""), std::string::npos);
  EXPECT_EQ(files(), std::vector<std::string>{"m.json"});
}

// A camera with a lens makes the file durablevs-model/2 (a reader of format 1 refuses it by
// name) and its distortion reads back exactly; a distortion in a format-1 file is refused with
// its key, not read as a pinhole camera.
TEST_F(Formats, DistortedModelIsFormat2) {
  Model m = makeModel(ur5Dh(), 2, 4, 3);
  m.cameras[1].distortion = Eigen::Vector4d(-0.21, 0.05, 0.0013, -0.0004);
  writeModel(path("lens.json"), m);
  const Model r = readModel(path("lens.json"));
  EXPECT_EQ(r.toParams(), m.toParams());
  EXPECT_FALSE(r.cameras[0].distorted());
  std::ifstream in(path("lens.json"));
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("\"durablevs-model/2\""), std::string::npos);
  std::string v1 = text.str();
  v1.replace(v1.find("durablevs-model/2"), 17, "durablevs-model/1");
  std::ofstream(path("lens1.json")) << v1;
  try {
    readModel(path("lens1.json"));
    FAIL() << "a distortion in a format-1 model was read";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("cameras[1].distortion"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// Bad datasets: each names the file and the line.

TEST_F(Formats, DatasetMalformedJson) {
  const std::string f = write("d.jsonl", std::string(kHeader) + "\n{\"q\":[0,0],\"obs\":[]}\n{\"q\":[0,0],\"obs\":[}\n");
  EXPECT_TRUE(datasetFails(f, 3, "malformed JSON"));
  const std::string g = write("g.jsonl", "{\"format\":\"durablevs-dataset/1\",\"dof\":2,\n");
  EXPECT_TRUE(datasetFails(g, 1, "malformed JSON"));
  // Lines are counted in the file as it is, blank lines included.
  const std::string b = write("b.jsonl", std::string(kHeader) + "\n\n{\"q\":[0,0],\"obs\":[]}\n{\"q\":[0,0]\n");
  EXPECT_TRUE(datasetFails(b, 4, "malformed JSON"));
}

TEST(JsonSyntaxError, NamesTheColumnInItsLineAndNotNlohmannsPosition) {
  // a file: the error on its third line, at the 3rd character ("oops")
  const std::string text = "{\"a\": [1,\n  2,\n  oops]}";
  std::size_t line = 0;
  std::string message;
  try {
    [[maybe_unused]] const auto parsed = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    message = dvs::jsonSyntaxError(text, e.byte, e.what(), line);
  }
  EXPECT_EQ(line, 3u);
  EXPECT_EQ(message.rfind("malformed JSON at column 3: syntax error", 0), 0u) << message;
  EXPECT_EQ(message.find("line"), std::string::npos) << message;
  EXPECT_EQ(message.find("json.exception"), std::string::npos) << message;
  // one line of JSON Lines, cut short: the column after its last character
  const std::string cut = "{\"q\":[0,0";
  try {
    [[maybe_unused]] const auto parsed = nlohmann::json::parse(cut);
  } catch (const nlohmann::json::parse_error& e) {
    message = dvs::jsonSyntaxError(cut, e.byte, e.what(), line);
  }
  EXPECT_EQ(line, 1u);
  EXPECT_EQ(message.rfind("malformed JSON at column " + std::to_string(cut.size() + 1) + ": ", 0), 0u) << message;
}

// A JSON file (a target, a network, a model) says where it is wrong: the line of a syntax error,
// and the line and key of a value nlohmann refuses in valid syntax; a JSON Lines line keeps its
// own line number.
TEST_F(Formats, AJsonFileNamesTheLineAndKeyOfWhatItRefuses) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const dvs::FormatError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  const std::string big = write("big.json", "{\"obs\": [\n  [0, 1, 3.5, 4],\n  [0, 2, 1e999, 4]\n]}\n");
  const std::string m = message([&] { (void)dvs::readJsonFile(big, "target"); });
  EXPECT_EQ(m.rfind(big + ":3: \"obs[1][2]\": bad JSON value", 0), 0u) << m;
  const std::string cut = write("cut.json", "{\"obs\": [\n  [0, 1, 3.5, 4],\n  [0, 2,\n");
  const std::string c = message([&] { (void)dvs::readJsonFile(cut, "target"); });
  EXPECT_EQ(c.rfind(cut + ":4: malformed JSON at column 1", 0), 0u) << c;
  const std::string none = path("absent.json");
  EXPECT_EQ(message([&] { (void)dvs::readJsonFile(none, "target"); }), none + ": cannot open target file");
  const std::string l = message([&] { (void)dvs::parseJsonText("{\"q\":[0,-1e999]}", "d.jsonl", 7); });
  EXPECT_EQ(l.rfind("d.jsonl:7: \"q[1]\": bad JSON value", 0), 0u) << l;
}

TEST_F(Formats, DatasetWrongFormatTag) {
  EXPECT_TRUE(datasetFails(write("d.jsonl", R"({"format":"durablevs-model/1","dof":2,"features":3,"cameras":[]})"), 1,
                           "durablevs-dataset/1"));
  EXPECT_TRUE(datasetFails(write("e.jsonl", R"({"dof":2,"features":3,"cameras":[]})"), 1, "format"));
  EXPECT_TRUE(datasetFails(write("f.jsonl", "[1,2,3]\n"), 1, "object"));
}

TEST_F(Formats, DatasetNonFiniteNumbers) {
  // JSON has no NaN literal: a bare NaN token is malformed JSON; 1e999 overflows to infinity.
  EXPECT_TRUE(datasetFails(write("nan.jsonl", std::string(kHeader) + "\n{\"q\":[0,NaN],\"obs\":[]}\n"), 2, ""));
  EXPECT_TRUE(datasetFails(write("inf.jsonl", std::string(kHeader) + "\n{\"q\":[0,0],\"obs\":[]}\n{\"q\":[1e999,0],\"obs\":[]}\n"),
                           3, "1e999"));
  EXPECT_TRUE(datasetFails(write("ninf.jsonl", std::string(kHeader) + "\n{\"q\":[0,0],\"obs\":[[0,1,-1e999,3]]}\n"), 2,
                           "1e999"));
  EXPECT_TRUE(datasetFails(write("inf_u.jsonl", std::string(kHeader) + "\n{\"q\":[0,0],\"obs\":[[0,1,Infinity,3]]}\n"), 2,
                           ""));
}

TEST_F(Formats, DatasetWrongJointCount) {
  EXPECT_TRUE(datasetFails(write("d.jsonl", std::string(kHeader) + "\n{\"q\":[0,0],\"obs\":[]}\n{\"q\":[0,0,0],\"obs\":[]}\n"),
                           3, "3 joints"));
  EXPECT_TRUE(datasetFails(write("e.jsonl", std::string(kHeader) + "\n{\"q\":[],\"obs\":[]}\n"), 2, "dof 2"));
  EXPECT_TRUE(datasetFails(write("f.jsonl", std::string(kHeader) + "\n{\"obs\":[]}\n"), 2, "\"q\""));
  EXPECT_TRUE(datasetFails(write("g.jsonl", std::string(kHeader) + "\n{\"q\":[0,\"a\"],\"obs\":[]}\n"), 2, "q[1]"));
}

// The corners of square tags: an optional header key, written only when there are some, read
// back as written; a square naming a feature out of range, twice, or in two squares is refused
// with the key that says so.
TEST_F(Formats, DatasetSquaresRoundTripAndAreChecked) {
  Dataset d;
  d.dof = 2;
  d.features = 8;
  d.cameras = {{"a", 640, 480}};
  d.samples.push_back({Eigen::Vector2d(0.1, 0.2), {{0, 5, 10, 20}}, 0});
  writeDataset(path("plain.jsonl"), d);
  EXPECT_TRUE(readDataset(path("plain.jsonl")).squares.empty());
  {
    std::ifstream in(path("plain.jsonl"));
    std::string header;
    std::getline(in, header);
    EXPECT_EQ(header.find("squares"), std::string::npos) << header;
  }
  d.squares = {{0, 1, 2, 3}, {7, 6, 5, 4}};
  writeDataset(path("tags.jsonl"), d);
  const Dataset r = readDataset(path("tags.jsonl"));
  ASSERT_EQ(r.squares.size(), 2u);
  EXPECT_EQ(r.squares[0], (Square{0, 1, 2, 3}));
  EXPECT_EQ(r.squares[1], (Square{7, 6, 5, 4}));

  const std::string head = R"({"format":"durablevs-dataset/1","dof":2,"features":8,"cameras":[{"width":9,"height":9}],"squares":)";
  EXPECT_TRUE(datasetFails(write("range.jsonl", head + "[[0,1,2,8]]}\n"), 1, "squares[0]"));
  EXPECT_TRUE(datasetFails(write("twice.jsonl", head + "[[0,1,2,1]]}\n"), 1, "feature 1 is named twice"));
  EXPECT_TRUE(datasetFails(write("shared.jsonl", head + "[[0,1,2,3],[4,5,6,3]]}\n"), 1, "already a corner of squares[0]"));
  EXPECT_TRUE(datasetFails(write("three.jsonl", head + "[[0,1,2]]}\n"), 1, "squares[0]"));
  EXPECT_TRUE(datasetFails(write("obj.jsonl", head + "{}}\n"), 1, "squares"));
  d.squares = {{0, 1, 2, 9}};
  EXPECT_THROW(writeDataset(path("bad.jsonl"), d), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(path("bad.jsonl")));
}

TEST_F(Formats, DatasetIndexOutOfRange) {
  const std::string s = std::string(kHeader) + "\n{\"q\":[0,0],\"obs\":[[0,0,1,1]]}\n";
  EXPECT_TRUE(datasetFails(write("cam.jsonl", s + "{\"q\":[0,0],\"obs\":[[0,0,1,1],[2,0,1,1]]}\n"), 3, "camera index 2"));
  EXPECT_TRUE(datasetFails(write("camneg.jsonl", s + "{\"q\":[0,0],\"obs\":[[-1,0,1,1]]}\n"), 3, "camera index -1"));
  EXPECT_TRUE(datasetFails(write("feat.jsonl", s + "{\"q\":[0,0],\"obs\":[[1,3,1,1]]}\n"), 3, "feature index 3"));
  EXPECT_TRUE(datasetFails(write("featneg.jsonl", s + "{\"q\":[0,0],\"obs\":[[1,-2,1,1]]}\n"), 3, "feature index -2"));
  EXPECT_TRUE(datasetFails(write("short.jsonl", s + "{\"q\":[0,0],\"obs\":[[1,1,1]]}\n"), 3, "obs[0]"));
  EXPECT_TRUE(datasetFails(write("float.jsonl", s + "{\"q\":[0,0],\"obs\":[[0.5,1,1,1]]}\n"), 3, "camera"));
}

TEST_F(Formats, DatasetBadHeader) {
  EXPECT_TRUE(datasetFails(write("a.jsonl", R"({"format":"durablevs-dataset/1","dof":0,"features":3,"cameras":[{"width":1,"height":1}]})"),
                           1, "dof"));
  EXPECT_TRUE(datasetFails(write("b.jsonl", R"({"format":"durablevs-dataset/1","dof":2,"features":3,"cameras":[]})"), 1,
                           "cameras"));
  EXPECT_TRUE(datasetFails(write("c.jsonl", R"({"format":"durablevs-dataset/1","dof":2,"features":3,"cameras":[{"width":0,"height":1}]})"),
                           1, "width"));
  EXPECT_TRUE(datasetFails(write("d.jsonl", R"({"format":"durablevs-dataset/1","dof":2,"features":0,"cameras":[{"width":1,"height":1}]})"),
                           1, "features"));
}

TEST_F(Formats, DatasetEmptyOrMissingFile) {
  for (const std::string text : {"", "\n\n  \n"}) {
    const std::string f = write("empty.jsonl", text);
    try {
      readDataset(f);
      ADD_FAILURE() << "no error for an empty dataset";
    } catch (const FormatError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(f + ":", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find("empty"), std::string::npos) << e.what();
    }
  }
  try {
    readDataset(path("missing.jsonl"));
    ADD_FAILURE() << "no error for a missing dataset";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(path("missing.jsonl")), std::string::npos) << e.what();
  }
}

// Counts and indices are exact integers in their declared range, checked before anything is
// allocated (issue 12): no 2^32 + 6 read as 6, no 2^64 - 1 read as -1, no 10^8 features.
TEST_F(Formats, DatasetCountsAreExactAndBounded) {
  auto header = [](const std::string& dof, const std::string& features, const std::string& cameras) {
    return R"({"format":"durablevs-dataset/1","dof":)" + dof + R"(,"features":)" + features + R"(,"cameras":)" +
           cameras + "}\n";
  };
  const std::string cam = R"([{"name":"a","width":64,"height":48}])";
  EXPECT_TRUE(datasetFails(write("f.jsonl", header("6", "100000000", cam)), 1, "\"features\": 100000000 out of range (1..1024)"));
  EXPECT_TRUE(datasetFails(write("d.jsonl", header("4294967302", "12", cam)), 1, "\"dof\": 4294967302 out of range"));
  EXPECT_TRUE(datasetFails(write("u.jsonl", header("18446744073709551615", "12", cam)), 1, "18446744073709551615 out of range"));
  EXPECT_TRUE(datasetFails(write("w.jsonl", header("6", "12", R"([{"name":"a","width":4294967936,"height":48}])")), 1,
                           "cameras[0].width\": 4294967936 out of range"));
  std::string many = "[";
  for (int c = 0; c < 2000; ++c) many += (c ? "," : "") + std::string(R"({"name":"c)") + std::to_string(c) + R"(","width":64,"height":48})";
  EXPECT_TRUE(datasetFails(write("c.jsonl", header("6", "12", many + "]")), 1, "2000 cameras, at most 16"));
  EXPECT_TRUE(datasetFails(write("n.jsonl", header("6", "12", R"([{"name":"a","width":64,"height":48},{"name":"a","width":64,"height":48}])")),
                           1, "camera name \"a\" is used twice"));
  EXPECT_TRUE(datasetFails(write("m.jsonl", header("6", "12", R"([{"name":"a","height":48}])")), 1, "missing key \"cameras[0].width\""));
  // indices: exact, in range, whatever their size
  const std::string s = std::string(kHeader) + "\n";
  EXPECT_TRUE(datasetFails(write("ci.jsonl", s + R"({"q":[0,0],"obs":[[4294967296,0,1,1]]})" "\n"), 2, "camera index 4294967296 out of range (0..1)"));
  EXPECT_TRUE(datasetFails(write("fi.jsonl", s + R"({"q":[0,0],"obs":[[0,18446744073709551615,1,1]]})" "\n"), 2,
                           "feature index 18446744073709551615 out of range (0..2)"));
  EXPECT_TRUE(datasetFails(write("fb.jsonl", s + R"({"q":[0,0],"obs":[[0,1e30,1,1]]})" "\n"), 2, "feature index must be an integer"));
  // a joint value no revolute joint has
  EXPECT_TRUE(datasetFails(write("q.jsonl", s + R"({"q":[0,1.2e29],"obs":[]})" "\n"), 2, "is not a joint angle"));
}

TEST_F(Formats, WritersRefuseWhatCannotBeReadBack) {
  Dataset d;
  d.dof = 2;
  d.features = 3;
  d.cameras = {{"left", 640, 480}};
  Sample smp;
  smp.q = Eigen::Vector2d(0.1, 0.2);
  smp.obs = {{0, 1, 10, std::nan("")}};
  d.samples.push_back(smp);
  EXPECT_THROW(writeDataset(path("nan.jsonl"), d), std::invalid_argument);
  d.samples[0].obs[0].v = 20;
  d.samples[0].q[1] = 1e29;
  EXPECT_THROW(writeDataset(path("q.jsonl"), d), std::invalid_argument);
  d.samples[0].q[1] = 0.2;
  writeDataset(path("good.jsonl"), d);
  EXPECT_EQ(readDataset(path("good.jsonl")).samples.size(), 1u);
  Model m = makeModel(ur5Dh(), 2, 3, 1);
  m.cameras[1].fx = std::nan("");
  EXPECT_THROW(writeModel(path("nan.json"), m), std::invalid_argument);
  m.cameras[1].fx = 500;
  m.cameras[1].name = m.cameras[0].name;
  writeModel(path("dup.json"), m);  // written as asked; the reader names the clash
  EXPECT_TRUE(modelFails(path("dup.json"), "is used twice"));
  EXPECT_EQ(files(), (std::vector<std::string>{"dup.json", "good.jsonl"}));
}

// ---------------------------------------------------------------------------------------------
// Bad models: each names the file (and the line for a syntax error).

class FormatsModel : public Formats {
 protected:
  void SetUp() override {
    Formats::SetUp();
    writeModel(path("good.json"), makeModel(ur5Dh(), 2, 3, 1));
    std::ifstream in(path("good.json"));
    std::stringstream s;
    s << in.rdbuf();
    good_ = s.str();
  }
  // The good model text with the first occurrence of `from` replaced by `to`.
  std::string edited(const std::string& from, const std::string& to) const {
    std::string t = good_;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) t.replace(at, from.size(), to);
    return t;
  }
  std::string good_;
};

TEST_F(FormatsModel, TruncatedOrCorruptModel) {
  // Cut at a third of the file, in the middle of a number or key.
  const std::string f = write("cut.json", good_.substr(0, good_.size() / 3));
  EXPECT_TRUE(modelFails(f, "malformed JSON"));
  std::string bytes = good_;
  bytes[bytes.size() / 2] = '\x01';
  bytes[bytes.size() / 2 + 1] = '\xff';
  EXPECT_TRUE(modelFails(write("garbage.json", bytes), "malformed JSON"));
  // A syntax error names its line: the text has one number per line after dump(1).
  std::string lines = edited("\"dh\"", "\"dh\" x");
  const std::size_t line = 1 + std::count(lines.begin(), lines.begin() + lines.find("\"dh\" x"), '\n');
  EXPECT_TRUE(modelFails(write("syntax.json", lines), ":" + std::to_string(line) + ":"));
}

TEST_F(FormatsModel, EmptyModelFile) {
  EXPECT_TRUE(modelFails(write("empty.json", ""), "empty"));
  EXPECT_TRUE(modelFails(write("blank.json", " \n\t\n"), "empty"));
  EXPECT_TRUE(modelFails(path("missing.json"), "cannot open"));
}

TEST_F(FormatsModel, WrongTagAndShape) {
  EXPECT_TRUE(modelFails(write("tag.json", edited("durablevs-model/1", "durablevs-dataset/1")), "durablevs-model/1"));
  EXPECT_TRUE(modelFails(write("dof.json", edited("\"dof\": 6", "\"dof\": 7")), "dh"));
  EXPECT_TRUE(modelFails(write("array.json", "[1, 2]"), "object"));
  EXPECT_TRUE(modelFails(write("nokey.json", edited("\"base\"", "\"bass\"")), "base"));
  EXPECT_TRUE(modelFails(write("nocam.json", R"({"format":"durablevs-model/1","dof":1,"base":[0,0,0,0,0,0],
    "dh":[[0,0,0,0]],"features":[[0,0,0]],"cameras":[]})"),
                         "cameras"));
  EXPECT_TRUE(modelFails(write("focal.json", R"({"format":"durablevs-model/1","dof":1,"base":[0,0,0,0,0,0],
    "dh":[[0,0,0,0]],"features":[[0,0,0]],"cameras":[{"width":10,"height":10,"fx":0,"fy":1,"cx":0,"cy":0,
    "extrinsics":[0,0,1,0,0,0]}]})"),
                         "focal"));
}

TEST_F(FormatsModel, NonFiniteNumbers) {
  // The good file's first number in "base" is on its own line after dump(1).
  EXPECT_TRUE(modelFails(write("nan.json", edited("\"base\": [", "\"base\": [NaN, ")), "malformed JSON"));
  EXPECT_TRUE(modelFails(write("inf.json", edited("\"fx\": ", "\"fx\": 1e999, \"fx_was\": ")), "1e999"));
}

TEST(FormatsCompatible, ShapesMustAgree) {
  const Model m = makeModel(ur5Dh(), 2, 3, 1);
  Dataset d;
  d.dof = 6;
  d.features = 3;
  d.cameras = {{"a", 640, 480}, {"b", 640, 480}};
  EXPECT_NO_THROW(checkCompatible(m, d, "m.json", "d.jsonl"));
  d.dof = 7;
  EXPECT_THROW(checkCompatible(m, d, "m.json", "d.jsonl"), FormatError);
  d.dof = 6;
  d.features = 4;
  EXPECT_THROW(checkCompatible(m, d, "m.json", "d.jsonl"), FormatError);
  d.features = 3;
  // what checkCompatible says of d (empty: accepted)
  const auto refusal = [&]() -> std::string {
    try {
      checkCompatible(m, d, "m.json", "d.jsonl");
    } catch (const FormatError& e) {
      return e.what();
    }
    return "";
  };
  d.cameras.pop_back();
  const std::string cameras = refusal();
  EXPECT_NE(cameras.find("d.jsonl"), std::string::npos) << "camera count mismatch: " << cameras;
  EXPECT_NE(cameras.find("m.json"), std::string::npos) << cameras;
  // the same shapes, another image size: the model's pixels are not the data's
  d.cameras = {{"a", 640, 480}, {"b", 800, 600}};
  const std::string size = refusal();
  EXPECT_NE(size.find("camera 1 ('b') has 800x600 images"), std::string::npos) << "image size mismatch: " << size;
  EXPECT_NE(size.find("640x480"), std::string::npos) << size;
}

}  // namespace
}  // namespace dvs::test
