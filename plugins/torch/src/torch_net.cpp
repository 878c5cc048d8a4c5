#include "dvs_torch/torch_net.hpp"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <numeric>
#include <random>
#include <stdexcept>

namespace dvs::torchnet {
namespace {

/// The perceptron: hidden layers with their activations, then a linear output layer.
struct Mlp : torch::nn::Module {
  std::vector<torch::nn::Linear> lin;
  std::vector<std::string> act;

  Mlp(int in, const NetArchitecture& a, int out) {
    int prev = in;
    for (std::size_t k = 0; k <= a.widths.size(); ++k) {
      const int w = k < a.widths.size() ? a.widths[k] : out;
      lin.push_back(register_module("l" + std::to_string(k), torch::nn::Linear(prev, w)));
      act.push_back(k < a.widths.size() ? a.activations[k] : "linear");
      prev = w;
    }
  }
  torch::Tensor forward(torch::Tensor x) {
    for (std::size_t k = 0; k < lin.size(); ++k) {
      x = lin[k]->forward(x);
      if (act[k] == "tanh")
        x = torch::tanh(x);
      else if (act[k] == "relu")
        x = torch::relu(x);
    }
    return x;
  }
};

/// Normalised training data: X [N, dof], Y [N, P, 2] (0 where unobserved), M [N, P] (1 where
/// observed), S [P, 2] the pixel scale of each output.
struct Tensors {
  torch::Tensor X, Y, M, S;
};

/// Masked mean squared error (normalised units) over the observed entries.
torch::Tensor maskedMse(const torch::Tensor& pred, const Tensors& t) {
  const torch::Tensor p = pred.view({pred.size(0), -1, 2});
  return ((p - t.Y).pow(2) * t.M.unsqueeze(2)).sum() / (2.0 * t.M.sum());
}

/// Mean Euclidean pixel distance over the observed entries.
double meanPixelError(const torch::Tensor& pred, const Tensors& t) {
  const torch::Tensor p = pred.view({pred.size(0), -1, 2});
  const torch::Tensor d = ((p - t.Y) * t.S).pow(2).sum(2).sqrt();
  return ((d * t.M).sum() / t.M.sum()).item<double>();
}

Tensors rows(const Tensors& t, const std::vector<long>& idx) {
  const torch::Tensor i = torch::tensor(std::vector<int64_t>(idx.begin(), idx.end()), torch::kLong);
  return {t.X.index_select(0, i), t.Y.index_select(0, i), t.M.index_select(0, i), t.S};
}

struct RunResult {
  int best_step = 0;
  double best_val_px = std::numeric_limits<double>::infinity();
};

/// torch's default generator is global: seeding and initialising happen under one lock, so
/// that networks trained on several threads at once are each what their seed makes.
std::mutex g_init_mutex;

std::shared_ptr<Mlp> makeNet(const PixelNet& shape, const NetArchitecture& a, std::uint64_t seed) {
  std::lock_guard<std::mutex> lock(g_init_mutex);
  torch::manual_seed(seed);
  auto net = std::make_shared<Mlp>(shape.dof, a, shape.numOutputs());
  net->to(torch::kFloat32);
  return net;
}

/// Full-batch Adam on `train`; with `val`, stops early and reports the best validation step;
/// without, runs exactly `steps` steps.
RunResult fit(Mlp& net, const Tensors& train, const Tensors* val, double lr, double wd, int steps, const NetOptions& o) {
  torch::optim::Adam opt(net.parameters(), torch::optim::AdamOptions(lr).weight_decay(wd));
  RunResult r;
  for (int step = 1; step <= steps; ++step) {
    opt.zero_grad();
    torch::Tensor loss = maskedMse(net.forward(train.X), train);
    loss.backward();
    opt.step();
    if (!val || (step % o.eval_every != 0 && step != steps)) continue;
    torch::NoGradGuard ng;
    const double e = meanPixelError(net.forward(val->X), *val);
    if (!std::isfinite(e)) break;  // diverged: keep the best so far
    if (e < r.best_val_px) {
      r.best_val_px = e;
      r.best_step = step;
    } else if (step - r.best_step >= o.patience) {
      break;
    }
  }
  return r;
}

Eigen::MatrixXd toEigen(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat64).contiguous();
  const long r = c.size(0), k = c.dim() > 1 ? c.size(1) : 1;
  Eigen::MatrixXd m(r, k);
  const double* p = c.data_ptr<double>();
  for (long i = 0; i < r; ++i)
    for (long j = 0; j < k; ++j) m(i, j) = p[i * k + j];
  return m;
}

/// Sets torch's intra-op thread count while any training runs (the first to start sets it,
/// the last to end restores it, so concurrent trainings never see it change).
class ThreadCount {
 public:
  explicit ThreadCount(int n) {
    std::lock_guard<std::mutex> lock(g_init_mutex);
    if (active_++ == 0) {
      saved_ = torch::get_num_threads();
      torch::set_num_threads(n);
    }
  }
  ~ThreadCount() {
    std::lock_guard<std::mutex> lock(g_init_mutex);
    if (--active_ == 0) torch::set_num_threads(saved_);
  }

