// Did a policy change between evaluations? A run evaluates its deterministic policies every
// interval on `episodes` fresh episodes per task (each evaluation resets a new env, so its
// episodes are independent draws of the task's start distribution). While a task's policy
// stays the same, its success counts are therefore Binomial(episodes, p) draws of one p; a
// policy that changes between evaluations spreads them wider. This is the test of that null:
// Pearson's dispersion statistic of the counts, with a parametric-bootstrap p-value (exact in
// distribution for the small counts evaluations have, where the chi-square approximation is poor).
#pragma once

#include <cstdint>
#include <span>

namespace qmp::rl::stats {

struct DispersionTest {
  int evaluations = 0;
  int episodes = 0;        // per evaluation
  double rate = 0;         // the pooled success rate, sum of successes / (evaluations * episodes)
  double statistic = 0;    // Pearson's X^2 about it
  double p_value = 1;      // P(X^2 >= statistic) under one unchanging policy of that rate
};

// X^2 = sum_i (c_i - n p)^2 / (n p (1 - p)), p the pooled rate; 0 when p is 0 or 1 (the counts
// cannot spread). Throws std::invalid_argument unless episodes >= 1 and every count is in
// [0, episodes].
double pearson_dispersion(std::span<const int> successes, int episodes);

// The test: `reps` sets of as many Binomial(episodes, rate) counts, each scored by its own
// pooled rate; p_value = (1 + #{X^2_rep >= X^2}) / (reps + 1), 1 when rate is 0 or 1. Draws come
// from stream kDispersion(test_index) keyed by `seed`, so a report is reproducible. Throws
// std::invalid_argument for fewer than 2 evaluations, reps < 1, or what pearson_dispersion refuses.
DispersionTest binomial_dispersion_test(std::span<const int> successes, int episodes, uint64_t seed,
                                        uint32_t test_index, int reps);

}  // namespace qmp::rl::stats
