// The Q-switch's cost per collection step, as a share of that step (METHODS.md "Batched
// Q-switch"; target <= 15%). One iteration = one QMP collection step over N instances:
//   policy inference  T actor forwards over all N states + sampling      (counter policy_ms)
//   Q-switch          task i's critic on its instances' T proposals, argmax (qswitch_ms)
//   simulation        env.step of the real env family with T tasks          (sim_ms)
// T = 4: manipulation, and the point task with 4 tasks; T = 5: reacher; T = 10: maze. Networks are the paper's 2 x 256 tanh for actor and critics; scores use
// min(Q1, Q2) on the sampled action (the defaults). `own_policy_ms` is the Separated step's
// inference (each instance's own actor only), for the overhead QMP adds.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "common/peak.hpp"
#include "rl/eval.hpp"
#include "rl/gate/gate.hpp"
#include "rl/sac.hpp"
#include "rl/timer.hpp"
#include "sim/registry.hpp"

namespace {

struct Case {
  const char* env;
  int n_task;
};

void BM_QSwitchStep(benchmark::State& state, Case cs, int N, int threads, bool score_min, int hold) {
  qmp::bench::ThreadScope scope(threads);
  qmp::sim::EnvOptions opt;
  if (std::string(cs.env) == "point") opt["tasks"] = std::to_string(cs.n_task);
  auto env = qmp::sim::find_env_family(cs.env).make(N, 1, opt);
  env->set_threads(threads);
  env->reset_all();
  qmp::rl::SacConfig c;
  c.obs_dim = env->obs_dim();
  c.act_dim = env->act_dim();
  c.n_task = env->n_task();
  c.hidden = {256, 256};
  c.threads = threads;
  qmp::rl::Sac sac(c);
  qmp::rl::GateConfig gc;
  gc.kind = qmp::rl::GateKind::kQSwitch;
  gc.score_min = score_min;
  gc.hold = hold;
  qmp::rl::BehaviourGate gate(sac, env->task_ids(), gc, 2);
  qmp::rl::BehaviourGate own(sac, env->task_ids(), qmp::rl::GateConfig{}, 2);
  std::vector<float> obs(size_t(c.obs_dim) * N), act(size_t(c.act_dim) * N);
  double sim = 0, own_s = 0;
  auto one_step = [&] {
    std::copy(env->obs(), env->obs() + obs.size(), obs.begin());
    gate.act(obs.data(), true, act.data());
    qmp::rl::Stopwatch clock;
    env->step(act.data());
    return clock.lap();
  };
  one_step();  // warm-up: first touch of every workspace
  const qmp::rl::GateTimes t0 = gate.times();
  for (auto _ : state) sim += one_step();
  // The own-policy step on the same states (what Separated pays), outside the timed loop.
  for (int k = 0; k < 3; ++k) own.act(obs.data(), false, act.data());
  own_s = own.times().policy / 3;
  const double n = double(state.iterations());
  const double policy = (gate.times().policy - t0.policy) / n, qs = (gate.times().qswitch - t0.qswitch) / n;
  sim /= n;
  state.counters["sim_ms"] = 1e3 * sim;
  state.counters["policy_ms"] = 1e3 * policy;
  state.counters["qswitch_ms"] = 1e3 * qs;
  state.counters["own_policy_ms"] = 1e3 * own_s;
  state.counters["qswitch_share"] = qs / (sim + policy + qs);
  state.counters["qmp_overhead_share"] = (policy + qs - own_s) / (sim + policy + qs);
  state.counters["env_steps_per_s"] = benchmark::Counter(double(N) * n, benchmark::Counter::kIsRate);
}

const bool registered = [] {
  for (Case cs : {Case{"point", 4}, Case{"manipulation", 4}, Case{"reacher", 5}, Case{"maze", 10}})
    for (int N : {1024, 4096})
      for (int th : {1, 2})
        for (bool mn : {true, false})
          benchmark::RegisterBenchmark(("qswitch_step/" + std::string(cs.env) + "/T:" + std::to_string(cs.n_task) +
                                        "/N:" + std::to_string(N) + "/threads:" + std::to_string(th) +
                                        (mn ? "/min" : "/q1"))
                                           .c_str(),
                                       BM_QSwitchStep, cs, N, th, mn, 1)
              ->UseRealTime()
              ->Unit(benchmark::kMillisecond);
  // qswitch.hold = 4: only the instances whose hold ran out are scored (here all of them
  // every 4th step, since no episode ends in the loop).
  for (int N : {1024, 4096})
    benchmark::RegisterBenchmark(("qswitch_step/maze/T:10/N:" + std::to_string(N) + "/threads:2/min/hold:4").c_str(),
                                 BM_QSwitchStep, Case{"maze", 10}, N, 2, true, 4)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
