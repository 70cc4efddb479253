// Divide-and-Conquer RL (Ghosh et al. 2018) adapted to SAC (METHODS.md "DnC"):
//   - the actor loss of policy i adds beta * sum_{j != i} mean_s KL(pi_j(.|s) || pi_i(.|s)),
//     gradient to pi_i only (pi_j are snapshots taken before the update);
//   - (full DnC) every 1/10 of training a central policy is fitted to all tasks' policies on
//     states from all replay buffers, and every task policy is reset to it.
// KL is taken between the Gaussians before the tanh squash (KL is invariant under the same
// invertible map), in closed form for diagonal Gaussians, log-std clamped as the policy does.
#pragma once

#include <span>
#include <vector>

#include "rl/replay.hpp"
#include "rl/sac.hpp"

namespace qmp::rl {

// KL(p || q) summed over dims, averaged over n columns and scaled by `scale`, for heads
// (2A x n) = [mu; raw log-std]. Adds scale * d/d head_q into d_head_q (when non-null).
// Returns the scaled loss.
template <class T>
double diag_gauss_kl(const T* head_p, ptrdiff_t ld_p, const T* head_q, ptrdiff_t ld_q, int A, int n, double scale,
                     T* d_head_q, ptrdiff_t ld_d, float log_std_min, float log_std_max);

enum class KlStates {
  kMixed,  // column k of unit i's KL batch is column k of task (k mod T)'s sampled batch
  kOwn,    // the unit's own batch
};

// The KL actor-loss term for a separate-networks Sac (one unit per task).
template <class T>
class DncKlTerm final : public ActorLossTerm<T> {
 public:
  DncKlTerm(const SacConfig& cfg, double beta, KlStates states);
  void before_update(std::span<SacUnit<T>* const> units) override;
  double add_param_grad(SacUnit<T>& u, int h) override;

 private:
  SacConfig cfg_;
  double beta_;
  KlStates states_;
  std::vector<SacUnit<T>*> units_;
  std::vector<std::vector<T>> snapshot_;           // (n_units) actor params before the update
  struct Work {
    std::vector<T> S, d_head;                      // (O x B), (2A x B)
    std::vector<std::vector<T>> head_j;            // (n_units) (2A x B)
    HeadedWorkspace<T> ws, ws_j;
  };
  std::vector<Work> work_;                         // (n_units): units update in parallel
};

// Distillation (full DnC): fits a central policy, initialised from task 0's actor, by
// minimising mean_i mean_{s ~ D_i} KL(pi_i(s) || pi_c(s)) (the expected negative log-likelihood
// of pi_i's actions under pi_c, up to a constant) with Adam over `steps` minibatches of
// batch_size states per task; then (reset_policies) copies it into every task's actor.
// Returns the mean KL of the central policy to the local ones on a held-out batch, before and
// after the fit. Randomness: stream (kReplay, 0x30000 + index), a pure function of index.
struct DistillResult {
  double kl_before = 0, kl_after = 0;
};
DistillResult dnc_distill(Sac& sac, std::span<const ReplayBuffer> replay, int steps, float lr, uint64_t seed,
                          uint64_t index, bool reset_policies = true);

}  // namespace qmp::rl
