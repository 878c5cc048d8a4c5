#include "dvs/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>

#include "dvs/evaluate.hpp"
#include "dvs/scenario.hpp"
#include "csv.hpp"
#include "dvs/yaml_util.hpp"

namespace dvs {

namespace {
// the ranges validate() and the file's reader both hold the options to
bool noiseOk(double n) { return n > 0 && n <= 100; }  // a ratio to the noise floor needs noise
bool dropOk(double r) { return r >= 0 && r < 1; }
bool outliersOk(double r) { return r >= 0 && r <= 0.5; }  // more than half wrong is not a detector
bool babbleOk(double rad) { return rad > 0 && rad <= 3; }
const std::string kSweepCsvHeader =
    "robot,marker,cameras,noise_px,seed,learned,ratio,forecast_ratio,train_mean_px,test_mean_px,floor_px,rejected,"
    "starts,seconds,truth_start_ratio,noise_read_px";
// the columns every sweep.csv has had; a baseline written before the later ones has fewer
constexpr std::size_t kSweepCsvFirstColumns = 14;
}  // namespace

std::string SweepSetup::name() const {
  return marker + ", " + std::to_string(cameras) + (cameras == 1 ? " camera" : " cameras");
}

std::string SweepOptions::validate() const {
  if (robots.empty()) return "no robot";
  for (const std::string& r : robots) {
    if (r == "random") continue;
    try {
      namedRobotDh(r);
    } catch (const std::exception&) {
      return "unknown robot '" + r + "' (known: ur5, xarm6, baxter, random)";
    }
  }
  if (setups.empty()) return "no setup";
  for (const SweepSetup& s : setups) {
    if (s.marker != "tag" && s.marker != "cube" && s.marker != "cloud")
      return "unknown marker '" + s.marker + "' (known: tag, cube, cloud)";
    if (s.cameras < 1 || s.cameras > 4) return "cameras must be 1 to 4";
  }
  if (noise_px.empty()) return "no noise level";
  for (double n : noise_px)
    if (!noiseOk(n)) return "noise_px must be in (0, 100] (a ratio to the noise floor needs noise)";
  if (seeds < 1) return "seeds must be at least 1";
  if (train_samples < 1 || test_samples < 1) return "train_samples and test_samples must be at least 1";
  if (features < 1 || features > 64) return "features must be 1 to 64";
  if (!dropOk(drop_rate)) return "drop_rate must be in [0, 1)";
  if (!outliersOk(outlier_rate)) return "outliers must be in [0, 0.5]";
  if (!babbleOk(babble_rad)) return "babble_rad must be in (0, 3] rad";
  if (jobs < 1 || jobs > 64) return "jobs must be 1 to 64";
  if (const std::string e = learn.validate(); !e.empty()) return "learn: " + e;
  return "";
}

std::size_t SweepOptions::count() const {
  return robots.size() * setups.size() * noise_px.size() * static_cast<std::size_t>(std::max(0, seeds));
}

std::size_t SweepOptions::setupIndex(const SweepSetup& s) const {
  return static_cast<std::size_t>(std::find(setups.begin(), setups.end(), s) - setups.begin());
}

std::string SweepResult::csv() const {
  std::ostringstream s;
  s.precision(10);  // a baseline read back compares to 1e-7 (compareSweeps)
  s << kSweepCsvHeader << "\n";
  auto num = [&](double x) {
    if (std::isfinite(x)) s << x;
    else s << "nan";
  };
  for (const SweepRow& r : rows) {
    s << r.robot << ',' << r.setup.marker << ',' << r.setup.cameras << ',' << r.noise_px << ',' << r.seed << ','
      << (r.learned ? 1 : 0) << ',';
    num(r.learned ? r.ratio() : std::nan(""));
    s << ',';
    num(r.forecast_ratio);
    s << ',';
    num(r.train_mean_px);
    s << ',';
    num(r.test_mean_px);
    s << ',';
    num(r.floor_px);
    s << ',' << r.rejected << ',' << r.starts << ',' << r.seconds << ',';
    num(r.truth_start_ratio);
    s << ',';
    num(r.noise_read_px);
    s << '\n';
  }
  return s.str();
}

std::vector<SweepRow> readSweepCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw FormatError(path + ": cannot read (" + std::strerror(errno) + ")");
  std::vector<std::string> header = detail::splitCsv(kSweepCsvHeader);
  std::vector<SweepRow> rows;
  detail::forEachCsvRow(
      in,
      [&](const std::vector<std::string>& f) {
        // the whole header, or the first of its columns (a sweep.csv written before the others)
        if (f.size() < kSweepCsvFirstColumns || f.size() > header.size() ||
            !std::equal(f.begin(), f.end(), header.begin()))
          throw FormatError(path + ":1: not a sweep.csv of dvs sweep (its header is '" + kSweepCsvHeader + "')");
        header.resize(f.size());
        return true;
      },
      [&](int line, const std::vector<std::string>& f) {
        if (f.size() != header.size())
          throw FormatError(path + ":" + std::to_string(line) + ": " + std::to_string(f.size()) + " columns, expected " +
                            std::to_string(header.size()));
        auto number = [&](std::size_t k) {
          double v = std::nan("");
          if (f[k] != "nan" && !detail::parseNumber(f[k], v))
            throw FormatError(path + ":" + std::to_string(line) + ": column " + std::to_string(k + 1) + ": '" + f[k] +
                              "' is not a number");
          return v;
        };
        SweepRow r;
        r.robot = f[0];
        r.setup.marker = f[1];
        r.setup.cameras = static_cast<int>(number(2));
        r.noise_px = number(3);
        r.seed = static_cast<std::uint64_t>(number(4));
        r.learned = number(5) != 0;
        number(6);  // the ratio: test_mean_px / floor_px, read from those two
        r.forecast_ratio = number(7);
        r.train_mean_px = number(8);
        r.test_mean_px = number(9);
        r.floor_px = number(10);
        r.rejected = static_cast<std::size_t>(number(11));
        r.starts = static_cast<int>(number(12));
        r.seconds = number(13);
        if (header.size() > 14) r.truth_start_ratio = number(14);
        if (header.size() > 15) r.noise_read_px = number(15);
        rows.push_back(r);
      });
  return rows;
}

