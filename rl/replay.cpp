#include "rl/replay.hpp"

#include "rl/io/run_dir.hpp"

#include <algorithm>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>

namespace qmp::rl {

ReplayBuffer::ReplayBuffer(int obs_dim, int act_dim, size_t capacity)
    : obs_dim_(obs_dim), act_dim_(act_dim), capacity_(capacity) {
  if (obs_dim <= 0 || act_dim <= 0)
    throw std::invalid_argument("ReplayBuffer: obs_dim and act_dim must be positive, got " + std::to_string(obs_dim) +
                                " and " + std::to_string(act_dim));
  if (capacity == 0 || capacity >= (size_t{1} << 32))
    throw std::invalid_argument("ReplayBuffer: capacity must be in [1, 2^32), got " + std::to_string(capacity));
  // for_overwrite: no value-initialisation, so untouched capacity costs no resident memory.
  obs_ = std::make_unique_for_overwrite<float[]>(capacity * obs_dim);
  next_obs_ = std::make_unique_for_overwrite<float[]>(capacity * obs_dim);
  act_ = std::make_unique_for_overwrite<float[]>(capacity * act_dim);
  reward_ = std::make_unique_for_overwrite<float[]>(capacity);
  terminated_ = std::make_unique_for_overwrite<uint8_t[]>(capacity);
}

void ReplayBuffer::add(const float* obs, const float* act, float reward, const float* next_obs, bool terminated) {
  std::memcpy(obs_.get() + head_ * obs_dim_, obs, sizeof(float) * obs_dim_);
  std::memcpy(next_obs_.get() + head_ * obs_dim_, next_obs, sizeof(float) * obs_dim_);
  std::memcpy(act_.get() + head_ * act_dim_, act, sizeof(float) * act_dim_);
  reward_[head_] = reward;
  terminated_[head_] = terminated ? 1 : 0;
  head_ = head_ + 1 == capacity_ ? 0 : head_ + 1;
  if (size_ < capacity_) ++size_;
  ++total_;
}

RewardRange ReplayBuffer::reward_range() const {
  RewardRange r;
  for (size_t k = 0; k < size_; ++k) {
    r.lo = std::min(r.lo, reward_[k]);
    r.hi = std::max(r.hi, reward_[k]);
  }
  return r;
}

template <class T>
void ReplayBuffer::gather(std::span<const uint32_t> idx, T* obs, ptrdiff_t ld_obs, T* act, ptrdiff_t ld_act, T* reward,
                          T* next_obs, T* terminated) const {
  for (size_t k = 0; k < idx.size(); ++k) {
    const size_t s = idx[k];
    const float* o = obs_.get() + s * obs_dim_;
    const float* o2 = next_obs_.get() + s * obs_dim_;
    const float* a = act_.get() + s * act_dim_;
    T* co = obs + k * ld_obs;
    T* co2 = next_obs + k * ld_obs;
    T* ca = act + k * ld_act;
    for (int i = 0; i < obs_dim_; ++i) co[i] = T(o[i]);
    for (int i = 0; i < obs_dim_; ++i) co2[i] = T(o2[i]);
    for (int i = 0; i < act_dim_; ++i) ca[i] = T(a[i]);
    reward[k] = T(reward_[s]);
    terminated[k] = T(terminated_[s]);
  }
}
template void ReplayBuffer::gather<float>(std::span<const uint32_t>, float*, ptrdiff_t, float*, ptrdiff_t, float*,
                                          float*, float*) const;
template void ReplayBuffer::gather<double>(std::span<const uint32_t>, double*, ptrdiff_t, double*, ptrdiff_t, double*,
                                           double*, double*) const;

namespace {
constexpr uint64_t kReplayMagic = 0x31594c5052504d51ull;  // "QMPRPLY1"
using io::put;
// Plain binary values, failing with this reader's name when the stream ends early.
template <class V>
V get(std::istream& is) {
  return io::get<V>(is, "ReplayBuffer::load");
}
}  // namespace

void ReplayBuffer::save(std::ostream& os) const {
  put(os, kReplayMagic);
  put(os, int32_t(obs_dim_));
  put(os, int32_t(act_dim_));
  put(os, uint64_t(capacity_));
  put(os, uint64_t(size_));
  put(os, uint64_t(head_));
  put(os, total_);
  os.write(reinterpret_cast<const char*>(obs_.get()), sizeof(float) * size_ * obs_dim_);
  os.write(reinterpret_cast<const char*>(next_obs_.get()), sizeof(float) * size_ * obs_dim_);
  os.write(reinterpret_cast<const char*>(act_.get()), sizeof(float) * size_ * act_dim_);
  os.write(reinterpret_cast<const char*>(reward_.get()), sizeof(float) * size_);
  os.write(reinterpret_cast<const char*>(terminated_.get()), size_);
}

void ReplayBuffer::load(std::istream& is) {
  if (get<uint64_t>(is) != kReplayMagic) throw std::runtime_error("ReplayBuffer::load: not a replay checkpoint");
  const int od = get<int32_t>(is), ad = get<int32_t>(is);
  const uint64_t cap = get<uint64_t>(is);
  if (od != obs_dim_ || ad != act_dim_ || cap != capacity_)
    throw std::runtime_error("ReplayBuffer::load: checkpoint has obs_dim " + std::to_string(od) + ", act_dim " +
                             std::to_string(ad) + ", capacity " + std::to_string(cap) + "; expected " +
                             std::to_string(obs_dim_) + ", " + std::to_string(act_dim_) + ", " +
                             std::to_string(capacity_));
  size_ = get<uint64_t>(is);
  head_ = get<uint64_t>(is);
  total_ = get<uint64_t>(is);
  if (size_ > capacity_ || head_ >= capacity_) throw std::runtime_error("ReplayBuffer::load: corrupt counters");
  is.read(reinterpret_cast<char*>(obs_.get()), sizeof(float) * size_ * obs_dim_);
  is.read(reinterpret_cast<char*>(next_obs_.get()), sizeof(float) * size_ * obs_dim_);
  is.read(reinterpret_cast<char*>(act_.get()), sizeof(float) * size_ * act_dim_);
  is.read(reinterpret_cast<char*>(reward_.get()), sizeof(float) * size_);
  is.read(reinterpret_cast<char*>(terminated_.get()), size_);
  if (!is) throw std::runtime_error("ReplayBuffer::load: stream ended early");
}

void sample_indices(kernels::RngStream& rng, size_t size, std::span<uint32_t> out) {
  if (size == 0) throw std::invalid_argument("sample_indices: the replay buffer is empty");
  for (uint32_t& i : out) i = rng.below(static_cast<uint32_t>(size));
}

void sample_pooled(kernels::RngStream& rng, std::span<const ReplayBuffer* const> buffers, std::span<uint32_t> out_buffer,
                   std::span<uint32_t> out_slot) {
  uint64_t total = 0;
  for (const ReplayBuffer* b : buffers) total += b->size();
  if (total == 0) throw std::invalid_argument("sample_pooled: every replay buffer is empty");
  if (total > 0xFFFFFFFFull) throw std::invalid_argument("sample_pooled: more than 2^32 transitions in total");
  for (size_t k = 0; k < out_slot.size(); ++k) {
    uint64_t r = rng.below(static_cast<uint32_t>(total));
    uint32_t b = 0;
    while (r >= buffers[b]->size()) r -= buffers[b++]->size();
    out_buffer[k] = b;
    out_slot[k] = static_cast<uint32_t>(r);
  }
}

}  // namespace qmp::rl
