#include "rl/stats/dispersion.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/rng_streams.hpp"

namespace qmp::rl::stats {

namespace {

void check_counts(std::span<const int> successes, int episodes) {
  if (episodes < 1) throw std::invalid_argument("dispersion test: episodes must be >= 1, got " + std::to_string(episodes));
  for (int c : successes)
    if (c < 0 || c > episodes)
      throw std::invalid_argument("dispersion test: a success count must be in [0, " + std::to_string(episodes) +
                                  "], got " + std::to_string(c));
}

// Binomial(n, p)'s cumulative distribution, P(X <= k) for k = 0..n, its last entry exactly 1.
std::vector<double> binomial_cdf(int n, double p) {
  std::vector<double> cdf(size_t(n) + 1);
  const double log_p = std::log(p), log_q = std::log1p(-p), log_n_fact = std::lgamma(n + 1.0);
  double sum = 0;
  for (int k = 0; k <= n; ++k) {
    sum += std::exp(log_n_fact - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0) + k * log_p + (n - k) * log_q);
    cdf[k] = sum;
  }
  cdf.back() = 1.0;
  return cdf;
}

// A uniform double in [0, 1) from two 32-bit words (53 bits).
double unit_double(uint32_t hi, uint32_t lo) {
  return double((uint64_t(hi) << 21) ^ (uint64_t(lo) >> 11)) * 0x1.0p-53;
}

}  // namespace

double pearson_dispersion(std::span<const int> successes, int episodes) {
  check_counts(successes, episodes);
  if (successes.empty()) return 0;
  double total = 0;
  for (int c : successes) total += c;
  // About the mean count m = n p, not n times p: equal counts then give exactly 0.
  const double n = episodes, m = total / double(successes.size());
  if (m <= 0 || m >= n) return 0;
  double x2 = 0;
  for (int c : successes) x2 += (c - m) * (c - m);
  return x2 / (m * (1 - m / n));
}

DispersionTest binomial_dispersion_test(std::span<const int> successes, int episodes, uint64_t seed,
                                        uint32_t test_index, int reps) {
  if (successes.size() < 2)
    throw std::invalid_argument("dispersion test: needs at least 2 evaluations, got " + std::to_string(successes.size()));
  if (reps < 1) throw std::invalid_argument("dispersion test: reps must be >= 1, got " + std::to_string(reps));
  DispersionTest t;
  t.evaluations = int(successes.size());
  t.episodes = episodes;
  t.statistic = pearson_dispersion(successes, episodes);
  double total = 0;
  for (int c : successes) total += c;
  t.rate = total / (double(episodes) * t.evaluations);
  if (t.rate <= 0 || t.rate >= 1) return t;  // p_value 1: one unchanging policy gives these counts surely

  const std::vector<double> cdf = binomial_cdf(episodes, t.rate);
  kernels::RngStream rng(seed, kernels::streams::kDispersion(test_index));
  std::vector<int> draw(successes.size());
  // Ties count as at least as extreme; the relative slack absorbs the rounding of equal sums.
  const double bar = t.statistic * (1 - 1e-12);
  int64_t as_extreme = 0;
  for (int r = 0; r < reps; ++r) {
    for (size_t i = 0; i < draw.size(); ++i) {
      const kernels::Philox4x32Block b = rng.block();
      const double u = unit_double(b.w[0], b.w[1]);
      draw[i] = int(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
    }
    as_extreme += pearson_dispersion(draw, episodes) >= bar;
  }
  t.p_value = double(as_extreme + 1) / double(reps + 1);
  return t;
}

}  // namespace qmp::rl::stats