 private:
  static inline int active_ = 0, saved_ = 1;
};

}  // namespace

PixelNet trainNet(const Dataset& d, const NetOptions& o, NetSummary* summary) {
  // One training at a time: two at once on two threads were measured to differ from the same
  // seed's training alone (CI), so concurrent callers wait here and every seed gives its numbers.
  static std::mutex train_mutex;
  std::lock_guard<std::mutex> one_at_a_time(train_mutex);
  const auto t0 = std::chrono::steady_clock::now();
  if (const std::string e = o.validate(); !e.empty()) throw std::invalid_argument("network options: " + e);
  const NetArchitecture arch = netArchitecture(o.method);
  ThreadCount threads(o.threads);

  std::vector<const Sample*> used;
  for (const Sample& s : d.samples)
    if (!s.obs.empty()) used.push_back(&s);
  const long N = static_cast<long>(used.size());
  if (N < 5)
    throw std::invalid_argument("training a network needs at least 5 samples with detections, got " + std::to_string(N));

  PixelNet net;
  net.method = o.method;
  net.dof = d.dof;
  net.features = d.features;
  net.cameras = d.cameras;
  const int C = d.numCameras(), F = d.features, P = C * F;

  // Normalisation, from the training samples.
  Eigen::MatrixXd Q(d.dof, N);
  for (long i = 0; i < N; ++i) Q.col(i) = used[static_cast<std::size_t>(i)]->q;
  net.q_mean = Q.rowwise().mean();
  net.q_scale = ((Q.colwise() - net.q_mean).array().square().rowwise().mean().sqrt()).matrix();
  for (long i = 0; i < net.q_scale.size(); ++i) net.q_scale[i] = std::max(net.q_scale[i], 1e-6);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(2 * P), cnt = Eigen::VectorXd::Zero(2 * P);
  for (const Sample* s : used)
    for (const Observation& ob : s->obs) {
      const long k = 2L * (ob.camera * F + ob.feature);
      sum[k] += ob.u;
      sum[k + 1] += ob.v;
      cnt[k] += 1;
      cnt[k + 1] += 1;
    }
  net.y_mean.resize(2 * P);
  for (int c = 0; c < C; ++c)
    for (int j = 0; j < F; ++j) {
      const long k = 2L * (c * F + j);
      // never observed: the image centre (the output is then never trained nor judged)
      net.y_mean[k] = cnt[k] > 0 ? sum[k] / cnt[k] : 0.5 * d.cameras[c].width;
      net.y_mean[k + 1] = cnt[k + 1] > 0 ? sum[k + 1] / cnt[k + 1] : 0.5 * d.cameras[c].height;
    }
  std::vector<double> sq(C, 0.0), n_c(C, 0.0);
  for (const Sample* s : used)
    for (const Observation& ob : s->obs) {
      const long k = 2L * (ob.camera * F + ob.feature);
      sq[ob.camera] += std::pow(ob.u - net.y_mean[k], 2) + std::pow(ob.v - net.y_mean[k + 1], 2);
      n_c[ob.camera] += 2;
    }
  net.y_scale.resize(2 * P);
  for (int c = 0; c < C; ++c) {
    const double s = n_c[c] > 0 ? std::max(1.0, std::sqrt(sq[c] / n_c[c])) : 1.0;
    net.y_scale.segment(2L * c * F, 2L * F).setConstant(s);
  }

  Tensors all;
  {
    const auto dopt = torch::TensorOptions().dtype(torch::kFloat32);
    all.X = torch::zeros({N, d.dof}, dopt);
    all.Y = torch::zeros({N, P, 2}, dopt);
    all.M = torch::zeros({N, P}, dopt);
    all.S = torch::zeros({P, 2}, dopt);
    auto X = all.X.accessor<float, 2>();
    auto Y = all.Y.accessor<float, 3>();
    auto M = all.M.accessor<float, 2>();
    auto S = all.S.accessor<float, 2>();
    for (int p = 0; p < P; ++p) {
      S[p][0] = net.y_scale[2 * p];
      S[p][1] = net.y_scale[2 * p + 1];
    }
    for (long i = 0; i < N; ++i) {
      const Sample& s = *used[static_cast<std::size_t>(i)];
      for (int a = 0; a < d.dof; ++a) X[i][a] = (s.q[a] - net.q_mean[a]) / net.q_scale[a];
      for (const Observation& ob : s.obs) {
        const int p = ob.camera * F + ob.feature;
        Y[i][p][0] = (ob.u - net.y_mean[2 * p]) / net.y_scale[2 * p];
        Y[i][p][1] = (ob.v - net.y_mean[2 * p + 1]) / net.y_scale[2 * p + 1];
        M[i][p] = 1.0;
      }
    }
  }

  // Validation split, drawn with the seed.
  std::vector<long> idx(static_cast<std::size_t>(N));
  std::iota(idx.begin(), idx.end(), 0L);
  std::mt19937_64 rng(o.seed);
  std::shuffle(idx.begin(), idx.end(), rng);
  const long n_val = std::max(1L, std::lround(o.validation_fraction * N));
  const std::vector<long> vi(idx.begin(), idx.begin() + n_val), ti(idx.begin() + n_val, idx.end());
  const Tensors tr = rows(all, ti), va = rows(all, vi);

  NetSummary s;
  s.train_samples = static_cast<int>(N);
  s.validation_samples = static_cast<int>(n_val);
  for (double lr : o.learning_rates)
    for (double wd : o.weight_decays) {
      auto m = makeNet(net, arch, o.seed);
      const RunResult r = fit(*m, tr, &va, lr, wd, o.max_steps, o);
      s.search.push_back({lr, wd, r.best_step, r.best_val_px});
      if (o.verbose)
        std::fprintf(stderr, "  %s lr %.0e wd %.0e: validation %.3f px at step %d\n", o.method.c_str(), lr, wd,
                     r.best_val_px, r.best_step);
      if (r.best_step > 0 && (s.chosen.best_step == 0 || r.best_val_px < s.chosen.validation_px)) s.chosen = s.search.back();
    }
  if (s.chosen.best_step == 0)
    throw std::runtime_error("training " + o.method + ": every configuration diverged (no finite validation error)");

  // The chosen configuration, retrained on every training sample.
  auto m = makeNet(net, arch, o.seed);
  fit(*m, all, nullptr, s.chosen.learning_rate, s.chosen.weight_decay, std::max(s.chosen.best_step, o.eval_every), o);
  {
    torch::NoGradGuard ng;
    s.train_mean_px = meanPixelError(m->forward(all.X), all);
  }
  for (std::size_t k = 0; k < m->lin.size(); ++k) {
    NetLayer L;
    L.W = toEigen(m->lin[k]->weight);
    L.b = toEigen(m->lin[k]->bias).col(0);
    L.activation = m->act[k];
    net.layers.push_back(std::move(L));
  }
  net.validate();
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = s;
  return net;
}

}  // namespace dvs::torchnet
