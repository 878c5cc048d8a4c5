// The hot paths of the model allocate nothing once the Workspace is sized.
//
// Counting: this translation unit replaces the global operator new (all forms) and, because
// Eigen allocates its dynamic matrices with std::malloc rather than new, also interposes
// glibc's malloc/calloc/realloc/free (forwarding to __libc_*). All tests/core/*_test.cpp link
// into one executable, so the replacements are active for every test there; they only
// increment a relaxed atomic counter, read by the tests below alone.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

#include "dvs/durable.hpp"
#include "dvs/infer.hpp"
#include "dvs/live_servo.hpp"
#include "dvs/model.hpp"
#include "dvs/model_world.hpp"
#include "test_models.hpp"

namespace {
std::atomic<long> g_new_calls{0};
std::atomic<long> g_malloc_calls{0};
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
// Under AddressSanitizer (scripts/sanitize.sh), which owns malloc, interposing it would bypass
// ASan and crash during its start-up: count through the allocator's hooks instead (every
// malloc and every operator new below reaches them).
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void countMalloc(const volatile void*, std::size_t) { g_malloc_calls.fetch_add(1, std::memory_order_relaxed); }
void ignoreFree(const volatile void*) {}
const int g_malloc_hooks = __sanitizer_install_malloc_and_free_hooks(countMalloc, ignoreFree);
}  // namespace
#define DVS_ALLOC_TEST_COUNTS_MALLOC 1
#elif defined(__GLIBC__)
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
void* memalign(std::size_t a, std::size_t n) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  g_malloc_calls.fetch_add(1, std::memory_order_relaxed);
  void* p = __libc_memalign(a, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void free(void* p) { __libc_free(p); }
}
#define DVS_ALLOC_TEST_COUNTS_MALLOC 1
#endif

