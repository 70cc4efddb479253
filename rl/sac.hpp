// Soft Actor-Critic for T tasks (Haarnoja et al. 2018, METHODS.md "SAC, as used here").
//
// A *unit* is one independent SAC learner: an actor, twin critics, their Polyak targets and a
// temperature per head. The network variant decides the units:
//   separate  -> T units, unit t = task t (1 head)
//   shared    -> 1 unit, 1 head, its batch pooled uniformly from all tasks' buffers
//   multihead -> 1 unit, T heads (shared trunk), batch_size columns per task
// Units update in parallel (OpenMP, one unit per thread at a time). A unit's randomness comes
// from its own streams (replay indices, reparameterisation noise), and no value is reduced
// across threads, so results are bit-identical for any thread count.
//
// A method = network variant x behaviour gate x extra actor-loss terms: the gate lives in the
// trainer and scores candidate actions with q_values(); extra terms plug in via ActorLossTerm.
#pragma once

#include <cmath>
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "kernels/linear.hpp"
#include "kernels/packed_weights.hpp"
#include "kernels/param_block.hpp"
#include "kernels/rng.hpp"
#include "rl/network.hpp"
#include "rl/replay.hpp"

namespace qmp::rl {

struct SacConfig {
  // Problem.
  int obs_dim = 0;
  int act_dim = 0;
  int n_task = 1;
  NetVariant variant = NetVariant::kSeparate;
  // Networks: actor and critics alike (paper Table 1: 2 x 256, tanh).
  std::vector<int> hidden = {256, 256};
  kernels::Activation activation = kernels::Activation::kTanh;
  // SAC.
  int batch_size = 256;        // per task (shared: pooled batch of this size)
  float gamma = 0.99f;         // discount
  float polyak_keep = 0.995f;  // target <- keep target + (1 - keep) online ("tau 0.995")
  float lr_actor = 3e-4f;
  float lr_critic = 3e-4f;
  float lr_alpha = 3e-4f;
  float init_log_alpha = 0.0f;
  float target_entropy = std::numeric_limits<float>::quiet_NaN();  // NaN: -act_dim
  float log_std_min = -20.0f;
  float log_std_max = 2.0f;
  bool log_std_pass_inward = false;  // kernels::TanhGaussianConfig::pass_inward
  uint64_t seed = 0;
  int threads = 0;  // OpenMP threads for the per-unit updates; 0: the OpenMP default
  // Units left over after whole rounds of one unit per thread (all units when there are fewer
  // units than threads) split their products across the threads. That costs a fork/join per
  // product, cheap on an idle machine and slow on an oversubscribed one; false runs them on
  // one thread. Results are the same either way.
  bool split_leftover_units = true;

