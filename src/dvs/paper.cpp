#include "dvs/paper.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <sstream>
#include <tuple>
#include <thread>

#include "dvs/evaluate.hpp"
#include "dvs/yaml_util.hpp"
#include "util.hpp"

namespace dvs {
using detail::Clock;
using detail::firstSamples;
using detail::secondsSince;
namespace {

namespace fs = std::filesystem;

std::string resolve(const std::string& scenario_path, const std::string& p) {
  if (p.empty() || fs::path(p).is_absolute()) return p;
  return (fs::path(scenario_path).parent_path() / p).lexically_normal().string();
}

std::vector<int> intList(const yaml::Ctx& c, const YAML::Node& v, int lo, int hi) {
  if (!v.IsSequence() || v.size() == 0) yaml::fail(c, v, "expected a non-empty list of integers for '" + c.path + "'");
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const int x = yaml::asInt(c.index(i), v[i], lo, hi);
    if (x < lo || x > hi)
      yaml::fail(c.index(i), v[i], "'" + c.index(i).path + "' must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out.push_back(x);
  }
  return out;
}

std::vector<double> numberList(const yaml::Ctx& c, const YAML::Node& v) {
  const Eigen::VectorXd x = yaml::asVector(c, v, -1);
  if (x.size() == 0) yaml::fail(c, v, "expected a non-empty list of numbers for '" + c.path + "'");
  return std::vector<double>(x.data(), x.data() + x.size());
}

PaperEnvironment parseEnvironment(const yaml::Ctx& c, const YAML::Node& n, const std::string& path) {
  using namespace yaml;
  requireMap(c, n, {"name", "scenario", "train", "test", "truth"});
  PaperEnvironment e;
  e.name = asString(c.key("name"), required(c, n, "name"));
  if (n["scenario"]) {
    if (n["train"] || n["test"] || n["truth"])
      fail(c, n, "'" + c.path + "': give either 'scenario' (a simulated world) or 'train' and 'test' (datasets)");
    const std::string sp = resolve(path, asString(c.key("scenario"), n["scenario"]));
    const Scenario sc = loadScenario(sp);
    e.world = sc.world;
    e.babble_rad = sc.collect.babble_rad;
    e.simulated = true;
  } else {
    e.simulated = false;
    e.train = resolve(path, asString(c.key("train"), required(c, n, "train")));
    e.test = resolve(path, asString(c.key("test"), required(c, n, "test")));
    e.truth = resolve(path, optString(c, n, "truth", ""));
  }
  return e;
}

/// The method's learner name for the DVS family ("dvs-nofull" -> "nofull").
LearnMethod learnerMethod(const std::string& m) {
  if (m == "dvs-nofull") return LearnMethod::NoFull;
  if (m == "dvs-onlyfull") return LearnMethod::OnlyFull;
  return LearnMethod::Dvs;
}

double nan() { return std::nan(""); }

}  // namespace

const std::vector<std::string>& paperMethods() {
  static const std::vector<std::string> m{"nn1", "nn2", "nn3", "nn4", "dvs-nofull", "dvs-onlyfull", "dvs"};
  return m;
}

bool isPaperScenario(const std::string& path) {
  const YAML::Node root = yaml::loadFile(path);
  return root.IsMap() && root["paper"].IsDefined();
}

PaperSpec loadPaperSpec(const std::string& path) {
  using namespace yaml;
  const YAML::Node root = loadFile(path);
  const Ctx top{path, ""};
  requireFileKind(top, root, "paper");
  requireMap(top, root, {"name", "description", "seed", "paper"});
  PaperSpec s;
  s.path = path;
  s.name = optString(top, root, "name", fs::path(path).stem().string());
  s.description = optString(top, root, "description", "");
  const long long sv = as<long long>(top.key("seed"), required(top, root, "seed"), "an integer");
  if (sv < 0 || sv > 0xffffffffLL) fail(top.key("seed"), root["seed"], "'seed' must be in [0, 2^32)");
  s.seed = static_cast<unsigned>(sv);
  const Ctx c = top.key("paper");
  const YAML::Node p = root["paper"];
  requireMap(c, p, {"environments", "samples", "test_samples", "seeds", "methods", "efficiency", "table3", "fig3d",
                    "adaptation", "net", "learn", "workers", "search_first_seed_only"});
  s.workers = optInt(c, p, "workers", s.workers, 1, 64);
  if (p["search_first_seed_only"])
    s.search_first_seed_only = as<bool>(c.key("search_first_seed_only"), p["search_first_seed_only"], "true or false");
  if (s.workers < 1 || s.workers > 64) fail(c.key("workers"), p["workers"], "'paper.workers' must be in [1, 64]");
  const YAML::Node envs = required(c, p, "environments");
  if (!envs.IsSequence() || envs.size() == 0) fail(c.key("environments"), envs, "'paper.environments' must be a non-empty list");
  std::set<std::string> names;
  for (std::size_t i = 0; i < envs.size(); ++i) {
    s.environments.push_back(parseEnvironment(c.key("environments").index(i), envs[i], path));
    if (!names.insert(s.environments.back().name).second)
      fail(c.key("environments").index(i), envs[i], "environment name '" + s.environments.back().name + "' is used twice");
  }
  if (p["samples"]) s.samples = intList(c.key("samples"), p["samples"], 1, 100000);
  s.test_samples = optInt(c, p, "test_samples", s.test_samples, 1, 100000);
  if (s.test_samples < 1) fail(c.key("test_samples"), p["test_samples"], "'paper.test_samples' must be at least 1");
  s.seeds = optInt(c, p, "seeds", s.seeds, 1, 1000);
  if (s.seeds < 1 || s.seeds > 1000) fail(c.key("seeds"), p["seeds"], "'paper.seeds' must be in [1, 1000]");
  if (p["methods"]) {
    const Ctx mc = c.key("methods");
    const YAML::Node m = p["methods"];
    if (!m.IsSequence() || m.size() == 0) fail(mc, m, "'paper.methods' must be a non-empty list");
    s.methods.clear();
    for (std::size_t i = 0; i < m.size(); ++i) {
      const std::string x = asString(mc.index(i), m[i]);
      const auto& known = paperMethods();
      if (std::find(known.begin(), known.end(), x) == known.end())
        fail(mc.index(i), m[i], "unknown method '" + x + "' (nn1, nn2, nn3, nn4, dvs-nofull, dvs-onlyfull, dvs)");
      s.methods.push_back(x);
    }
  }
  if (p["efficiency"]) {
    const Ctx ec = c.key("efficiency");
    const YAML::Node e = p["efficiency"];
    requireMap(ec, e, {"environment", "samples", "seeds"});
    s.efficiency_environment = asString(ec.key("environment"), required(ec, e, "environment"));
    if (!names.count(s.efficiency_environment))
      fail(ec.key("environment"), e["environment"], "'paper.efficiency.environment' names no environment");
    if (e["samples"]) s.efficiency_samples = intList(ec.key("samples"), e["samples"], 1, 100000);
    s.efficiency_seeds = optInt(ec, e, "seeds", s.efficiency_seeds, 1, 1000);
    if (s.efficiency_seeds < 1 || s.efficiency_seeds > s.seeds)
      fail(ec.key("seeds"), e["seeds"], "'paper.efficiency.seeds' must be in [1, paper.seeds]");
  }
  if (p["table3"]) s.table3 = as<bool>(c.key("table3"), p["table3"], "true or false");
  s.fig3d = resolve(path, optString(c, p, "fig3d", ""));
  s.adaptation = resolve(path, optString(c, p, "adaptation", ""));
  for (const std::string* f : {&s.fig3d, &s.adaptation})
    if (!f->empty() && !fs::exists(*f)) fail(c, p, "'paper': scenario file " + *f + " does not exist");
  if (p["net"]) {
    const Ctx nc = c.key("net");
    const YAML::Node n = p["net"];
    requireMap(nc, n, {"max_steps", "patience", "eval_every", "learning_rates", "weight_decays", "validation_fraction",
                       "threads"});
    s.net.max_steps = optInt(nc, n, "max_steps", s.net.max_steps, 1, 1000000);
    s.net.patience = optInt(nc, n, "patience", s.net.patience, 1, 1000000);
    s.net.eval_every = optInt(nc, n, "eval_every", s.net.eval_every, 1, 1000000);
    s.net.threads = optInt(nc, n, "threads", s.net.threads, 1, 64);
    s.net.validation_fraction = optDouble(nc, n, "validation_fraction", s.net.validation_fraction);
    if (n["learning_rates"]) s.net.learning_rates = numberList(nc.key("learning_rates"), n["learning_rates"]);
    if (n["weight_decays"]) s.net.weight_decays = numberList(nc.key("weight_decays"), n["weight_decays"]);
    if (const std::string e = s.net.validate(); !e.empty()) fail(nc, n, "'paper.net': " + e);
  }
  if (p["learn"]) {
    const Ctx lc = c.key("learn");
    const YAML::Node l = p["learn"];
    requireMap(lc, l, {"max_iterations", "huber_px"});
    s.learn.max_iterations = optInt(lc, l, "max_iterations", s.learn.max_iterations, 1, 100000);
    s.learn.huber_px = optDouble(lc, l, "huber_px", s.learn.huber_px);
    if (const std::string e = s.learn.validate(); !e.empty()) fail(lc, l, "'paper.learn': " + e);
  }
  return s;
}

PaperTables runPaperTables(const PaperSpec& spec, const PaperHooks& hooks) {
  const auto t_run = Clock::now();
  PaperTables out;
  auto say = [&](const std::string& s) {
    if (hooks.progress) hooks.progress(s);
  };

  // What to measure: per environment and seed, the sample counts of Table II and, for the
  // efficiency environment's first seeds, those of the figure.
  struct Job {
    std::size_t env;
    int seed_index;
    std::set<int> counts;
  };
  std::vector<Job> jobs;
  std::size_t total_cells = 0;
  for (std::size_t e = 0; e < spec.environments.size(); ++e)
    for (int k = 0; k < spec.seeds; ++k) {
      Job j{e, k, std::set<int>(spec.samples.begin(), spec.samples.end())};
      if (spec.environments[e].name == spec.efficiency_environment && k < spec.efficiency_seeds)
        j.counts.insert(spec.efficiency_samples.begin(), spec.efficiency_samples.end());
      total_cells += j.counts.size() * spec.methods.size();
      jobs.push_back(std::move(j));
    }

  std::size_t done = 0;
  std::mutex say_mutex;
  std::map<std::tuple<std::string, int, std::string>, std::pair<double, double>> chosen;  // lr, weight decay
  for (const Job& job : jobs) {
    const PaperEnvironment& env = spec.environments[job.env];
    const unsigned seed = spec.seed + static_cast<unsigned>(job.seed_index);
    const int pool_size = *job.counts.rbegin();
    Dataset pool, test;
    Model truth;
    bool have_truth = false;
    const auto t_collect = Clock::now();
    if (env.simulated) {
      if (!hooks.make_world) throw std::runtime_error("paper: environment '" + env.name + "' is simulated, but no world can be built");
      SimWorld sw = hooks.make_world(env.world, seed);
      out.backend = sw.backend;
      std::mt19937_64 rng(seed * 7919ull + job.env);
      auto collect = [&](int n) {
        BabbleOptions bo;
        bo.samples = n;
        bo.sigma_rad = env.babble_rad;
        bo.squares = markerSquares(env.world.marker);
        BabbleStats bs;
        Dataset d = collectBabble(*sw.world, bo, rng, &bs);
        if (static_cast<int>(d.samples.size()) < n)
          throw std::runtime_error("paper: environment '" + env.name + "': only " + std::to_string(d.samples.size()) +
                                   " of " + std::to_string(n) + " samples in " + std::to_string(bs.attempts) +
                                   " babbles (" + std::to_string(bs.collisions) + " in collision, " +
                                   std::to_string(bs.too_few) + " saw too little)");
        return d;
      };
      pool = collect(pool_size);
      test = collect(spec.test_samples);
      truth = sw.truth();
      have_truth = true;
    } else {
      pool = readDataset(env.train);
      test = readDataset(env.test);
      if (static_cast<int>(pool.samples.size()) < pool_size)
        throw std::runtime_error(env.train + ": " + std::to_string(pool.samples.size()) + " samples, the paper scenario asks for " +
                                 std::to_string(pool_size));
      std::mt19937_64 rng(seed);
      std::shuffle(pool.samples.begin(), pool.samples.end(), rng);
      if (!env.truth.empty()) {
        truth = readModel(env.truth);
        checkCompatible(truth, test, env.truth, env.test);
        have_truth = true;
      }
    }
    const double floor_px = have_truth ? evaluate(truth, test).overall.mean : nan();
    {
      std::ostringstream os;
      os << env.name << ", seed " << seed << ": " << pool.samples.size() << " training + " << test.samples.size()
         << " held-out samples in " << std::fixed;
      os.precision(1);
      os << secondsSince(t_collect) << " s; noise floor ";
      os.precision(3);
      os << floor_px << " px";
      say(os.str());
    }

    for (int n : job.counts) {
      const Dataset train = firstSamples(pool, n);
      auto measure = [&](const std::string& method) {
        PaperCell cell;
        cell.environment = env.name;
        cell.method = method;
        cell.samples = n;
        cell.seed = seed;
        cell.floor_px = floor_px;
        cell.test_mean_px = cell.train_mean_px = nan();
        const auto t0 = Clock::now();
        try {
          if (isNetMethod(method)) {
            if (!hooks.train_net) throw std::runtime_error("this dvs was built without the torch plugin (libtorch)");
            NetOptions no = spec.net;
            no.method = method;
            no.seed = seed;
            const auto key = std::make_tuple(env.name, n, method);
            {
              // the search runs on the first seed; later seeds reuse its choice (early
              // stopping on their own validation split still picks their step count)
              std::lock_guard<std::mutex> lock(say_mutex);
              auto it = chosen.find(key);
              if (spec.search_first_seed_only && it != chosen.end()) {
                no.learning_rates = {it->second.first};
                no.weight_decays = {it->second.second};
              }
            }
            NetSummary ns;
            const PixelNet net = hooks.train_net(train, no, &ns);
            {
              std::lock_guard<std::mutex> lock(say_mutex);
              if (!chosen.count(key)) chosen[key] = {ns.chosen.learning_rate, ns.chosen.weight_decay};
            }
            cell.test_mean_px = evaluateNet(net, test).overall.mean;
            cell.train_mean_px = ns.train_mean_px;
          } else {
            LearnOptions lo = spec.learn;
            lo.method = learnerMethod(method);
            lo.seed = seed;
            LearnSummary ls;
            const Model m = learn(train, lo, &ls);
            const Evaluation ev = evaluate(m, test);
            // a prediction behind a camera is an observation the model cannot explain at all
            cell.test_mean_px = ev.overall.behind > 0 ? HUGE_VAL : ev.overall.mean;
            cell.train_mean_px = ls.train_mean_px;
          }
        } catch (const std::exception& e) {
          cell.error = e.what();
        }
        cell.seconds = secondsSince(t0);
        char line[512];
        std::lock_guard<std::mutex> lock(say_mutex);
        ++done;
        std::snprintf(line, sizeof line, "[%zu/%zu, %.0f s] %s n=%d seed %u %-12s %s", done, total_cells, secondsSince(t_run),
                      env.name.c_str(), n, seed, method.c_str(),
                      cell.error.empty() ? "" : ("failed: " + cell.error.substr(0, 120)).c_str());
        std::string text = line;
        if (cell.error.empty()) {
          std::snprintf(line, sizeof line, "%.3f px (floor %.3f px, x%.2f), %.1f s", cell.test_mean_px, floor_px,
                        cell.test_mean_px / floor_px, cell.seconds);
          text += line;
        }
        say(text);
        return cell;
      };
      // The methods of one training set run on spec.workers threads; each is deterministic
      // on its own (the network trainer seeds and builds its network under a lock).
      std::vector<PaperCell> cells(spec.methods.size());
      std::atomic<std::size_t> next{0};
      auto worker = [&] {
        for (std::size_t i; (i = next++) < spec.methods.size();) cells[i] = measure(spec.methods[i]);
      };
      std::vector<std::thread> pool;
      for (int w = 1; w < spec.workers; ++w) pool.emplace_back(worker);
      worker();
      for (std::thread& t : pool) t.join();
      const bool in_table = std::find(spec.samples.begin(), spec.samples.end(), n) != spec.samples.end();
      const bool in_eff = env.name == spec.efficiency_environment && job.seed_index < spec.efficiency_seeds &&
                          std::find(spec.efficiency_samples.begin(), spec.efficiency_samples.end(), n) !=
                              spec.efficiency_samples.end();
      for (const PaperCell& cell : cells) {
        if (in_table) out.table2.push_back(cell);
        if (in_eff) out.efficiency.push_back(cell);
      }
    }
  }
  out.seconds = secondsSince(t_run);
  return out;
}

}  // namespace dvs