SweepComparison compareSweeps(const SweepResult& now, const std::vector<SweepRow>& before, const SweepOptions& o) {
  auto key = [](const SweepRow& r) { return std::make_tuple(r.robot, r.setup.marker, r.setup.cameras, r.noise_px, r.seed); };
  std::map<decltype(key(now.rows.front())), const SweepRow*> was;
  for (const SweepRow& r : before) was[key(r)] = &r;
  SweepComparison out;
  for (const SweepSetup& s : o.setups) {
    out.setups.emplace_back();
    out.setups.back().setup = s.name();
  }
  out.all.setup = "all";
  // sums of the deltas and their squares, per setup and for all
  std::vector<std::pair<double, double>> sums(out.setups.size() + 1, {0.0, 0.0});
  for (const SweepRow& r : now.rows) {
    const auto it = was.find(key(r));
    if (it == was.end()) {
      ++out.unpaired;
      continue;
    }
    const SweepRow& b = *it->second;
    const std::size_t si = o.setupIndex(r.setup);
    std::ostringstream where;
    where << r.robot << ", " << r.noise_px << " px, seed " << r.seed;
    std::vector<std::size_t> groups{out.setups.size()};  // all, and the setup's own
    if (si < out.setups.size()) groups.push_back(si);
    for (std::size_t g : groups) {
      SweepDelta& d = g < out.setups.size() ? out.setups[g] : out.all;
      ++d.paired;
      const double rn = r.learned ? r.ratio() : std::nan(""), rb = b.learned ? b.ratio() : std::nan("");
      // changed beyond the CSV's 10 digits of the two errors a baseline's ratio is read from
      const bool changed = r.learned != b.learned || (r.learned && !(std::abs(rn - rb) <= 1e-7 * rb));
      d.changed += changed;
      d.newly_refused += b.learned && !r.learned;
      d.newly_learned += !b.learned && r.learned;
      if (!(r.learned && b.learned)) continue;
      ++d.both_learned;
      d.newly_above += rb <= kSweepTargetRatio && rn > kSweepTargetRatio;
      d.newly_within += rb > kSweepTargetRatio && rn <= kSweepTargetRatio;
      const double delta = rn - rb;
      sums[g].first += delta;
      sums[g].second += delta * delta;
      if (changed && !(delta <= d.worst_rise)) {
        d.worst_rise = delta;
        d.worst = (g == out.setups.size() ? r.setup.name() + ", " : std::string()) + where.str();
      }
    }
  }
  for (std::size_t g = 0; g <= out.setups.size(); ++g) {
    SweepDelta& d = g < out.setups.size() ? out.setups[g] : out.all;
    const int n = d.both_learned;
    if (n == 0) continue;
    d.mean_delta = sums[g].first / n;
    if (n > 1) {
      const double var = (sums[g].second - n * d.mean_delta * d.mean_delta) / (n - 1);
      d.se_delta = std::sqrt(std::max(0.0, var) / n);
    }
  }
  return out;
}

