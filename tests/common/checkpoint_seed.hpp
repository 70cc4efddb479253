// The learner and replay buffers of the checkpoint fuzz seed's run (tests/fuzz/corpus/checkpoint:
// point, qmp, 8 x 8 networks, capacity 64), for the fuzz target and the format's unit tests.
#pragma once

#include <memory>
#include <vector>

#include "rl/methods/method.hpp"
#include "rl/replay.hpp"
#include "rl/sac.hpp"
#include "sim/registry.hpp"

namespace qmp::test {

struct SeedRunLearner {
  SeedRunLearner() {
    const sim::BatchSpec spec = sim::find_env_family("point").make(1, 0, {})->spec();
    rl::SacConfig sc;
    sc.obs_dim = spec.obs_dim;
    sc.act_dim = spec.act_dim;
    sc.n_task = spec.n_task;
    sc.variant = rl::find_method("qmp").variant;
    sc.hidden = {8, 8};
    sc.batch_size = 8;
    sc.threads = 1;
    sac = std::make_unique<rl::Sac>(sc);
    for (int t = 0; t < spec.n_task; ++t) replay.emplace_back(spec.obs_dim, spec.act_dim, 64);
  }
  std::unique_ptr<rl::Sac> sac;
  std::vector<rl::ReplayBuffer> replay;
};

}  // namespace qmp::test
