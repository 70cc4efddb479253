#include "rl/critic_bound.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace qmp::rl {

double max_action_entropy(int act_dim) { return double(act_dim) * std::numbers::ln2; }

double soft_q_upper_bound(double r_max, double alpha, int act_dim, double gamma) {
  return r_max + gamma * std::max(0.0, r_max + alpha * max_action_entropy(act_dim)) / (1.0 - gamma);
}

CriticCheck check_critic(double mean_q1, double alpha_max, const RewardRange& rewards, int act_dim, double gamma) {
  CriticCheck c;
  c.mean_q1 = mean_q1;
  if (!std::isfinite(mean_q1)) {
    c.bound = NAN;
    c.over = true;
    return c;
  }
  if (rewards.empty()) {
    c.bound = INFINITY;
    return c;
  }
  const double alpha = std::max(0.0, alpha_max);
  const double scale = (double(rewards.magnitude()) + alpha * max_action_entropy(act_dim)) / (1.0 - gamma);
  c.bound = soft_q_upper_bound(rewards.hi, alpha, act_dim, gamma) + kCriticBoundSlack * scale;
  c.over = mean_q1 > c.bound;
  return c;
}

}  // namespace qmp::rl
