// Every environment family registers itself here by name, with its scripted expert. Adding a
// family touches sim/ and one entry in registry.cpp.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sim/batch.hpp"

namespace qmp::sim {

// A policy that acts for every instance of an env at once: writes (act_dim x n_env) actions
// from the env's current outputs. Scripted experts and the random floor implement it.
class BatchPolicy {
 public:
  virtual ~BatchPolicy() = default;
  virtual void act(const BatchEnv& env, float* actions) = 0;
  // Called after env.step() so a stateful controller can see which instances were reset.
  virtual void observe_step(const BatchEnv& env) {}
};

// Env options as strings, e.g. {"maze": "path/to/layout.toml"} from `--set env.maze=PATH`.
// Each family validates its own keys: an unknown key is an error that names it.
using EnvOptions = std::map<std::string, std::string>;

struct EnvFamily {
  std::string name;
  std::string description;
  // n_env instances, tasks assigned round-robin unless the family says otherwise.
  std::function<std::unique_ptr<BatchEnv>(int n_env, uint64_t seed, const EnvOptions&)> make;
  // The family's scripted expert for an env it made.
  std::function<std::unique_ptr<BatchPolicy>(const BatchEnv&)> make_expert;
};

const std::vector<EnvFamily>& env_families();
// The families' names in registration order: what config validation, errors and help list.
std::vector<std::string> env_family_names();
// Throws std::invalid_argument naming the unknown family and listing the known ones.
const EnvFamily& find_env_family(const std::string& name);

// Uniform random actions in [-1, 1]: the floor every task is measured against.
std::unique_ptr<BatchPolicy> make_random_policy(uint64_t seed);

}  // namespace qmp::sim
