// The registry of every random stream qmp draws from (kernels/rng.hpp: a draw is a function of
// (key, stream, counter)). A stream id is a domain (high 32 bits) and an index (low 32 bits);
// each user owns a named range of indices in one domain, and the ranges are checked at compile
// time not to overlap, so no two users can ever draw the same numbers by accident. The values
// are the ones qmp has always used: committed runs (docs/runs) reproduce bit for bit.
//
// Keys: a run's streams are keyed by its seed, except the envs', which are keyed by seeds
// derived from it (env_segment_seed, eval_env_seed), so that each env segment and each
// evaluation starts fresh. tests/kernels/rng_streams_test.cpp checks that the derived keys of
// many runs and seeds do not collide with each other or with run seeds.
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "kernels/rng.hpp"

namespace qmp::kernels::streams {

struct Range {
  const char* name;
  uint32_t domain;
  uint32_t first;  // indices [first, first + count)
  uint32_t count;
  // The stream of member i of the range; i past the range is a programming error.
  constexpr uint64_t operator()(uint64_t i = 0) const {
    if (i >= count) throw std::out_of_range(std::string("stream range ") + name + ": index past its end");
    return make_stream(domain, first + static_cast<uint32_t>(i));
  }
};

// Domains (the former sim::RngDomain values).
inline constexpr uint32_t kEnvDomain = 1, kLearnerDomain = 2, kPolicyDomain = 3, kInitDomain = 4, kGateDomain = 5,
                          kBootstrapDomain = 7, kDispersionDomain = 8;

// Env instance i's resets and noise (sim::BatchEnv), keyed by the env's seed.
inline constexpr Range kEnvInstance{"env instance", kEnvDomain, 0, 0xFFFFFFFFu};
// SAC unit u: replay indices, reparameterisation noise (rl/sac.cpp).
inline constexpr Range kReplaySample{"replay sample", kLearnerDomain, 0, 0x10000u};
inline constexpr Range kUpdateNoise{"update noise", kLearnerDomain, 0x10000u, 0x10000u};
// DnC distillation k's batches (rl/methods/dnc.cpp).
inline constexpr Range kDistill{"dnc distillation", kLearnerDomain, 0x30000u, 0x10000u};
// The uniform random policy (sim/registry.cpp) and evaluation's stochastic actions (rl/eval.cpp).
inline constexpr Range kRandomPolicy{"random policy", kPolicyDomain, 0xFFFFu, 1};
inline constexpr Range kEvalPolicy{"evaluation policy", kPolicyDomain, 0x20000u, 1};
// Network initialisation: unit u's actor, critic 1 and critic 2 are 4u, 4u + 1, 4u + 2.
inline constexpr Range kInit{"network init", kInitDomain, 0, 0x40000u};
// The behaviour gate's proposals and random choices (rl/gate).
inline constexpr Range kGate{"behaviour gate", kGateDomain, 0, 1};
// Bootstrap replication r of the report's statistics (rl/stats), keyed by the report's seed.
inline constexpr Range kBootstrap{"bootstrap", kBootstrapDomain, 0, 0xFFFFFFFFu};
// The report's policy-change test k (rl/stats/dispersion.hpp), keyed by the report's seed.
inline constexpr Range kDispersion{"dispersion test", kDispersionDomain, 0, 0xFFFFFFFFu};

inline constexpr std::array kAll = {kEnvInstance, kReplaySample, kUpdateNoise, kDistill, kRandomPolicy,
                                    kEvalPolicy,  kInit,         kGate,        kBootstrap,   kDispersion};

constexpr bool overlap(const Range& a, const Range& b) {
  return a.domain == b.domain && uint64_t(a.first) < uint64_t(b.first) + b.count &&
         uint64_t(b.first) < uint64_t(a.first) + a.count;
}
constexpr bool no_two_ranges_overlap() {
  for (size_t i = 0; i < kAll.size(); ++i)
    for (size_t j = i + 1; j < kAll.size(); ++j)
      if (overlap(kAll[i], kAll[j])) return false;
  return true;
}
static_assert(no_two_ranges_overlap(), "two stream ranges overlap: give each user its own indices");

// SplitMix64's finaliser: a bijection of 64-bit words.
constexpr uint64_t mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// The key of a run's training env in segment s (the env is rebuilt at every checkpoint).
constexpr uint64_t env_segment_seed(uint64_t run_seed, uint64_t segment) {
  return mix64(run_seed * 0x100000001b3ull + segment);
}
// The key of a run's env for evaluation e.
constexpr uint64_t eval_env_seed(uint64_t run_seed, uint64_t evaluation) {
  return mix64(run_seed ^ 0x5eed5eedull) + evaluation;
}

}  // namespace qmp::kernels::streams
