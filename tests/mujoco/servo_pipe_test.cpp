// `dvs servo` driven through a pipe by the simulated UR5, as a robot stack would drive it:
// frames (joints + detections, or joints + image files) go to the servo process's standard
// input, commands come back on its standard output and move the robot. It must converge
// within the speed and acceleration limits, and stop with a reason on NaN, garbage, an
// out-of-order frame and a silent stream, and report a bumped camera on the same stream.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "dvs/formats.hpp"
#include "dvs/scenario.hpp"
#include "dvs/servo.hpp"
#include "dvs_mujoco/draw.hpp"
#include "dvs_mujoco/mujoco_world.hpp"
#include "test_paths.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace dvs::test {
namespace {

/// A child process with its standard input and output connected to us.
class Child {
 public:
  explicit Child(const std::vector<std::string>& argv) {
    ::signal(SIGPIPE, SIG_IGN);  // a dead child shows as a failed write, not a killed test
    int in[2], out[2];
    if (::pipe(in) != 0 || ::pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(in[0], STDIN_FILENO);
      ::dup2(out[1], STDOUT_FILENO);
      ::close(in[0]), ::close(in[1]), ::close(out[0]), ::close(out[1]);
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
    ::close(in[0]);
    ::close(out[1]);
    to_ = in[1];
    from_ = out[0];
  }
  ~Child() {
    closeInput();
    if (from_ >= 0) ::close(from_);
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  void send(const std::string& line) {
    const std::string s = line + "\n";
    ASSERT_EQ(::write(to_, s.data(), s.size()), static_cast<ssize_t>(s.size()));
  }
  /// The next line of output, or "" after `timeout_s` or at its end.
  std::string readLine(double timeout_s = 10) {
    for (;;) {
      const auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      pollfd p{from_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(timeout_s * 1000)) <= 0) return "";
      char chunk[4096];
      const ssize_t n = ::read(from_, chunk, sizeof chunk);
      if (n <= 0) return "";
      buf_.append(chunk, static_cast<std::size_t>(n));
    }
  }
  /// The next command, collecting events met on the way.
  json command(std::vector<json>* events = nullptr, double timeout_s = 10) {
    for (;;) {
      const std::string l = readLine(timeout_s);
      if (l.empty()) return json();
      json j = json::parse(l);
      if (j["type"] == "command") return j;
      if (events) events->push_back(j);
    }
  }
  void closeInput() {
    if (to_ >= 0) ::close(to_);
    to_ = -1;
  }
  int wait() {
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  pid_t pid_ = -1;
  int to_ = -1, from_ = -1;
  std::string buf_;
};

std::string frameLine(double t, const Eigen::VectorXd& q, const std::vector<Observation>& obs) {
  json j{{"t", t}, {"q", std::vector<double>(q.data(), q.data() + q.size())}};
  j["obs"] = json::array();
  for (const Observation& o : obs) j["obs"].push_back({o.camera, o.feature, o.u, o.v});
  return j.dump();
}

/// A fresh scratch folder of the test's, holding `m` as model.json.
fs::path scratchWithModel(const std::string& name, const Model& m) {
  const fs::path dir = fs::path(DVS_BINARY_DIR) / "test_scratch" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  writeModel((dir / "model.json").string(), m);
  return dir;
}

/// A frame as a robot stack with cameras sends it: the joints and each camera's image, written
/// to `dir` as CAMERA.png (the world at q). Empty when a camera renders nothing.
std::string imagesFrameLine(sim::MujocoWorld& world, const Scenario& sc, const fs::path& dir, double t,
                            const Eigen::VectorXd& q) {
  world.setJoints(q);
  json im;
  for (int c = 0; c < static_cast<int>(sc.world.cameras.size()); ++c) {
    Image img;
    if (!world.image(c, img)) return "";
    const std::string p = (dir / (sc.world.cameras[c].name + ".png")).string();
    sim::writeAnnotatedPng(p, img, {}, c);
    im[sc.world.cameras[c].name] = p;
  }
  return json{{"t", t}, {"q", std::vector<double>(q.data(), q.data() + q.size())}, {"images", im}}.dump();
}

TEST(ServoPipe, ConvergesOnTheSimulatedUr5AndStopsOnBadFrames) {
  const Scenario sc = loadScenario(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/ur5.yaml");
  sim::MujocoWorld world(sc.world);
  const fs::path dir = scratchWithModel("servo_pipe", world.truth());

  std::mt19937_64 rng(11);
  Eigen::VectorXd qt, q0;
  std::vector<Observation> target, start;
  ASSERT_TRUE(sampleVisibleConfiguration(world, world.home(), 0.2, 10, rng, qt, target));
  ASSERT_TRUE(sampleVisibleConfiguration(world, world.home(), 0.2, 10, rng, q0, start));
  {
    json t;
    t["obs"] = json::array();
    for (const Observation& o : target) t["obs"].push_back({o.camera, o.feature, o.u, o.v});
    std::ofstream((dir / "target.json").string()) << t.dump();
  }
  const double vmax = 0.4, amax = 1.5, dt = 0.1;
  Child servo({DVS_EXE, "servo", "--model", (dir / "model.json").string(), "--target", (dir / "target.json").string(),
               "--max-speed", "0.4", "--max-accel", "1.5", "--gain", "1", "--timeout", "1", "--ids", "0,1,2", "-q"});

  // servo through the pipe until the command says converged three frames in a row
  Eigen::VectorXd q = q0, prev = Eigen::VectorXd::Zero(q.size());
  double t = 0, first = -1, error = 0;
  int settled = 0, k = 0, limited = 0;
  std::vector<json> events;
  for (; k < 200 && settled < 3; ++k, t += dt) {
    world.setJoints(q);
    servo.send(frameLine(t, q, world.observe()));
    const json c = servo.command(&events);
    ASSERT_TRUE(c.is_object()) << "no command for frame " << k;
    ASSERT_FALSE(c["stop"].get<bool>()) << c.dump();
    const std::vector<double> v = c["qdot"];
    ASSERT_EQ(static_cast<int>(v.size()), q.size());
    const Eigen::VectorXd qdot = Eigen::Map<const Eigen::VectorXd>(v.data(), q.size());
    EXPECT_LE(qdot.cwiseAbs().maxCoeff(), vmax + 1e-6) << "frame " << k;
    EXPECT_LE((qdot - prev).cwiseAbs().maxCoeff(), amax * dt + 1e-6) << "frame " << k;
    limited += c["limited"].get<bool>();
    error = c["error_px"];
    if (first < 0) first = error;
    settled = c["converged"].get<bool>() ? settled + 1 : 0;
    prev = qdot;
    q += qdot * dt;
  }
  std::cout << "dvs servo through a pipe: " << first << " px -> " << error << " px in " << k << " frames\n";
  EXPECT_EQ(settled, 3) << "not converged after " << k << " frames: " << error << " px (start " << first << " px)";
  EXPECT_LT(error, 1.0);
  EXPECT_GT(first, 20.0);
  EXPECT_GT(limited, 0);
  EXPECT_TRUE(events.empty()) << "change reported in an unchanged world: " << events.front().dump();

  // the same frame as image files: the servo detects the tags itself and agrees
  world.setJoints(q);
  const std::vector<Observation> now = world.observe();
  const std::string f = imagesFrameLine(world, sc, dir, t, q);
  ASSERT_FALSE(f.empty()) << "a camera rendered nothing";
  servo.send(f);
  json c = servo.command();
  ASSERT_TRUE(c.is_object());
  EXPECT_FALSE(c["stop"].get<bool>()) << c.dump();
  EXPECT_EQ(c["matched"].get<int>(), static_cast<int>(now.size()));
  EXPECT_LT(c["error_px"].get<double>(), 1.0);
  t += dt;

  // bad frames: zero velocity and a reason
  auto expectStop = [&](const std::string& line, const std::string& reason, const std::string& detail) {
    servo.send(line);
    const json s = servo.command();
    ASSERT_TRUE(s.is_object()) << "no answer to: " << line;
    EXPECT_TRUE(s["stop"].get<bool>()) << s.dump();
    EXPECT_EQ(s.value("reason", ""), reason) << s.dump();
    EXPECT_NE(s.value("detail", "").find(detail), std::string::npos) << s.dump();
    for (double x : s["qdot"]) EXPECT_EQ(x, 0.0);
  };
  std::string nan = frameLine(t, q, now);
  nan.replace(nan.find("\"q\":[") + 5, 0, "NaN,");  // what Python's json.dumps writes for float('nan')
  expectStop(nan, "nan_input", "stdin:");
  expectStop("hello robot", "bad_frame", "malformed JSON");
  {  // a refused frame with a readable time stamp is answered with that stamp, not the last frame's
    servo.send("{\"t\":" + std::to_string(t + 0.5) + ",\"q\":[0,0],\"obs\":[]}");
    const json s = servo.command();
    ASSERT_TRUE(s.is_object());
    EXPECT_EQ(s.value("reason", ""), "bad_frame") << s.dump();
    EXPECT_NEAR(s["t"].get<double>(), t + 0.5, 1e-6) << s.dump();
  }
  expectStop(frameLine(t - 1.0, q, now), "out_of_order", "is not after the previous frame's");
  expectStop(frameLine(t, q, {now.begin(), now.begin() + 2}), "features_lost", "2 features match the target");
  // a bumped camera: the change detector's event comes on the same stream, naming it
  world.moveCameraBy(1, [] {
    Iso3 T = Iso3::Identity();
    T.translation() = Vec3(0.015, 0, 0);
    T.linear() = Eigen::AngleAxisd(0.026, Vec3::UnitY()).toRotationMatrix();
    return T;
  }());
  world.setJoints(q);
  const std::vector<Observation> bumped = world.observe();
  events.clear();
  for (int i = 0; i < 4; ++i) {
    t += dt;
    servo.send(frameLine(t, q, bumped));
    ASSERT_TRUE(servo.command(&events).is_object());
  }
  ASSERT_EQ(events.size(), 1u) << "expected one change event";
  EXPECT_EQ(events[0]["event"], "change");
  EXPECT_EQ(events[0]["cameras"], json::array({sc.world.cameras[1].name})) << events[0].dump();
  EXPECT_NE(events[0]["suggestion"].get<std::string>().find("--camera " + sc.world.cameras[1].name), std::string::npos);
  // silence: one timeout stop
  const json s = servo.command(nullptr, 3.0);
  ASSERT_TRUE(s.is_object()) << "no timeout stop";
  EXPECT_EQ(s.value("reason", ""), "timeout") << s.dump();
  servo.closeInput();
  EXPECT_EQ(servo.readLine(2.0), "") << "output after the end of input";
  EXPECT_EQ(servo.wait(), 0);
}

// dvs servo --durable in the same loop: a camera bumped (frames of detections), or the marker
// swapped for one with other tags (frames of image files, the new tags named by --new-ids),
// while the arm closes in on a target given as joints, is named within three frames,
// re-learned from the rendered frames, and the task ends under 1 px from the target's
// detections in the changed world, within the limits.
// With `map`, the tags' corners go through dvs servo's --map (the new tags' in another order):
// the new marker is learned as free points, without the squares of the default layout.
void runDurablePipe(std::uint64_t seed, bool swap, const std::string& map = "") {
  SCOPED_TRACE("seed " + std::to_string(seed) + (swap ? ", marker swapped" : ", camera bumped") +
               (map.empty() ? "" : ", --map"));
  const Scenario sc = loadScenario(std::string(DVS_SOURCE_DIR_FOR_TESTS) + "/scenarios/ur5.yaml");
  sim::MujocoWorld world(sc.world);
  // a folder of its own: ctest runs the two cases at once
  const fs::path dir = scratchWithModel("servo_pipe_durable_" + std::string(swap ? "swap_" : "bump_") +
                                            (map.empty() ? "" : "map_") + std::to_string(seed),
                                        world.truth());
  std::mt19937_64 rng(seed);
  Eigen::VectorXd qt, q0;
  std::vector<Observation> target, start;
  ASSERT_TRUE(sampleVisibleConfiguration(world, world.home(), 0.2, 10, rng, qt, target));
  ASSERT_TRUE(sampleVisibleConfiguration(world, world.home(), 0.2, 10, rng, q0, start));
  std::ofstream((dir / "target.json").string()) << json{{"q", std::vector<double>(qt.data(), qt.data() + qt.size())}}.dump();
  const double vmax = 0.4, amax = 1.5, dt = 0.1;
  const std::string saved = (dir / "now.json").string();
  Eigen::VectorXd q = q0, prev = Eigen::VectorXd::Zero(q.size());
  std::vector<std::string> args = {DVS_EXE, "servo", "--durable", "--model", (dir / "model.json").string(), "--target",
                                   (dir / "target.json").string(), "--max-speed", "0.4", "--max-accel", "1.5", "--gain", "1",
                                   "--timeout", "0", "--ids", "0,1,2", "--new-ids", "3,4,5", "--save-model", saved, "-q"};
  if (!map.empty()) args.insert(args.end(), {"--map", map});
  Child servo(args);
  // a frame as the robot stack sends it: detections, or (swap) the cameras' images
  auto frame = [&](double t) { return swap ? imagesFrameLine(world, sc, dir, t, q) : frameLine(t, q, world.observe()); };
  const int bump_at = 15;
  int settled = 0, k = 0, violations = 0, detected = -1;
  std::vector<json> events;
  double error = 0;
  for (; k < 300 && (settled < 5 || k < bump_at + 40); ++k) {
    if (k == bump_at && swap) {
      MarkerSpec m;  // as scenarios/durable.yaml swaps it
      m.cube_size = 0.07;
      m.ids = {3, 4, 5};
      m.offset = Vec3(0.01, 0, 0.04);
      world.swapMarker(m);
    } else if (k == bump_at) {
      Iso3 T = Iso3::Identity();
      T.translation() = Vec3(0.012, -0.008, 0.01);
      T.linear() = Eigen::AngleAxisd(0.03, Vec3(0.3, 1, 0).normalized()).toRotationMatrix();
      world.moveCameraBy(0, T);
    }
    world.setJoints(q);
    const std::string line = frame(k * dt);
    ASSERT_FALSE(line.empty()) << "a camera rendered nothing at frame " << k;
    servo.send(line);
    const std::size_t had = events.size();
    const json c = servo.command(&events, 30);
    ASSERT_TRUE(c.is_object()) << "no command for frame " << k;
    for (std::size_t i = had; i < events.size(); ++i)
      if (events[i]["event"] == "detected" && detected < 0 && k >= bump_at) detected = k;
    const std::vector<double> v = c["qdot"];
    const Eigen::VectorXd qdot = Eigen::Map<const Eigen::VectorXd>(v.data(), q.size());
    if (!c["stop"].get<bool>()) {
      violations += qdot.cwiseAbs().maxCoeff() > vmax + 1e-6;
      violations += (qdot - prev).cwiseAbs().maxCoeff() > amax * dt + 1e-6;
    }
    if (c.contains("error_px")) error = c["error_px"];
    settled = c["converged"].get<bool>() && k > bump_at ? settled + 1 : 0;
    prev = qdot;
    q += qdot * dt;
  }
  std::string log;
  for (const json& e : events) log += " [" + std::to_string(e.value("frame", -1)) + " " + e.value("event", "") + " " +
                                   (e["module"].is_string() ? e["module"].get<std::string>() : "none") + "]";
  // against the tags' detections at the target joints in the bumped world (each corner within
  // a few tenths of a pixel of its true place), not against what the model predicts
  world.setJoints(q);
  const std::vector<Observation> at = world.observe();
  world.setJoints(qt);
  const std::vector<Observation> want = world.observe();
  double sum = 0;
  int n = 0;
  for (const Observation& a : at)
    for (const Observation& b : want)
      if (a.camera == b.camera && a.feature == b.feature) sum += std::hypot(a.u - b.u, a.v - b.v), ++n;
  const double true_px = n ? sum / n : NAN;
  std::cout << "dvs servo --durable, seed " << seed << (swap ? ", marker swapped" : ", camera bumped") << ":" << log << "; " << k << " frames, " << error << " px to its target, " << true_px
            << " px from the target's detections in the changed world\n";
  ASSERT_GE(detected, 0) << "the bump was not seen:" << log;
  EXPECT_LE(detected - bump_at, 2) << "named within three frames";
  bool refit = false;
  for (const json& e : events) {
    refit = refit || (e["event"] == "refit" &&
                      (swap ? e["module"] == "new_features"
                            : e["module"] == "camera_pose" && e["cameras"] == json::array({sc.world.cameras[0].name})));
    EXPECT_NE(e["event"], "failed") << e.dump();
    EXPECT_NE(e["event"], "lost") << e.dump();
  }
  EXPECT_TRUE(refit) << "no refit of " << (swap ? "the new marker" : "camera 0's pose") << ":" << log;
  EXPECT_EQ(violations, 0) << "a command past the limits";
  EXPECT_GE(settled, 5) << "not settled: " << error << " px";
  EXPECT_GT(n, 8);
  EXPECT_LT(true_px, 1.0);
  EXPECT_TRUE(fs::exists(saved)) << "no re-learned model written";
  servo.closeInput();
  EXPECT_EQ(servo.wait(), 0);
}

TEST(ServoPipe, DurableReLearnsABumpedCameraAndEndsOnTheTarget) {
  const char* seeds = std::getenv("DVS_PIPE_SEEDS");  // more, to look at the spread: "12 13 14 ..."
  std::istringstream in(seeds ? seeds : "12 13");
  for (std::uint64_t s; in >> s;) runDurablePipe(s, false);
}

TEST(ServoPipe, DurableLearnsANewMarkerFromImagesAndEndsOnTheTarget) {
  const char* seeds = std::getenv("DVS_PIPE_SEEDS");
  std::istringstream in(seeds ? seeds : "12");
  for (std::uint64_t s; in >> s;) runDurablePipe(s, true);
}

// The same through a corner map of the user's: the marker's tags 0-2 as the model has them, the
// new tags 3-5 with each tag's corners in reverse order after them.
TEST(ServoPipe, DurableLearnsANewMarkerThroughACornerMap) {
  std::string map;
  for (int k = 0; k < 6; ++k)
    for (int c = 0; c < 4; ++c)
      map += (map.empty() ? "" : ",") + std::to_string(k) + ":" + std::to_string(c) + "=" +
             std::to_string(k < 3 ? 4 * k + c : 4 * k + 3 - c);
  const char* seeds = std::getenv("DVS_PIPE_SEEDS");
  std::istringstream in(seeds ? seeds : "12");
  for (std::uint64_t s; in >> s;) runDurablePipe(s, true, map);
}

}  // namespace
}  // namespace dvs::test
