// The libtorch peer: the same SAC update (twin critics, Polyak targets, learned temperature,
// Adam everywhere, tanh-Gaussian actor, the same shapes and hyperparameters) written the way
// libtorch code usually is: nn::Sequential modules, autograd, torch::optim::Adam. T tasks are
// updated one after another with at::set_num_threads(threads) intra-op threads.
// Settings (OpenBLAS threads, glibc malloc tunables) come from the environment the binary is
// started in; bench/run_sac_bench.sh runs it at the defaults and at PEERS.md's best settings.
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <cmath>
#include <string>
#include <vector>

#include "common/peak.hpp"
#include "sac_shapes.hpp"

namespace {

using qmp::bench::SacShape;

torch::nn::Sequential mlp(int in, int hidden, int out) {
  return torch::nn::Sequential(torch::nn::Linear(in, hidden), torch::nn::Tanh(), torch::nn::Linear(hidden, hidden),
                               torch::nn::Tanh(), torch::nn::Linear(hidden, out));
}

struct TorchSacTask {
  int obs_dim, act_dim, batch;
  double gamma = 0.99, keep = 0.995, lr = 3e-4, target_entropy;
  torch::nn::Sequential actor, q1, q2, q1_t, q2_t;
  torch::Tensor log_alpha;
  std::unique_ptr<torch::optim::Adam> pi_opt, q_opt, a_opt;
  // Replay (capacity x dim) tensors, filled with random data.
  torch::Tensor r_obs, r_act, r_rew, r_next, r_done;

  TorchSacTask(const SacShape& s, int capacity)
      : obs_dim(s.obs_dim), act_dim(s.act_dim), batch(s.batch), target_entropy(-double(s.act_dim)) {
    const int h = qmp::bench::kSacHidden;
    actor = mlp(obs_dim, h, 2 * act_dim);
    q1 = mlp(obs_dim + act_dim, h, 1);
    q2 = mlp(obs_dim + act_dim, h, 1);
    q1_t = mlp(obs_dim + act_dim, h, 1);
    q2_t = mlp(obs_dim + act_dim, h, 1);
    copy_params(q1_t, q1);
    copy_params(q2_t, q2);
    log_alpha = torch::zeros({1}, torch::requires_grad());
    pi_opt = std::make_unique<torch::optim::Adam>(actor->parameters(), torch::optim::AdamOptions(lr));
    std::vector<torch::Tensor> qp = q1->parameters();
    for (auto& p : q2->parameters()) qp.push_back(p);
    q_opt = std::make_unique<torch::optim::Adam>(qp, torch::optim::AdamOptions(lr));
    a_opt = std::make_unique<torch::optim::Adam>(std::vector<torch::Tensor>{log_alpha}, torch::optim::AdamOptions(lr));
    r_obs = torch::rand({capacity, obs_dim}) * 2 - 1;
    r_act = torch::rand({capacity, act_dim}) * 2 - 1;
    r_rew = torch::rand({capacity, 1}) * 2 - 1;
    r_next = torch::rand({capacity, obs_dim}) * 2 - 1;
    r_done = (torch::rand({capacity, 1}) < 0.05).to(torch::kFloat);
  }

  static void copy_params(torch::nn::Sequential& dst, torch::nn::Sequential& src) {
    torch::NoGradGuard ng;
    auto d = dst->parameters(), s = src->parameters();
    for (size_t i = 0; i < d.size(); ++i) d[i].copy_(s[i]);
  }

  std::pair<torch::Tensor, torch::Tensor> sample(const torch::Tensor& obs) {
    auto out = actor->forward(obs);
    auto mu = out.slice(1, 0, act_dim);
    auto log_std = out.slice(1, act_dim, 2 * act_dim).clamp(-20, 2);
    auto std = log_std.exp();
    auto eps = torch::randn_like(mu);
    auto u = mu + std * eps;
    auto a = torch::tanh(u);
    auto logp = (-0.5 * eps.pow(2) - log_std - 0.5 * std::log(2 * M_PI)).sum(1, true) -
                (2 * (std::log(2.0) - u - torch::softplus(-2 * u))).sum(1, true);
    return {a, logp};
  }

  void update() {
    auto idx = torch::randint(r_obs.size(0), {batch}, torch::kLong);
    auto obs = r_obs.index_select(0, idx), act = r_act.index_select(0, idx), rew = r_rew.index_select(0, idx);
    auto next = r_next.index_select(0, idx), done = r_done.index_select(0, idx);
    auto alpha = log_alpha.exp().detach();
    torch::Tensor y;
    {
      torch::NoGradGuard ng;
      auto [a2, logp2] = sample(next);
      auto sa2 = torch::cat({next, a2}, 1);
      auto q_next = torch::min(q1_t->forward(sa2), q2_t->forward(sa2)) - alpha * logp2;
      y = rew + gamma * (1 - done) * q_next;
    }
    auto sa = torch::cat({obs, act}, 1);
    auto qf1_loss = torch::mse_loss(q1->forward(sa), y), qf2_loss = torch::mse_loss(q2->forward(sa), y);
    q_opt->zero_grad();
    (qf1_loss + qf2_loss).backward();
    q_opt->step();

    auto [a_pi, logp] = sample(obs);
    auto sa_pi = torch::cat({obs, a_pi}, 1);
    auto min_q = torch::min(q1->forward(sa_pi), q2->forward(sa_pi));
    auto actor_loss = (alpha * logp - min_q).mean();
    pi_opt->zero_grad();
    actor_loss.backward();
    pi_opt->step();

    auto alpha_loss = (-log_alpha * (logp.detach() + target_entropy)).mean();
    a_opt->zero_grad();
    alpha_loss.backward();
    a_opt->step();

    torch::NoGradGuard ng;
    auto t1 = q1_t->parameters(), o1 = q1->parameters(), t2 = q2_t->parameters(), o2 = q2->parameters();
    for (size_t i = 0; i < t1.size(); ++i) {
      t1[i].mul_(keep).add_(o1[i], 1 - keep);
      t2[i].mul_(keep).add_(o2[i], 1 - keep);
    }
  }
};

void BM_SacUpdateTorch(benchmark::State& state, SacShape shape, int n_task, int threads) {
  const int prev = at::get_num_threads();
  at::set_num_threads(threads);
  torch::manual_seed(0);
  std::vector<std::unique_ptr<TorchSacTask>> tasks;
  for (int t = 0; t < n_task; ++t) tasks.push_back(std::make_unique<TorchSacTask>(shape, 10000));
  for (auto& t : tasks) t->update();  // warm-up
  for (auto _ : state)
    for (auto& t : tasks) t->update();
  state.counters["task_updates_per_s"] =
      benchmark::Counter(double(n_task) * double(state.iterations()), benchmark::Counter::kIsRate);
  at::set_num_threads(prev);
}

const bool registered = [] {
  for (const SacShape& s : qmp::bench::kSacShapes)
    for (int T : qmp::bench::kSacTasks)
      for (int th : qmp::bench::kSacThreads)
        benchmark::RegisterBenchmark(("sac_update/libtorch/" + std::string(s.name) + "/T:" + std::to_string(T) +
                                      "/threads:" + std::to_string(th))
                                         .c_str(),
                                     BM_SacUpdateTorch, s, T, th)
            ->UseRealTime()
            ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
