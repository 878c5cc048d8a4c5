// Timings of the core's queries on the 6-DoF, 12-feature, 2-camera UR5 model of dvs bench:
// the forward model, its full Jacobians, inference, learning and re-learning one camera.
#include <benchmark/benchmark.h>

#include <random>

#include "dvs/infer.hpp"
#include "dvs/learn.hpp"
#include "dvs/model_world.hpp"
#include "dvs/refit.hpp"
#include "dvs/synth.hpp"

namespace {

struct Fixture {
  dvs::SynthOptions o;
  dvs::Model m;
  Eigen::VectorXd home;
  dvs::Dataset data;
  Fixture() {
    o.robot = "ur5";
    o.seed = 5;
    std::mt19937_64 rng(o.seed);
    m = dvs::synthModel(o, rng);
    home = dvs::synthHome(m, o);
    data = dvs::synthDataset(m, home, o, 64, rng);
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void BM_ForwardFull(benchmark::State& st) {
  const Fixture& f = fixture();
  dvs::Workspace ws(f.m);
  dvs::Vec2 uv;
  std::size_t i = 0;
  for (auto _ : st) {
    dvs::forward(f.m, f.data.samples[i++ % f.data.samples.size()].q, ws);
    for (int c = 0; c < f.m.numCameras(); ++c)
      for (int j = 0; j < f.m.numFeatures(); ++j) benchmark::DoNotOptimize(dvs::project(f.m, ws, c, j, uv));
  }
}
BENCHMARK(BM_ForwardFull);

void BM_PixelJacobiansFull(benchmark::State& st) {
  const Fixture& f = fixture();
  dvs::Workspace ws(f.m);
  ws.J.resize(f.m.dof());
  dvs::Vec2 uv;
  std::size_t i = 0;
  for (auto _ : st) {
    dvs::forward(f.m, f.data.samples[i++ % f.data.samples.size()].q, ws);
    for (int c = 0; c < f.m.numCameras(); ++c)
      for (int j = 0; j < f.m.numFeatures(); ++j)
        benchmark::DoNotOptimize(dvs::projectWithJacobians(f.m, ws, c, j, uv, ws.J));
  }
}
BENCHMARK(BM_PixelJacobiansFull);

void BM_JointsFromImage(benchmark::State& st) {
  const Fixture& f = fixture();
  dvs::InferWorkspace ws;
  dvs::InferResult r;
  std::size_t i = 0;
  for (auto _ : st) {
    const dvs::Sample& s = f.data.samples[i++ % f.data.samples.size()];
    dvs::jointsFromImage(f.m, s.obs, s.q.array() + 0.05, ws, r);
    benchmark::DoNotOptimize(r.q.data());
  }
}
BENCHMARK(BM_JointsFromImage);

void BM_Learn(benchmark::State& st) {
  const Fixture& f = fixture();
  dvs::SynthOptions o = f.o;
  std::mt19937_64 rng(9);
  const dvs::Dataset d = dvs::synthDataset(f.m, f.home, o, static_cast<int>(st.range(0)), rng);
  dvs::LearnOptions lo;
  for (auto _ : st) benchmark::DoNotOptimize(dvs::learn(d, lo).numParams());
}
BENCHMARK(BM_Learn)->Arg(50)->Arg(200)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_RefitCameraPose(benchmark::State& st) {
  // camera 1 bumped by 2 cm and 2 degrees, re-learned from st.range(0) frames
  const Fixture& f = fixture();
  dvs::Model bumped = f.m;
  bumped.cameras[1].extrinsics = dvs::bumpedExtrinsics(bumped.cameras[1].extrinsics, {0.02, 0, 0}, {0, 0.035, 0});
  std::mt19937_64 rng(10);
  const dvs::Dataset d = dvs::synthDataset(bumped, f.home, f.o, static_cast<int>(st.range(0)), rng);
  dvs::RefitModules which;
  which.cameras = {1};
  dvs::LearnOptions lo;
  for (auto _ : st) benchmark::DoNotOptimize(dvs::refit(f.m, d, which, lo).numParams());
}
BENCHMARK(BM_RefitCameraPose)->Arg(2)->Arg(10)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