SweepOptions loadSweepSpec(const std::string& path) {
  using yaml::Ctx;
  const yaml::Experiment e = yaml::loadExperiment(
      path, "sweep", {"robots", "setups", "noise_px", "seeds", "train_samples", "test_samples", "world", "truth_start"});
  const Ctx& c = e.ctx;
  const YAML::Node& n = e.section;
  SweepOptions o;
  o.seed = e.seed;
  auto list = [&](const char* key) { return yaml::optList(c, n, key); };
  if (const YAML::Node v = list("robots"); v.IsDefined()) {
    o.robots.clear();
    for (std::size_t i = 0; i < v.size(); ++i) {
      const Ctx ci = c.key("robots").index(i);
      o.robots.push_back(yaml::asString(ci, v[i]));
      SweepOptions one;
      one.robots = {o.robots.back()};
      if (const std::string err = one.validate(); !err.empty()) yaml::fail(ci, v[i], "'" + ci.path + "': " + err);
    }
  }
  if (const YAML::Node v = list("setups"); v.IsDefined()) {
    o.setups.clear();
    for (std::size_t i = 0; i < v.size(); ++i) {
      const Ctx ci = c.key("setups").index(i);
      yaml::requireMap(ci, v[i], {"marker", "cameras"});
      SweepSetup s;
      s.marker = yaml::asString(ci.key("marker"), yaml::required(ci, v[i], "marker"));
      if (s.marker != "tag" && s.marker != "cube" && s.marker != "cloud")
        yaml::fail(ci.key("marker"), v[i]["marker"],
                   "'" + ci.key("marker").path + "': unknown marker '" + s.marker + "' (known: tag, cube, cloud)");
      s.cameras = yaml::optInt(ci, v[i], "cameras", s.cameras, 1, 4);
      o.setups.push_back(s);
    }
  }
  if (const YAML::Node v = list("noise_px"); v.IsDefined()) {
    const Eigen::VectorXd x = yaml::asVector(c.key("noise_px"), v, -1);
    o.noise_px.assign(x.data(), x.data() + x.size());
    for (std::size_t i = 0; i < o.noise_px.size(); ++i)
      if (!noiseOk(o.noise_px[i]))
        yaml::fail(c.key("noise_px").index(i), v[i],
                   "'" + c.key("noise_px").index(i).path + "' must be in (0, 100] px (a ratio to the noise floor needs noise)");
  }
  o.seeds = yaml::optInt(c, n, "seeds", o.seeds, 1, 1000);
  o.truth_start = yaml::optBool(c, n, "truth_start", o.truth_start);
  o.train_samples = yaml::optInt(c, n, "train_samples", o.train_samples, 1, kMaxRunSamples);
  o.test_samples = yaml::optInt(c, n, "test_samples", o.test_samples, 1, kMaxRunSamples);
  if (const YAML::Node w = n["world"]; w.IsDefined()) {
    const Ctx cw = c.key("world");
    yaml::requireMap(cw, w, {"features", "drop_rate", "babble_rad", "outliers"});
    o.features = yaml::optInt(cw, w, "features", o.features, 1, 64);
    o.drop_rate = yaml::optDouble(cw, w, "drop_rate", o.drop_rate);
    if (!dropOk(o.drop_rate))
      yaml::fail(cw.key("drop_rate"), w["drop_rate"], "'sweep.world.drop_rate' must be in [0, 1)");
    o.babble_rad = yaml::optDouble(cw, w, "babble_rad", o.babble_rad);
    if (!babbleOk(o.babble_rad))
      yaml::fail(cw.key("babble_rad"), w["babble_rad"], "'sweep.world.babble_rad' must be in (0, 3] rad");
    o.outlier_rate = yaml::optDouble(cw, w, "outliers", o.outlier_rate);
    if (!outliersOk(o.outlier_rate))
      yaml::fail(cw.key("outliers"), w["outliers"], "'sweep.world.outliers' must be in [0, 0.5]");
  }
  if (const std::string err = o.validate(); !err.empty()) yaml::fail(c, n, "sweep: " + err);
  return o;
}

SynthOptions sweepSynthOptions(const SweepOptions& o, const std::string& robot, const SweepSetup& s, double noise_px,
                               std::uint64_t seed) {
  SynthOptions so;
  so.robot = robot;
  so.cameras = s.cameras;
  so.noise_px = noise_px;
  so.drop_rate = o.drop_rate;
  so.outlier_rate = o.outlier_rate;
  so.babble_rad = o.babble_rad;
  so.seed = seed;
  if (s.marker == "tag") {
    so.features = 4;
    so.planar = true;
    so.seen_only = true;  // a tag that faces one way: the samples that see it, as dvs collect keeps
  } else if (s.marker == "cube") {
    so.features = 12;
    so.marker_cube = true;
  } else {
    so.features = o.features;
  }
  return so;
}

