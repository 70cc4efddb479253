#include "kernels/gemm_backend.hpp"

#include <atomic>
#include <cstdlib>
#include <stdexcept>

#include "kernels/cpu.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/packed_weights.hpp"
#include "kernels/peak.hpp"
#include "kernels/profile.hpp"

namespace qmp::kernels {

const char* precision_name(Precision p) { return p == Precision::kBf16 ? "bf16" : "fp32"; }

namespace {

// A bf16 kernel for the shapes it suits, sgemm for the rest (and for M, N or K <= 0).
template <GemmFn kBf16Kernel>
void bf16_or_fp32(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
                  ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads,
                  GemmEpilogue epilogue) {
  if (M <= 0 || N <= 0) return;
  if (!bf16_suits(M, K)) return sgemm(M, N, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
  kBf16Kernel(M, N, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
}

double fp32_peak(int threads, double seconds) { return measure_fma_peak_gflops(threads, seconds); }
double bf16_peak(int threads, double seconds) {
  return measure_loop_peak_gflops(detail::bf16_dot_loop, threads, seconds);
}
double amx_peak(int threads, double seconds) {
  if (!amx_permitted()) return 0.0;
  return measure_loop_peak_gflops(detail::amx_tile_loop, threads, seconds);
}

const GemmBackend kFp32{"fp32", Precision::kFp32, sgemm, "FP32 FMA (vfmadd, widest vectors)", fp32_peak};
const GemmBackend kBf16Avx512{"bf16-avx512",
                              Precision::kBf16,
                              bf16_or_fp32<detail::gemm_bf16_avx512>,
                              "AVX512-BF16 dot product (vdpbf16ps zmm)",
                              bf16_peak,
                              detail::bf16_packed_a_elements,
                              detail::bf16_pack_a,
                              detail::gemm_bf16_avx512_packed};
const GemmBackend kBf16Amx{"bf16-amx",
                           Precision::kBf16,
                           bf16_or_fp32<detail::gemm_bf16_amx>,
                           "AMX tile (tdpbf16ps, 4 16x16 accumulators)",
                           amx_peak,
                           detail::bf16_packed_a_elements,
                           detail::bf16_pack_a,
                           detail::gemm_bf16_amx_packed};

// The AMX backend has not yet run on AMX hardware: no AMX machine was at hand when it was
// written (issue 10). Its driver (packing, blocking, epilogue) is tested on emulated tiles
// (GemmBackends.AmxDriverOnEmulatedTilesWithinTheBf16Bound); the four tile operations are not.
// Until the backend tests pass on an AMX machine, it is offered only when asked for with
// QMP_ENABLE_UNVERIFIED_AMX=1, so that no result silently rests on it.
bool amx_opted_in() {
  const char* v = std::getenv("QMP_ENABLE_UNVERIFIED_AMX");
  return v && std::string_view(v) == "1";
}

BackendStatus status(const GemmBackend& b) {
  const CpuInfo& cpu = cpu_info();
  if (&b == &kFp32) return {&b, true, ""};
  if (&b == &kBf16Avx512) {
    if (cpu.avx512_bf16) return {&b, true, ""};
    return {&b, false, cpu.avx512 ? "the CPU has AVX-512 but no AVX512_BF16" : "the CPU (or OS) has no AVX-512"};
  }
  // Opt-in first: asking the kernel for the tile state enlarges every thread's signal frame.
  if (!cpu.amx_bf16_cpu) return {&b, false, "the CPU (or the OS's XCR0) has no AMX-TILE + AMX-BF16"};
  if (!cpu.avx512_bf16) return {&b, false, "the CPU has AMX but no AVX512_BF16, which the packing uses"};
  if (!amx_opted_in())
    return {&b, false, "not yet verified on AMX hardware; set QMP_ENABLE_UNVERIFIED_AMX=1 to try it"};
  std::string why;
  if (!amx_permitted(&why)) return {&b, false, why};
  return {&b, true, ""};
}

std::atomic<const GemmBackend*> g_active{&kFp32};

}  // namespace

std::vector<BackendStatus> gemm_backends() { return {status(kFp32), status(kBf16Avx512), status(kBf16Amx)}; }

const GemmBackend& gemm_backend(std::string_view name) {
  const std::vector<BackendStatus> all = gemm_backends();
  const BackendStatus* match = nullptr;
  std::string names, usable;
  for (const BackendStatus& s : all) {
    if (name == s.backend->name) match = &s;
    names += std::string(names.empty() ? "" : ", ") + s.backend->name;
    if (s.available) usable += std::string(usable.empty() ? "" : ", ") + s.backend->name;
  }
  if (!match) throw std::invalid_argument("unknown GEMM backend '" + std::string(name) + "': expected auto or one of " + names);
  if (!match->available)
    throw std::invalid_argument("GEMM backend '" + std::string(name) + "' cannot run here: " + match->why_not +
                                " (this machine runs: " + usable + ")");
  return *match->backend;
}

Precision backend_precision(std::string_view name) {
  for (const BackendStatus& s : gemm_backends())
    if (name == s.backend->name) return s.backend->precision;
  return gemm_backend(name).precision;  // throws, naming the backends there are
}

const GemmBackend& best_gemm_backend(Precision p) {
  if (p == Precision::kFp32) return kFp32;
  for (const GemmBackend* b : {&kBf16Amx, &kBf16Avx512})
    if (status(*b).available) return *b;
  throw std::invalid_argument(std::string("precision bf16 needs AVX512_BF16 or AMX, and this CPU (") +
                              cpu_info().model + ") has neither; use fp32");
}

const char* env_backend_name() {
  const char* env = std::getenv("QMP_GEMM_BACKEND");
  return env && *env && std::string_view(env) != "auto" ? env : nullptr;
}

const GemmBackend& env_gemm_backend() {
  const char* env = env_backend_name();
  try {
    return gemm_backend(env ? env : "");
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("QMP_GEMM_BACKEND=") + (env ? env : "") + ": " + e.what());
  }
}

const GemmBackend& resolve_gemm_backend(Precision p, std::string_view name) {
  const char* env = env_backend_name();
  if (env) name = env;
  if (name.empty() || name == "auto") return best_gemm_backend(p);
  const GemmBackend& b = env ? env_gemm_backend() : gemm_backend(name);
  if (b.precision != p)
    throw std::invalid_argument("GEMM backend '" + std::string(b.name) + "'" + (env ? " (QMP_GEMM_BACKEND)" : "") +
                                " computes in " + precision_name(b.precision) + " but the precision asked for is " +
                                precision_name(p));
  return b;
}

const GemmBackend& active_gemm_backend() { return *g_active.load(std::memory_order_acquire); }
void set_active_gemm_backend(const GemmBackend& b) { g_active.store(&b, std::memory_order_release); }

void gemm(ptrdiff_t M, ptrdiff_t N, ptrdiff_t K, const float* A, ptrdiff_t rs_a, ptrdiff_t cs_a, const float* B,
          ptrdiff_t rs_b, ptrdiff_t cs_b, float beta, float* C, ptrdiff_t ldc, int threads, GemmEpilogue epilogue) {
  const profile::Timed timed(profile::Counter::kProduct);
  const GemmBackend& b = active_gemm_backend();
  if (N > 0)
    if (const uint16_t* packed = find_packed_a(A, rs_a, cs_a, M, K))  // only shapes with bf16_suits
      return b.gemm_packed_a(M, N, K, packed, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
  b.gemm(M, N, K, A, rs_a, cs_a, B, rs_b, cs_b, beta, C, ldc, threads, epilogue);
}

void round_to_bf16(const float* x, float* y, ptrdiff_t n) {
  if (!cpu_info().avx512_bf16) throw std::logic_error("round_to_bf16 needs an AVX512_BF16 CPU");
  detail::round_to_bf16_avx512(x, y, n);
}

}  // namespace qmp::kernels