  float resolved_target_entropy() const { return std::isnan(target_entropy) ? -float(act_dim) : target_entropy; }
  int n_units() const { return variant == NetVariant::kSeparate ? n_task : 1; }
  int n_heads() const { return variant == NetVariant::kMultihead ? n_task : 1; }
  // Columns of one unit's batch.
  int unit_batch() const { return variant == NetVariant::kMultihead ? n_task * batch_size : batch_size; }
  // Throws std::invalid_argument naming the field and the expected value.
  void validate() const;
};

// One head's metrics from one update, CleanRL's names (metric_names() order).
struct SacMetrics {
  double qf1_loss = 0, qf2_loss = 0;      // mean (Q_k(s, a) - y)^2
  double qf1_values = 0, qf2_values = 0;  // mean Q_k(s, a)
  double actor_loss = 0;                  // mean (alpha log pi(a~|s) - min_k Q_k(s, a~))
  double alpha = 0;                       // temperature used in this update
  double alpha_loss = 0;                  // mean (-log alpha (log pi + target_entropy))
  double entropy = 0;                     // -mean log pi(a~|s)
  double extra_actor_loss = 0;            // sum of ActorLossTerm values
  // How stuck the policy head is: the fraction of raw log-stds outside [log_std_min,
  // log_std_max] (clamped there, so no gradient reaches them), and of actions with |a| > 0.999
  // (tanh's slope below 0.002), over the batch's states and action dimensions.
  double log_std_clamped = 0, action_saturated = 0;
};
std::vector<std::string> metric_names();  // "losses/qf1_loss", ...
std::vector<double> metric_values(const SacMetrics& m);

// Per-unit stage times (seconds, accumulated over updates). For profiles only.
struct SacStageTimes {
  double sample = 0, target = 0, critic = 0, actor = 0, alpha = 0, polyak = 0;
  SacStageTimes& operator+=(const SacStageTimes& o);
  double total() const { return sample + target + critic + actor + alpha + polyak; }
};

// The batch and the per-sample intermediates of one unit's update (sizes fixed at
// construction, so an update never allocates). Column j belongs to head h when
// seg[h] <= j < seg[h + 1].
template <class T>
struct SacScratch {
  std::vector<ptrdiff_t> seg;         // (n_heads + 1)
  std::vector<T> obs, next_obs;       // (obs_dim x N), ld obs_dim
  std::vector<T> act;                 // (act_dim x N), ld act_dim
  std::vector<T> reward, terminated;  // (N)
  std::vector<T> eps_next, eps_pi;    // (act_dim x N) N(0, 1) noise for a' ~ pi(s') and a~ ~ pi(s)
  std::vector<T> a_next, a_pi;        // (act_dim x N)
  std::vector<T> logp_next, logp_pi;  // (N)
  std::vector<T> y;                   // (N) TD target
  std::vector<T> dq1, dq2;            // (N) d loss / d Q_k
  std::vector<T> sa;                  // (obs_dim + act_dim x N), ld ld_sa: critic input [s; a]
  std::vector<T> d_sa1, d_sa2;        // (act_dim x N): d actor_loss / d a through Q_1, Q_2
  std::vector<T> head_pi;             // (2 act_dim x N), ld 2 act_dim: actor output on s
  std::vector<T> d_head;              // (2 act_dim x N), ld 2 act_dim
  std::vector<T> d_act;               // (act_dim x N)
  std::vector<T> d_logp;              // (N)
  std::vector<T> alpha;               // (n_heads) exp(log alpha) used by this update
  ptrdiff_t ld_sa = 0;
  int N() const { return static_cast<int>(seg.back()); }
};

template <class T>
struct SacUnit;

// The networks' activations and backward scratch for one update: about 2.5 MB at 2 x 256 and
// batch 256, so Sac keeps one per thread rather than one per unit. The units a thread updates
// in turn then reuse memory that is still in its cache instead of streaming T copies (every
// update writes it before reading it, so nothing carries over between units).
template <class T>
struct SacWorkspace {
  SacWorkspace() = default;
  SacWorkspace(const HeadedNet& actor_net, const HeadedNet& critic_net, ptrdiff_t max_cols);
  explicit SacWorkspace(const SacUnit<T>& u);  // for u's batch
  HeadedWorkspace<T> actor, q1, q2;
  void set_gemm_threads(int n) {
    actor.set_gemm_threads(n);
    q1.set_gemm_threads(n);
    q2.set_gemm_threads(n);
  }
};

template <class T>
struct SacUnit {
  SacUnit(const SacConfig& cfg, int unit_index);
  SacUnit(SacUnit&&) = delete;  // `packed` points into the blocks
  SacUnit& operator=(SacUnit&&) = delete;
  int index = 0;
  int n_heads = 1;
  HeadedNet actor;         // in actor_block; head output (2 act_dim): [mean; log_std]
  HeadedNet q1, q2;        // in critic_block and, with the same layout, target_block
  kernels::ParamBlock<T> actor_block, critic_block, target_block, alpha_block;
  // The weights packed for the bf16 products (kernels/packed_weights.hpp), refreshed after each
  // optimiser step; float units only (null for double ones).
  struct PackedNets {
    kernels::PackedWeights actor, critic, target;
  };
  std::unique_ptr<PackedNets> packed;
  kernels::TensorView log_alpha;  // (n_heads) in alpha_block
  kernels::RngStream sample_rng;  // replay indices
  kernels::RngStream noise_rng;   // reparameterisation noise
  SacScratch<T> s;
  SacStageTimes times;
  // FNV-1a over every block (params, grads, Adam moments) and the Adam step counts.
  uint64_t hash() const;
};

template <class T>
class ActorLossTerm;

// One SAC gradient step of one unit on the batch and noise already in u.s (the paper's update,
// top to bottom): TD target, critic step, actor step, temperature step, Polyak. Writes one
// SacMetrics per head. `extra` (may be null) adds terms to the actor loss.
template <class T>
void sac_update(SacUnit<T>& u, SacWorkspace<T>& ws, const SacConfig& cfg, std::span<SacMetrics> metrics,
                ActorLossTerm<T>* extra = nullptr);
// The same with a workspace of its own (allocated per call: for tests and one-off updates).
template <class T>
void sac_update(SacUnit<T>& u, const SacConfig& cfg, std::span<SacMetrics> metrics, ActorLossTerm<T>* extra = nullptr);

// Extra actor-loss terms (e.g. DnC's KL to the other policies), added to the SAC actor loss of
// one unit before its Adam step. Gradients flow to that unit's actor only.
template <class T>
class ActorLossTerm {
 public:
  virtual ~ActorLossTerm() = default;
  // Called on the calling thread before the parallel update: snapshot what the term reads
  // from other units (their params are being written during the update).
  virtual void before_update(std::span<SacUnit<T>* const> units) {}
  // Called inside unit u's update after the SAC actor gradient d loss / d head (u.s.d_head,
  // on the batch's states u.s.obs with the head output u.s.head_pi) is formed and before the
  // actor's backward pass: add this term's d / d head into u.s.d_head for head h's columns.
  // Returns the term's loss value for head h. Must only touch unit u.
  virtual double add_head_grad(SacUnit<T>& u, int h) { return 0.0; }
  // Called after the actor's backward pass, before Adam: may accumulate further gradients into
  // u.actor_block.grads() (headed_backward with beta = 1, on its own workspace). Returns the
  // added loss value for head h.
  virtual double add_param_grad(SacUnit<T>& u, int h) { return 0.0; }
};

// FLOPs of one unit's update (2 per multiply-add of every product done: forward, dW, and dX
// where computed). Elementwise work (activations, tanh-Gaussian, Adam) is not counted.
double sac_update_flops(const SacConfig& cfg);

// Scratch for inference calls (gates, collection, evaluation) on up to max_cols columns.
struct SacInference {
  SacInference(const SacConfig& cfg, int max_cols);
  int max_cols;
  std::vector<ptrdiff_t> seg;
  std::vector<float> sa, head, logp;
  ptrdiff_t ld_sa;
  SacWorkspace<float> ws;
};

// T tasks' SAC learners and their parallel update.
class Sac {
 public:
  explicit Sac(const SacConfig& cfg);