namespace {

// d as dvs synth writes it and dvs learn reads it back: every pixel to 10 significant digits
// (writeDataset; the joints keep all 17), so that a row can be looked into with those commands. (On
// the hardest datasets the learner's path can turn on the last digits: one tag, two cameras, UR5,
// 1 px, seed 15 was 1.33x the floor in full precision and 1.03x as written, before the learner
// doubted such fits.)
Dataset asWritten(Dataset d) {
  auto ten = [](double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.10g", x);
    return std::strtod(buf, nullptr);
  };
  for (Sample& smp : d.samples)
    for (Observation& ob : smp.obs) {
      ob.u = ten(ob.u);
      ob.v = ten(ob.v);
    }
  return d;
}

// One dataset: its world, training and held-out samples from its seed, learned and judged.
SweepRow learnOne(const SweepOptions& o, const std::string& robot, const SweepSetup& setup, double noise,
                  std::uint64_t seed) {
  SweepRow row;
  row.robot = robot;
  row.setup = setup;
  row.noise_px = noise;
  row.seed = seed;
  const SynthOptions so = sweepSynthOptions(o, robot, setup, noise, seed);
  std::mt19937_64 rng(seed);
  const Model truth = synthModel(so, rng);
  const Eigen::VectorXd home = synthHome(truth, so);
  const Dataset train = asWritten(synthDataset(truth, home, so, o.train_samples, rng));
  const Dataset test = asWritten(synthHeldOut(truth, home, so, o.test_samples, rng));
  LearnOptions lo = o.learn;
  lo.seed = seed;
  lo.progress = nullptr;
  // a model's mean error on the held-out samples and the true model's there, as dvs eval
  // judges them: the features training could not place apart
  auto judged = [&](const Model& m, const LearnSummary& sum) {
    const Dataset t = sum.unplaced_features.empty() ? test : withoutFeatures(test, sum.unplaced_features);
    return std::make_pair(evaluate(m, t).overall.mean, evaluate(truth, t).overall.mean);
  };
  const auto t0 = std::chrono::steady_clock::now();
  try {
    LearnSummary sum;
    const Model m = learn(train, lo, &sum);
    row.learned = true;
    row.forecast_ratio = sum.expected_ratio;
    row.train_mean_px = sum.train_mean_px;
    row.rejected = sum.rejected;
    row.noise_read_px = sum.noise_px;
    row.starts = sum.starts_tried;
    row.unplaced = static_cast<int>(sum.unplaced_features.size());
    std::tie(row.test_mean_px, row.floor_px) = judged(m, sum);
  } catch (const std::invalid_argument& e) {
    row.refused = e.what();
  }
  row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (o.truth_start) {
    try {
      LearnSummary sum;
      const auto [mean, floor] = judged(learnFrom(truth, train, lo, &sum), sum);
      row.truth_start_ratio = mean / floor;
    } catch (const std::invalid_argument&) {
      // its fit failed the judge: NaN
    }
  }
  return row;
}

}  // namespace

SweepResult runSweep(const SweepOptions& o, const std::function<void(const std::string&)>& progress) {
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument("sweep: " + e);
  struct Job {
    const std::string* robot;
    const SweepSetup* setup;
    double noise;
    std::uint64_t seed;
  };
  std::vector<Job> jobs;
  for (const std::string& r : o.robots)
    for (const SweepSetup& s : o.setups)
      for (double noise : o.noise_px)
        for (int k = 0; k < o.seeds; ++k) jobs.push_back({&r, &s, noise, o.seed + static_cast<std::uint64_t>(k)});
  SweepResult res;
  res.rows.resize(jobs.size());
  std::atomic<std::size_t> next{0};
  std::size_t done = 0;
  std::mutex m;
  std::exception_ptr failure;
  auto work = [&] {
    for (std::size_t i; (i = next++) < jobs.size();) {
      try {
        const Job& j = jobs[i];
        SweepRow row = learnOne(o, *j.robot, *j.setup, j.noise, j.seed);
        std::ostringstream line;
        line.precision(4);
        line << *j.robot << ", " << j.setup->name() << ", " << j.noise << " px, seed " << j.seed << ": ";
        if (row.learned) line << row.ratio() << "x the floor (forecast " << row.forecast_ratio << "x)";
        else line << "refused: " << row.refused;
        if (o.truth_start) line << "; from the true model " << row.truth_start_ratio << "x";
        line.precision(3);
        line << ", " << row.seconds << " s";
        const std::lock_guard<std::mutex> lock(m);
        res.rows[i] = std::move(row);
        ++done;
        if (progress) progress("[" + std::to_string(done) + "/" + std::to_string(jobs.size()) + "] " + line.str());
      } catch (...) {
        const std::lock_guard<std::mutex> lock(m);
        if (!failure) failure = std::current_exception();
        next = jobs.size();  // the others stop after their dataset
      }
    }
  };
  const int n = std::min<int>(o.jobs, static_cast<int>(jobs.size()));
  std::vector<std::thread> threads;
  for (int t = 1; t < n; ++t) threads.emplace_back(work);
  work();
  for (std::thread& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
  return res;
}

}  // namespace dvs
