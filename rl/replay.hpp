// Replay: one struct-of-arrays ring buffer per task.
//
// A transition is (s, a, r, s', terminated). Only a true termination stops bootstrapping; a
// time-out (truncation) is stored with terminated = 0, so the TD target bootstraps from s'
// (the env's final_obs, not the reset observation).
//
// Memory is reserved for the full capacity but pages are first touched when written, so a
// 1e6-transition default costs only what has been stored.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "kernels/rng.hpp"

namespace qmp::rl {

// The smallest and largest reward of some transitions; lo > hi when there are none.
struct RewardRange {
  float lo = std::numeric_limits<float>::infinity(), hi = -std::numeric_limits<float>::infinity();
  bool empty() const { return lo > hi; }
  float magnitude() const { return empty() ? 0.0f : std::max(std::abs(lo), std::abs(hi)); }  // max |r|
  RewardRange& operator|=(const RewardRange& o) {
    lo = std::min(lo, o.lo);
    hi = std::max(hi, o.hi);
    return *this;
  }
};

class ReplayBuffer {
 public:
  static constexpr size_t kDefaultCapacity = 1000000;

  ReplayBuffer(int obs_dim, int act_dim, size_t capacity = kDefaultCapacity);

  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  size_t capacity() const { return capacity_; }
  size_t size() const { return size_; }         // transitions held, <= capacity
  size_t head() const { return head_; }         // slot the next add() writes
  uint64_t total_added() const { return total_; }

  // obs, next_obs: (obs_dim); act: (act_dim). Overwrites the oldest once full.
  void add(const float* obs, const float* act, float reward, const float* next_obs, bool terminated);

  // Copies transitions idx[0..n) into column blocks: obs/next_obs (obs_dim x n) with ld_obs,
  // act (act_dim x n) with ld_act, reward/terminated (n). T = float or double.
  template <class T>
  void gather(std::span<const uint32_t> idx, T* obs, ptrdiff_t ld_obs, T* act, ptrdiff_t ld_act, T* reward,
              T* next_obs, T* terminated) const;

  // Slot accessors (slot < size()), for tests and checkpoints.
  const float* obs(size_t slot) const { return obs_.get() + slot * obs_dim_; }
  const float* next_obs(size_t slot) const { return next_obs_.get() + slot * obs_dim_; }
  const float* act(size_t slot) const { return act_.get() + slot * act_dim_; }
  float reward(size_t slot) const { return reward_[slot]; }
  bool terminated(size_t slot) const { return terminated_[slot] != 0; }
  // Over the transitions held (what the critic's targets are made of), not all ever added.
  RewardRange reward_range() const;

  // Checkpoint: dims, capacity, counters, then the first size() slots of every array.
  void save(std::ostream& os) const;
  void load(std::istream& is);  // throws if dims or capacity differ

 private:
  int obs_dim_, act_dim_;
  size_t capacity_;
  size_t size_ = 0, head_ = 0;
  uint64_t total_ = 0;
  std::unique_ptr<float[]> obs_, next_obs_, act_, reward_;  // (obs_dim x cap), (act_dim x cap), (cap)
  std::unique_ptr<uint8_t[]> terminated_;                   // (cap)
};

// Draws n slot indices uniformly from [0, size) from one stream (one Philox block each).
void sample_indices(kernels::RngStream& rng, size_t size, std::span<uint32_t> out);

// Draws n transitions uniformly from the union of several buffers (the shared network's
// pooled batch): a draw in [0, sum of sizes) picks a buffer and a slot.
// out_buffer[k] / out_slot[k] for k < n.
void sample_pooled(kernels::RngStream& rng, std::span<const ReplayBuffer* const> buffers, std::span<uint32_t> out_buffer,
                   std::span<uint32_t> out_slot);

}  // namespace qmp::rl