  const SacConfig& config() const { return cfg_; }
  int n_task() const { return cfg_.n_task; }
  int n_units() const { return static_cast<int>(units_.size()); }
  int unit_of_task(int t) const { return cfg_.variant == NetVariant::kSeparate ? t : 0; }
  int head_of_task(int t) const { return cfg_.variant == NetVariant::kMultihead ? t : 0; }
  SacUnit<float>& unit(int u) { return *units_[u]; }
  const SacUnit<float>& unit(int u) const { return *units_[u]; }

  // One gradient step for every unit: sample (parallel over units), then update (parallel over
  // units). replay: (n_task) buffers, each non-empty. Returns metrics per task (n_task).
  std::span<const SacMetrics> update(std::span<const ReplayBuffer> replay, ActorLossTerm<float>* extra = nullptr);
  // One gradient step of several learners of one shape (the seeds of one config, trained in one
  // process): all their units form one parallel batch, on the first learner's thread count.
  // Each learner ends exactly as its own update() would leave it. replay[k] and extra[k] (may
  // be null) belong to sacs[k]; last_metrics() then holds each one's metrics.
  static void update_together(std::span<Sac* const> sacs, std::span<const std::span<const ReplayBuffer>> replay,
                              std::span<ActorLossTerm<float>* const> extra);
  std::span<const SacMetrics> last_metrics() const { return task_metrics_; }

  // ---- inference: task t's networks on n columns (n <= inf.max_cols) ----------------------
  // Actor head (2A x n), ld 2A: rows [0, A) mean, [A, 2A) raw log-std.
  void actor_head(int task, const float* obs, ptrdiff_t ld_obs, int n, float* head, SacInference& inf) const;
  // Actions (A x n), ld ld_act: tanh(mean) when eps is null, else a ~ pi (eps: (A x n), ld A);
  // log_prob (n) is written when non-null and eps is given.
  void act(int task, const float* obs, ptrdiff_t ld_obs, int n, const float* eps, float* action, ptrdiff_t ld_act,
           float* log_prob, SacInference& inf) const;
  // Q_1 and Q_2 of task t on (s, a) pairs: q1, q2 (n); either may be null.
  void q_values(int task, const float* obs, ptrdiff_t ld_obs, const float* action, ptrdiff_t ld_act, int n, float* q1,
                float* q2, SacInference& inf) const;

  // Hash of every unit (params, grads, moments, step counts): the determinism tests compare it.
  uint64_t hash() const;
  SacStageTimes stage_times() const;  // summed over units (for logs; never feeds results)
  double flops_per_update() const { return sac_update_flops(cfg_) * n_units(); }

  // Checkpoint of every block, step count and RNG counter.
  void save(std::ostream& os) const;
  void load(std::istream& is);

 private:
  void sample_unit(int u, std::span<const ReplayBuffer> replay);
  void check_replay(std::span<const ReplayBuffer> replay) const;
  std::span<const ptrdiff_t> inference_seg(int task, int n, SacInference& inf) const;

  SacConfig cfg_;
  std::vector<std::unique_ptr<SacUnit<float>>> units_;
  std::vector<SacWorkspace<float>> thread_ws_;  // (threads of the last update) see SacWorkspace
  std::vector<SacMetrics> head_metrics_;  // (n_units x n_heads)
  std::vector<SacMetrics> task_metrics_;  // (n_task)
};

}  // namespace qmp::rl
