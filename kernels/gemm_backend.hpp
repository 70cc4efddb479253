// The network-product seam. Every product of a network (the layers forward and backward, the
// Q-switch's critic scores) goes through kernels::gemm, which runs the process's active backend:
// a name, the precision of the product's inputs, and the kernel. The backend is chosen from what
// cpu_info() reports, never from compile-time macros: rl::train sets it for the length of a run
// from sac.precision / sac.backend (QMP_GEMM_BACKEND overrides both) and restores the previous
// one after; everything else runs on fp32 unless it sets one (ScopedGemmBackend).
//
//   fp32         FP32 everywhere: the packed AVX-512 kernel, or Eigen without AVX-512
//   bf16-avx512  inputs rounded to bf16, fp32 accumulation, vdpbf16ps (AVX512_BF16)
//   bf16-amx     the same arithmetic contract on AMX tiles (tdpbf16ps)
//
// A bf16 backend rounds only the two inputs of a product; C, bias, beta C and the activation
// are fp32, and so is everything outside the products (losses, Adam, Polyak, the tanh-Gaussian
// head). Products whose depth K is below kBf16MinDepth stay FP32: the input layers of a few
// observations, so that observations enter the networks unrounded. Speed does not decide it:
// such a layer's cost is its fused activation (BM_SmallDepth in bench/kernels/gemm_bench.cpp: at
// K = 4, 24 us of 25 at batch 256), and bf16 is as fast there. Products with fewer than 16 rows
// (output layers) stay on FP32's small-rows kernel, faster for them than a padded 32-row tile.
//
// Determinism: each backend gives bit-identical results for any thread count. Different
// backends give different (bf16: less precise) results.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/gemm.hpp"

namespace qmp::kernels {

enum class Precision { kFp32, kBf16 };
const char* precision_name(Precision p);

using GemmFn = void (*)(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a,
                        const float* B, ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc,
                        int threads, GemmEpilogue epilogue);

using GemmPackedFn = void (*)(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const uint16_t* packed_a, const float* B,
                              ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                              GemmEpilogue epilogue);

struct GemmBackend {
  const char* name;
  Precision precision;
  GemmFn gemm;           // sgemm's contract (kernels/gemm.hpp), any M, N, K >= 0
  const char* unit;      // the instruction its peak is measured on
  // Peak of that instruction in a register-only loop, GFLOP/s on `threads` threads.
  double (*peak_gflops)(int threads, double seconds);
  // An A operand packed once for many products (kernels/packed_weights.hpp: the weights, after
  // each optimiser step), for shapes with bf16_suits(M, K); null where the backend has no packed
  // form (fp32). gemm_packed_a gives bit for bit what gemm gives on the unpacked A.
  ptrdiff_t (*packed_a_elements)(ptrdiff_t M, ptrdiff_t K) = nullptr;  // uint16 elements
  void (*pack_a)(ptrdiff_t M, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, uint16_t* dst) = nullptr;
  GemmPackedFn gemm_packed_a = nullptr;
};

constexpr ptrdiff_t kBf16MinDepth = 16;

// Whether a bf16 backend computes a product of this shape in bf16 (else it hands it to FP32).
inline bool bf16_suits(ptrdiff_t M, ptrdiff_t K) { return K >= kBf16MinDepth && M >= 16; }

// Every backend this build has, with whether this CPU + OS can run it and, if not, why.
struct BackendStatus {
  const GemmBackend* backend;
  bool available;
  std::string why_not;
};
std::vector<BackendStatus> gemm_backends();

// The named backend if it exists and this machine can run it; otherwise throws
// std::invalid_argument naming the backend, why it cannot run, and the ones that can.
const GemmBackend& gemm_backend(std::string_view name);

// The precision of a backend in this build, whether or not this machine runs it; throws
// std::invalid_argument for an unknown name.
Precision backend_precision(std::string_view name);

// The fastest available backend of that precision (bf16: AMX, then AVX512-BF16; fp32: fp32).
// Throws std::invalid_argument when the machine has none of that precision.
const GemmBackend& best_gemm_backend(Precision p);

// Resolves a request the way the trainer does: `name` ("auto" or a backend name) overrides the
// precision's best; the environment variable QMP_GEMM_BACKEND, when set, overrides both.
// A backend whose precision differs from `p` is an error naming both.
const GemmBackend& resolve_gemm_backend(Precision p, std::string_view name);

// QMP_GEMM_BACKEND: the name it holds, or null when it is unset, empty or "auto".
const char* env_backend_name();
// The backend QMP_GEMM_BACKEND names; throws std::invalid_argument naming the variable when it
// is unset, unknown or cannot run here.
const GemmBackend& env_gemm_backend();

// The process-wide active backend (fp32 until set).
const GemmBackend& active_gemm_backend();
void set_active_gemm_backend(const GemmBackend& b);

// Sets a backend for a scope and restores the previous one (tests, benchmarks).
class ScopedGemmBackend {
 public:
  explicit ScopedGemmBackend(const GemmBackend& b) : prev_(&active_gemm_backend()) { set_active_gemm_backend(b); }
  ~ScopedGemmBackend() { set_active_gemm_backend(*prev_); }
  ScopedGemmBackend(const ScopedGemmBackend&) = delete;
  ScopedGemmBackend& operator=(const ScopedGemmBackend&) = delete;

 private:
  const GemmBackend* prev_;
};

// A network product on the active backend: sgemm's arguments and contract.
void gemm(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
          ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads = 1,
          GemmEpilogue epilogue = {});

// x rounded to bf16 (nearest even) and back to float, as the bf16 backends round their inputs;
// needs an AVX512_BF16 CPU (the hardware conversion is the definition). For tests.
void round_to_bf16(const float* x, float* y, ptrdiff_t n);

}  // namespace qmp::kernels
