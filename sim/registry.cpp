#include "sim/registry.hpp"
#include "kernels/rng_streams.hpp"

#include <stdexcept>

#include "sim/io/text_file.hpp"
#include "sim/manipulation/manipulation_env.hpp"
#include "sim/maze/maze_env.hpp"
#include "sim/point/point.hpp"
#include "sim/reacher/reacher.hpp"

namespace qmp::sim {

// Each family's registration function lives beside its env; this list is the one place that
// names them all.

const std::vector<EnvFamily>& env_families() {
  static const std::vector<EnvFamily> families = [] {
    std::vector<EnvFamily> f;
    f.push_back(maze_family());
    f.push_back(reacher::reacher_family());
    f.push_back(manipulation::manipulation_family());
    f.push_back(point_family());  // the small built-in task the learners are tested on
    return f;
  }();
  return families;
}

std::vector<std::string> env_family_names() {
  std::vector<std::string> names;
  for (const EnvFamily& f : env_families()) names.push_back(f.name);
  return names;
}

const EnvFamily& find_env_family(const std::string& name) {
  for (const EnvFamily& f : env_families())
    if (f.name == name) return f;
  throw std::invalid_argument("unknown env '" + name + "' (expected one of: " + io::join(env_family_names()) + ")");
}

namespace {
class RandomPolicy final : public BatchPolicy {
 public:
  explicit RandomPolicy(uint64_t seed) : seed_(seed) {}
  void act(const BatchEnv& env, float* actions) override {
    // One block of draws per step, addressed by the step count: reproducible for any threads.
    const size_t n = static_cast<size_t>(env.act_dim()) * env.n_env();
    counter_ = kernels::fill_uniform(actions, n, -1.0f, 1.0f, seed_,
                                     kernels::streams::kRandomPolicy(), counter_);
  }

 private:
  uint64_t seed_;
  uint64_t counter_ = 0;
};
}  // namespace

std::unique_ptr<BatchPolicy> make_random_policy(uint64_t seed) { return std::make_unique<RandomPolicy>(seed); }

}  // namespace qmp::sim
