// A check that a critic is not diverging: its Q values against the largest soft return the
// rewards it learns from allow. A critic that runs away (overestimation feeding on itself
// through the bootstrapped target) can climb far above any return the env can pay while every
// value stays finite, so the blow-up counters never see it; this bound does.
#pragma once

#include "rl/replay.hpp"

namespace qmp::rl {

// The entropy of the uniform distribution on [-1, 1]^act_dim, the most any policy whose
// actions lie in that box (SAC's tanh-squashed Gaussian) can have: act_dim ln 2.
double max_action_entropy(int act_dim);

// The largest soft Q value (SAC's: Q(s, a) = r + gamma E[Q(s', a') - alpha log pi(a'|s')]) that
// any policy can have when no reward exceeds r_max: the first step pays at most r_max, every
// later one at most r_max + alpha max_action_entropy, and a terminal step ends the sum, so
//   Q <= r_max + gamma max(0, r_max + alpha H_max) / (1 - gamma).
// A policy drawing uniform actions where every reward is r_max attains it.
double soft_q_upper_bound(double r_max, double alpha, int act_dim, double gamma);

// How far above the bound a critic's mean may go before it counts as over it: a fitted critic
// overshoots by noise, so the slack is this fraction of the largest return magnitude the
// rewards and the entropy bonus allow, (max |r| + alpha H_max) / (1 - gamma).
inline constexpr double kCriticBoundSlack = 0.1;

struct CriticCheck {
  double mean_q1 = 0;  // the critic's mean Q1 over the interval checked
  double bound = 0;    // soft_q_upper_bound plus the slack
  bool over = false;   // mean_q1 > bound, or mean_q1 not finite
};

// One critic over one interval of updates: its mean Q1 (mean over the updates of each batch's
// mean), the largest temperature it used and the rewards of the buffers it samples from. An
// empty reward range (nothing stored) bounds nothing: never over then, unless Q1 is not finite.
CriticCheck check_critic(double mean_q1, double alpha_max, const RewardRange& rewards, int act_dim, double gamma);

}  // namespace qmp::rl
