// Uses the installed libraries as another program would: the registries, an env stepped in a
// batch (its data found through QMP_DATA_DIR, since this binary is outside the install prefix),
// and a preset resolved into a training config.
#include <cstdio>
#include <vector>

#include "rl/config/train_config.hpp"
#include "rl/methods/method.hpp"
#include "rl/trainer/trainer.hpp"
#include "sim/registry.hpp"

int main() {
  for (const qmp::sim::EnvFamily& f : qmp::sim::env_families()) std::printf("env %s\n", f.name.c_str());
  for (const qmp::rl::MethodSpec& m : qmp::rl::methods()) std::printf("method %s\n", m.name.c_str());
  auto env = qmp::sim::find_env_family("maze").make(8, 0, {});
  env->reset_all();
  std::vector<float> actions(static_cast<size_t>(env->act_dim()) * env->n_env(), 0.5f);
  for (int t = 0; t < 10; ++t) env->step(actions.data());
  const qmp::rl::TrainConfig cfg = qmp::rl::resolve_config("maze", "qmp", "", {});
  std::printf("maze: %d instances stepped; preset env_steps %lld\n", env->n_env(), (long long)cfg.train.env_steps);
  return 0;
}
