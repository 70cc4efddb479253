// Counter-based random numbers (Philox4x32-10, Salmon et al. 2011).
//
// Every draw is a pure function of (seed, stream, counter): the same triple gives the same
// numbers on any thread, in any order, so results never depend on the thread count or the
// schedule. A stream is a 64-bit id (one per env instance, per task learner, ...); a counter
// addresses a block of four 32-bit words.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>

namespace qmp::kernels {

struct Philox4x32Block {
  uint32_t w[4];
};

// The Philox4x32-10 bijection: key = seed, counter = (counter, stream).
inline Philox4x32Block philox4x32(uint64_t seed, uint64_t stream, uint64_t counter) {
  constexpr uint32_t kMul0 = 0xD2511F53u, kMul1 = 0xCD9E8D57u;
  constexpr uint32_t kWeyl0 = 0x9E3779B9u, kWeyl1 = 0xBB67AE85u;
  uint32_t c0 = static_cast<uint32_t>(counter), c1 = static_cast<uint32_t>(counter >> 32);
  uint32_t c2 = static_cast<uint32_t>(stream), c3 = static_cast<uint32_t>(stream >> 32);
  uint32_t k0 = static_cast<uint32_t>(seed), k1 = static_cast<uint32_t>(seed >> 32);
  for (int round = 0; round < 10; ++round) {
    const uint64_t p0 = uint64_t{kMul0} * c0;
    const uint64_t p1 = uint64_t{kMul1} * c2;
    const uint32_t n0 = static_cast<uint32_t>(p1 >> 32) ^ c1 ^ k0;
    const uint32_t n1 = static_cast<uint32_t>(p1);
    const uint32_t n2 = static_cast<uint32_t>(p0 >> 32) ^ c3 ^ k1;
    const uint32_t n3 = static_cast<uint32_t>(p0);
    c0 = n0; c1 = n1; c2 = n2; c3 = n3;
    k0 += kWeyl0;
    k1 += kWeyl1;
  }
  return {{c0, c1, c2, c3}};
}

// Uniform in [0, 1) with 24 random bits (exactly representable in float).
inline float u32_to_unit(uint32_t u) { return static_cast<float>(u >> 8) * 0x1.0p-24f; }
// Uniform in (0, 1]: safe to take the log of.
inline float u32_to_unit_open0(uint32_t u) { return static_cast<float>((u >> 8) + 1) * 0x1.0p-24f; }

// Two standard normals from two words (Box-Muller).
inline void box_muller(uint32_t a, uint32_t b, float& z0, float& z1) {
  const float r = std::sqrt(-2.0f * std::log(u32_to_unit_open0(a)));
  const float theta = 2.0f * std::numbers::pi_v<float> * u32_to_unit(b);
  z0 = r * std::cos(theta);
  z1 = r * std::sin(theta);
}

// out[i] ~ U[lo, hi) for i < n, drawn from blocks counter, counter + 1, ... (4 values each).
// Returns the next unused block counter.
uint64_t fill_uniform(float* out, size_t n, float lo, float hi, uint64_t seed, uint64_t stream,
                      uint64_t counter);
// out[i] ~ N(0, 1); same block addressing as fill_uniform.
uint64_t fill_normal(float* out, size_t n, uint64_t seed, uint64_t stream, uint64_t counter);

// A cursor over one stream. Copyable state (seed, stream, counter) makes it checkpointable.
// Draws consume whole blocks: a scalar draw uses one block and discards the rest, so the value
// of the k-th draw never depends on what kind of draws came before it in the same block.
class RngStream {
 public:
  RngStream() = default;
  RngStream(uint64_t seed, uint64_t stream, uint64_t counter = 0)
      : seed_(seed), stream_(stream), counter_(counter) {}

  float uniform() { return u32_to_unit(philox4x32(seed_, stream_, counter_++).w[0]); }
  float uniform(float lo, float hi) { return lo + (hi - lo) * uniform(); }
  float normal() {
    const Philox4x32Block b = philox4x32(seed_, stream_, counter_++);
    float z0, z1;
    box_muller(b.w[0], b.w[1], z0, z1);
    return z0;
  }
  // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift; bias below 2^-32 * n).
  uint32_t below(uint32_t n) {
    const uint64_t x = philox4x32(seed_, stream_, counter_++).w[0];
    return static_cast<uint32_t>((x * n) >> 32);
  }
  Philox4x32Block block() { return philox4x32(seed_, stream_, counter_++); }
  void fill_uniform(float* out, size_t n, float lo = 0.0f, float hi = 1.0f) {
    counter_ = kernels::fill_uniform(out, n, lo, hi, seed_, stream_, counter_);
  }
  void fill_normal(float* out, size_t n) {
    counter_ = kernels::fill_normal(out, n, seed_, stream_, counter_);
  }

  uint64_t seed() const { return seed_; }
  uint64_t stream() const { return stream_; }
  uint64_t counter() const { return counter_; }
  void set_counter(uint64_t c) { counter_ = c; }

 private:
  uint64_t seed_ = 0, stream_ = 0, counter_ = 0;
};

// Streams are 64-bit; these helpers keep the id spaces of different users apart.
constexpr uint64_t make_stream(uint32_t domain, uint32_t index) {
  return (uint64_t{domain} << 32) | index;
}

}  // namespace qmp::kernels
