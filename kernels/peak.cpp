#include "kernels/peak.hpp"

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <mutex>

#include "kernels/cpu.hpp"
#include "kernels/gemm_kernels.hpp"

namespace qmp::kernels {

// AVX-512 is found at run time (its kernels carry their own flags); below it, what the build
// was compiled for.
const char* simd_isa_name() {
  if (cpu_info().avx512) return "avx512f";
#if defined(__AVX2__) && defined(__FMA__)
  return "avx2+fma";
#elif defined(__AVX__)
  return "avx";
#else
  return "sse2";
#endif
}

int simd_float_lanes() {
  if (cpu_info().avx512) return 16;
#if defined(__AVX__)
  return 8;
#else
  return 4;
#endif
}

namespace {

// The loop for CPUs without AVX-512 (with it, detail::fp32_fma_loop runs instead).
// 12 independent chains hide the FMA latency (4 cycles) on 2 ports with room to spare.
constexpr int kChains = 12;

#if defined(__AVX2__) && defined(__FMA__)
using Vec = __m256;
inline Vec vset(float x) { return _mm256_set1_ps(x); }
inline Vec vfma(Vec a, Vec b, Vec c) { return _mm256_fmadd_ps(a, b, c); }
inline float vsum(Vec a) {
  alignas(32) float t[8];
  _mm256_store_ps(t, a);
  float s = 0;
  for (float x : t) s += x;
  return s;
}
#else
using Vec = __m128;
inline Vec vset(float x) { return _mm_set1_ps(x); }
inline Vec vfma(Vec a, Vec b, Vec c) { return _mm_add_ps(_mm_mul_ps(a, b), c); }
inline float vsum(Vec a) {
  alignas(16) float t[4];
  _mm_store_ps(t, a);
  return t[0] + t[1] + t[2] + t[3];
}
#endif

// Returns flops done; `sink` defeats dead-code elimination.
double fma_loop(long iters, float& sink) {
  Vec acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = vset(1.0f + 1e-3f * c);
  const Vec mul = vset(0.999999f), add = vset(1e-7f);
  for (long it = 0; it < iters; ++it) {
#pragma GCC unroll 12
    for (int c = 0; c < kChains; ++c) acc[c] = vfma(acc[c], mul, add);
  }
  float s = 0;
  for (int c = 0; c < kChains; ++c) s += vsum(acc[c]);
  sink = s;
  return 2.0 * simd_float_lanes() * kChains * static_cast<double>(iters);
}

}  // namespace

double measure_fma_peak_gflops(int threads, double seconds) {
  // The AVX-512 loop lives in a file built with AVX-512 flags, so a portable build measures it too.
  return measure_loop_peak_gflops(cpu_info().avx512 ? detail::fp32_fma_loop : fma_loop, threads, seconds);
}

double measure_loop_peak_gflops(double (*loop)(long, float&), int threads, double seconds) {
  threads = std::max(1, threads);
  // Calibrate the iteration count on one thread, then run all threads together.
  long iters = 1 << 16;
  float sink = 0;
  for (;;) {
    auto t0 = std::chrono::steady_clock::now();
    loop(iters, sink);
    double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (dt > seconds * 0.25 || iters > (1L << 40)) {
      iters = static_cast<long>(iters * (seconds / std::max(dt, 1e-9)));
      break;
    }
    iters *= 4;
  }
  double flops = 0;
  auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads) reduction(+ : flops)
  {
    float local = 0;
    flops += loop(iters, local);
    if (local == 12345.678f) sink += local;  // keep the result alive
  }
  double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (sink == 12345.678f) flops += 1;
  return flops / dt * 1e-9;
}

double fma_peak_gflops(int threads) {
  static std::mutex mu;
  static std::map<int, double> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find(threads);
  if (it != cache.end()) return it->second;
  double best = 0;
  for (int rep = 0; rep < 3; ++rep) best = std::max(best, measure_fma_peak_gflops(threads, 0.1));
  cache[threads] = best;
  return best;
}

}  // namespace qmp::kernels