namespace {
void* countedNew(std::size_t n) {
  g_new_calls.fetch_add(1, std::memory_order_relaxed);
  if (n == 0) n = 1;
  if (void* p = std::malloc(n)) return p;
  throw std::bad_alloc();
}
void* countedAlignedNew(std::size_t n, std::align_val_t a) {
  g_new_calls.fetch_add(1, std::memory_order_relaxed);
  std::size_t al = static_cast<std::size_t>(a);
  if (al < sizeof(void*)) al = sizeof(void*);
  void* p = nullptr;
  if (posix_memalign(&p, al, n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return countedNew(n); }
void* operator new[](std::size_t n) { return countedNew(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return countedNew(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return countedNew(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t a) { return countedAlignedNew(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return countedAlignedNew(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace dvs::test {
namespace {

struct Counts {
  long news, mallocs;
};
Counts counts() { return {g_new_calls.load(), g_malloc_calls.load()}; }

// The counter sees what it must see: otherwise a zero below would prove nothing.
TEST(Allocation, CounterSeesNewAndEigenAllocations) {
  const Counts a = counts();
  auto* v = new std::vector<int>(10);
  const Counts b = counts();
  EXPECT_GE(b.news - a.news, 2) << "new of a vector and of its buffer";
  delete v;
#ifdef DVS_ALLOC_TEST_COUNTS_MALLOC
  Eigen::VectorXd x = Eigen::VectorXd::Random(100);
  const Counts c = counts();
  EXPECT_GE(c.mallocs - b.mallocs, 1) << "an Eigen dynamic vector";
  EXPECT_NE(x.sum(), 12345.0);
#endif
}

void runHotPaths(const Model& m, const Eigen::MatrixXd& Q, Workspace& ws,
                 Eigen::Matrix<double, 2, Eigen::Dynamic>& dq, Eigen::Matrix<double, 6, Eigen::Dynamic>& Js,
                 Eigen::Matrix<double, 6, Eigen::Dynamic>& Jf, Eigen::Matrix<double, 3, 6>& pb,
                 Eigen::Matrix<double, 3, Eigen::Dynamic>& pdh, double& sink) {
  Vec2 uv;
  for (int k = 0; k < Q.cols(); ++k) {
    forward(m, Q.col(k), ws);
    for (int c = 0; c < m.numCameras(); ++c) {
      for (int j = 0; j < m.numFeatures(); ++j) {
        if (project(m, ws, c, j, uv)) sink += uv[0];
        if (projectWithJacobians(m, ws, c, j, uv, ws.J)) sink += ws.J.ddh(0, 1) + ws.J.dextrinsics(1, 5);
        if (projectWithJointJacobian(m, ws, c, j, uv, dq)) sink += dq(1, 0);
      }
    }
    spatialJacobian(m, ws, Js);
    flangeJacobian(m, ws, Jf);
    endEffectorPointJacobians(m, ws, ws.p_w.col(0), pb, pdh);
    updateCameras(m, ws);
    sink += Js(0, 0) + Jf(2, 1) + pb(0, 4) + pdh(2, 3);
  }
}

TEST(Allocation, HotPathsAllocateNothing) {
  std::mt19937_64 rng(77);
  for (const auto& dh : {ur5Dh(), baxterDh()}) {
    for (int cams : {1, 2, 4}) {
      const Model m = makeModel(dh, cams, 12, 3 + cams);
      const int n = m.dof();
      Eigen::MatrixXd Q(n, 50);
      for (int k = 0; k < Q.cols(); ++k) Q.col(k) = randomJoints(n, 2.5, rng);
      Workspace ws(m);
      Eigen::Matrix<double, 2, Eigen::Dynamic> dq(2, n);
      Eigen::Matrix<double, 6, Eigen::Dynamic> Js(6, n), Jf(6, n);
      Eigen::Matrix<double, 3, 6> pb;
      Eigen::Matrix<double, 3, Eigen::Dynamic> pdh(3, 4 * n);
      double sink = 0;
      const Counts before = counts();
      runHotPaths(m, Q, ws, dq, Js, Jf, pb, pdh, sink);
      const Counts after = counts();
      EXPECT_EQ(after.news - before.news, 0) << n << " DoF, " << cams << " cameras: operator new calls";
      EXPECT_EQ(after.mallocs - before.mallocs, 0) << n << " DoF, " << cams << " cameras: malloc calls";
      EXPECT_TRUE(std::isfinite(sink));
      // forward() with a plain VectorXd argument (no copy through Eigen::Ref).
      const Eigen::VectorXd q = Q.col(0);
      const Counts b2 = counts();
      forward(m, q, ws);
      const Counts a2 = counts();
      EXPECT_EQ(a2.mallocs - b2.mallocs + a2.news - b2.news, 0);
    }
  }
}

// A Workspace sized for another model is resized by forward() (allocating once), then reused.
TEST(Allocation, ResizedWorkspaceIsThenReused) {
  const Model m6 = makeModel(ur5Dh(), 2, 12, 1), m7 = makeModel(baxterDh(), 3, 5, 2);
  Workspace ws(m6);
  const Eigen::VectorXd q7 = Eigen::VectorXd::Constant(7, 0.3);
  const Counts a = counts();
  forward(m7, q7, ws);
  const Counts b = counts();
#ifdef DVS_ALLOC_TEST_COUNTS_MALLOC
  EXPECT_GT(b.mallocs + b.news - a.mallocs - a.news, 0) << "resizing must be seen by the counter";
#endif
  forward(m7, q7, ws);
  const Counts c = counts();
  EXPECT_EQ(c.mallocs + c.news - b.mallocs - b.news, 0);
}

}  // namespace
// Joints from image with a kept InferWorkspace (what learned-inference does every servo step).
TEST(Allocation, JointsFromImageWithAKeptWorkspaceAllocatesNothing) {
  std::mt19937_64 rng(78);
  const Model m = makeModel(ur5Dh(), 2, 12, 5);
  Workspace w(m);
  const Eigen::VectorXd q = randomJoints(m.dof(), 1.0, rng);
  forward(m, q, w);
  std::vector<Observation> obs;
  for (int c = 0; c < m.numCameras(); ++c)
    for (int j = 0; j < m.numFeatures(); ++j) {
      Vec2 uv;
      if (project(m, w, c, j, uv)) obs.push_back({c, j, uv.x(), uv.y()});
    }
  ASSERT_GE(obs.size(), 6u);
  const Eigen::VectorXd q0 = q + Eigen::VectorXd::Constant(m.dof(), 0.03);
  InferWorkspace iws;
  InferResult r;
  jointsFromImage(m, obs, q0, iws, r);  // sizes the scratch
  const Counts before = counts();
  jointsFromImage(m, obs, q0, iws, r);
  const Counts after = counts();
  EXPECT_EQ(after.news - before.news + after.mallocs - before.mallocs, 0);
  EXPECT_TRUE(r.ok);
  EXPECT_LT((r.q - q).cwiseAbs().maxCoeff(), 1e-6);  // exact pixels: back to the joints
}

}  // namespace dvs::test

namespace dvs::test {
namespace {

// One step of the live servo loop (dvs servo) allocates nothing, limits and stops included,
// with its change detector on every frame (the default) or off.
TEST(Allocation, LiveServoStepAllocatesNothing) {
  for (const bool watch : {false, true}) {
    std::mt19937_64 rng(5);
    const Model m = makeModel(ur5Dh(), 2, 12, 4);
    std::vector<Observation> all;
    for (int c = 0; c < 2; ++c)
      for (int j = 0; j < 12; ++j) all.push_back({c, j, 0, 0});
    const Eigen::VectorXd qt = randomJoints(6, 0.3, rng);
    LiveServoOptions o;
    o.watch_changes = watch;
    LiveServo servo(m, predictedObservations(m, qt, all), o);
    std::vector<LiveFrame> frames;
    for (int k = 0; k < 20; ++k) {
      const Eigen::VectorXd q = qt + 0.1 * randomJoints(6, 1.0, rng);
      frames.push_back({0.1 * k, q, predictedObservations(m, q, all)});
    }
    frames[7].obs.resize(2);  // features_lost
    frames[9].t = 0.0;        // out of order
    double sink = 0;
    const Counts before = counts();
    for (const LiveFrame& f : frames) sink += servo.step(f, f.t).qdot.sum();
    sink += servo.stop(3.0, "timeout").qdot.sum();
    const Counts after = counts();
    EXPECT_EQ(after.news - before.news, 0) << "operator new calls, watch_changes " << watch;
    EXPECT_EQ(after.mallocs - before.mallocs, 0) << "malloc calls, watch_changes " << watch;
    EXPECT_TRUE(std::isfinite(sink));
    EXPECT_GT(servo.last().frame, 19);
  }
}

// A frame of the live loop with the durable controller (dvs servo --durable, the live preset)
// in a world that does not change allocates nothing once its kept frames are full: the
// controller copies each frame into the storage of the one it forgets, the detector keeps its
// windows in place. Frames of a moving arm (each kept) and of an arm at rest (the last one
// replaced), with pixel noise; counted over the calls to step() only.
TEST(Allocation, LiveDurableStepAllocatesNothingOnceItsFramesAreKept) {
  std::mt19937_64 rng(6);
  const Model m = makeModel(ur5Dh(), 2, 12, 6);
  const Eigen::VectorXd qt = randomJoints(6, 0.3, rng);
  ModelWorldOptions wo;
  wo.noise_px = 0.3;
  wo.seed = 6;
  ModelWorld world(m, {}, qt, wo);
  world.setJoints(qt);
  const std::vector<Observation> target = world.observe();
  ASSERT_GE(target.size(), 12u);
  // 24 views around the target, the arm at rest for the last three of each 8
  std::vector<Eigen::VectorXd> views;
  for (int k = 0; k < 24; ++k) views.push_back(qt + 0.05 * randomJoints(6, 1.0, rng));
  for (int k = 0; k < 24; ++k)
    if (k % 8 >= 5) views[static_cast<std::size_t>(k)] = views[static_cast<std::size_t>(k - 1)];
  DurableOptions d = liveDurableOptions();
  d.detector.noise_px = wo.noise_px;
  std::unique_ptr<DurableController> law =
      makeDurableController(m, [](const Model& mm) { return makeDlsController(mm, 1.0, 0.05); }, d);
  const DurableController& durable = *law;
  LiveServoOptions lo;
  lo.change.noise_px = wo.noise_px;
  LiveServo servo(m, target, lo, std::move(law));
  // (15 of each 24 frames are kept as frames of their own: the kept frames are full after 210)
  const int warm = 24 * (d.max_frames_kept / 15 + 1), counted = 96;
  Counts spent{0, 0};
  long stops = 0;
  double sink = 0;
  for (int k = 0; k < warm + counted; ++k) {
    world.setJoints(views[static_cast<std::size_t>(k % 24)]);
    const LiveFrame f{0.01 * (k + 1), world.joints(), world.observe()};
    const Counts before = counts();
    const LiveCommand& c = servo.step(f, f.t);
    const Counts after = counts();
    if (k >= warm) spent = {spent.news + after.news - before.news, spent.mallocs + after.mallocs - before.mallocs};
    stops += c.stop;
    sink += c.qdot.sum();
  }
  EXPECT_EQ(spent.news, 0) << "operator new calls in " << counted << " frames";
  EXPECT_EQ(spent.mallocs, 0) << "malloc calls in " << counted << " frames";
  // the frames were of the unchanged world, servoed: no event, no stop, commands given
  EXPECT_TRUE(durable.log().events.empty());
  EXPECT_EQ(stops, 0);
  EXPECT_TRUE(std::isfinite(sink));
  EXPECT_NE(sink, 0.0);
}

}  // namespace
}  // namespace dvs::test
