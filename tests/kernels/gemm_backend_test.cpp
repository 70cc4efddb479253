// Every GEMM backend against the plain reference (sgemm_ref), thread-count bit identity per
// backend, and the selection rules. A backend this CPU cannot run is skipped with its reason
// printed, so the log says which paths were tested.
#include "kernels/gemm_backend.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "kernels/cpu.hpp"
#include "kernels/gemm_kernels.hpp"
#include "kernels/linear.hpp"
#include "kernels/rng.hpp"

namespace qmp::kernels {
namespace {

const GemmBackend* usable(const std::string& name, std::string* why) {
  for (const BackendStatus& s : gemm_backends())
    if (name == s.backend->name) {
      if (!s.available) *why = s.why_not;
      return s.available ? s.backend : nullptr;
    }
  *why = "not in this build";
  return nullptr;
}

#define REQUIRE_BACKEND(var, name)                                                         \
  std::string why_##var;                                                                   \
  const GemmBackend* var = usable(name, &why_##var);                                       \
  if (!var) GTEST_SKIP() << "backend " << (name) << " skipped on " << cpu_info().model << ": " << why_##var

// Scalar round-to-nearest-even to bf16, as the hardware's vcvtneps2bf16 (finite inputs).
float bf16_rne(float x) {
  uint32_t u;
  std::memcpy(&u, &x, 4);
  u += 0x7FFFu + ((u >> 16) & 1u);
  u &= 0xFFFF0000u;
  float y;
  std::memcpy(&y, &u, 4);
  return y;
}

TEST(GemmBackends, ListsWhatRanAndWhatWasSkipped) {
  const CpuInfo& cpu = cpu_info();
  std::printf("CPU: %s; avx512 %d, avx512_bf16 %d, amx (cpu + os) %d; L1d %zu KiB, L2 %zu KiB\n", cpu.model.c_str(),
              cpu.avx512, cpu.avx512_bf16, cpu.amx_bf16_cpu, cpu.l1d_bytes >> 10, cpu.l2_bytes >> 10);
  int available = 0;
  for (const BackendStatus& s : gemm_backends()) {
    std::printf("  backend %-12s %s%s\n", s.backend->name, s.available ? "tested" : "SKIPPED: ", s.why_not.c_str());
    available += s.available;
  }
  EXPECT_GE(available, 1);
  EXPECT_STREQ(best_gemm_backend(Precision::kFp32).name, "fp32");
}

struct Case {
  int M, N, K;
  int a_layout, b_layout;  // 0 column-major, 1 transposed (row-major), 2 general strides
  float beta;
  Activation f;
  bool bias;
};

class BackendVsRef : public ::testing::TestWithParam<std::tuple<const char*, Case>> {};

// Element (i, k) of an operand stored in one of three layouts inside `buf`.
struct Operand {
  std::vector<float> buf;
  ptrdiff_t rs, cs;
  float at(ptrdiff_t r, ptrdiff_t c) const { return buf[r * rs + c * cs]; }
};
Operand make_operand(int rows, int cols, int layout, uint64_t stream) {
  Operand o;
  if (layout == 0) {
    o.rs = 1, o.cs = rows + 3;
    o.buf.resize(size_t(o.cs) * cols + 1);
  } else if (layout == 1) {
    o.rs = cols + 5, o.cs = 1;
    o.buf.resize(size_t(o.rs) * rows + 1);
  } else {
    o.rs = 2, o.cs = 2 * rows + 1;  // neither stride is 1
    o.buf.resize(size_t(o.cs) * cols + 1);
  }
  fill_uniform(o.buf.data(), o.buf.size(), -1, 1, 7, stream, 0);
  return o;
}

// Runs `gemm` on case c and checks every element against the double-precision reference:
// within 2^-8 sum_k |a_ik b_kj| (plus fp32 rounding) when the product is bf16, and, tighter, equal
// up to fp32 rounding to the exact product of the RNE-rounded inputs.
void expect_within_bound(const std::string& name, GemmFn gemm_fn, bool bf16_backend, const Case& c) {
  const Operand A = make_operand(c.M, c.K, c.a_layout, 1), B = make_operand(c.K, c.N, c.b_layout, 2);
  const ptrdiff_t ldc = c.M + 7;
  std::vector<float> C(size_t(ldc) * std::max(c.N, 1)), bias(c.M);
  fill_uniform(C.data(), C.size(), -1, 1, 7, 3, 0);
  fill_uniform(bias.data(), bias.size(), -1, 1, 7, 4, 0);
  const std::vector<float> C0 = C;
  const GemmEpilogue epi{c.bias ? bias.data() : nullptr, c.f};
  gemm_fn(c.M, c.N, c.K, A.buf.data(), A.rs, A.cs, B.buf.data(), B.rs, B.cs, c.beta, C.data(), ldc, 2, epi);

  // Does this shape go through bf16? (Small K or M stay FP32; see kBf16MinDepth.)
  const bool bf16 = bf16_backend && bf16_suits(c.M, c.K);
  for (int j = 0; j < c.N; ++j)
    for (ptrdiff_t i = 0; i < ldc; ++i) {
      const float got = C[i + j * ldc];
      if (i >= c.M) {
        ASSERT_EQ(got, C0[i + j * ldc]) << name << " wrote padding row " << i;
        continue;
      }
      // Pre-activation reference in double, the magnitude sum, and the bf16-rounded twin.
      double s = c.bias ? bias[i] : 0.0, s_rounded = s, mag = 0;
      for (int k = 0; k < c.K; ++k) {
        const double a = A.at(i, k), b = B.at(k, j);
        s += a * b;
        s_rounded += double(bf16_rne(float(a))) * double(bf16_rne(float(b)));
        mag += std::abs(a * b);
      }
      if (c.beta != 0.0f) {
        s += double(c.beta) * C0[i + j * ldc];
        s_rounded += double(c.beta) * C0[i + j * ldc];
        mag += std::abs(double(c.beta) * C0[i + j * ldc]);
      }
      mag += c.bias ? std::abs(bias[i]) : 0.0;
      const auto f = [&](double x) {
        return c.f == Activation::kTanh ? std::tanh(x) : c.f == Activation::kRelu ? std::max(x, 0.0) : x;
      };
      // tanh and relu are 1-Lipschitz, so pre-activation bounds carry over; + qmp's vector tanh's
      // own error (3.4e-7 at most, kernels/simd_math.hpp).
      const double fp32_round = (c.K + 4) * std::ldexp(mag, -24) + (c.f == Activation::kTanh ? 3.5e-7 : 0.0);
      const double bound = (bf16 ? std::ldexp(mag, -8) : 0.0) + fp32_round;
      ASSERT_LE(std::abs(double(got) - f(s)), bound) << name << " at (" << i << ", " << j << ")";
      if (bf16) {  // tighter: the exact product of the RNE-rounded inputs, up to fp32 sums
        ASSERT_LE(std::abs(double(got) - f(s_rounded)), fp32_round) << name << " not RNE inputs at " << i << ", " << j;
      }
    }
}

TEST_P(BackendVsRef, WithinTheBf16Bound) {
  const auto& [name, c] = GetParam();
  REQUIRE_BACKEND(backend, name);
  expect_within_bound(name, backend->gemm, backend->precision == Precision::kBf16, c);
}

const Case kCases[] = {
    {256, 256, 256, 0, 0, 0.0f, Activation::kIdentity, false},  // the forward
    {256, 256, 256, 1, 0, 0.0f, Activation::kIdentity, false},  // dX = W^T dY
    {256, 256, 256, 0, 1, 1.0f, Activation::kIdentity, false},  // dW += dY X^T
    {256, 32, 256, 0, 0, 0.0f, Activation::kRelu, true},        // Reacher batch, fused
    {255, 37, 33, 0, 0, 0.5f, Activation::kTanh, true},          // ragged, odd K
    {33, 13, 17, 1, 1, 1.0f, Activation::kIdentity, false},      // odd K, both transposed
    {47, 29, 31, 2, 2, 0.0f, Activation::kTanh, true},           // general strides
    {40, 25, 19, 2, 1, 0.0f, Activation::kIdentity, true},
    {64, 30, 1031, 0, 1, 0.0f, Activation::kTanh, true},        // K across three depth blocks, odd
    {300, 50, 600, 1, 0, 1.0f, Activation::kRelu, true},        // M across two row blocks
    {64, 24, 0, 0, 0, 0.5f, Activation::kTanh, true},           // K = 0: epilogue only
    {64, 24, 5, 0, 0, 0.0f, Activation::kIdentity, true},       // K < kBf16MinDepth: FP32
    {12, 256, 256, 0, 0, 0.0f, Activation::kRelu, true},        // M < 16: FP32
    {1, 1, 1, 0, 0, 1.0f, Activation::kIdentity, false},
};

// Test names: <backend>_<M>x<N>x<K>_<layouts>_<case index>, e.g. bf16_avx512_255x37x33_00_4.
std::string test_name(const char* backend, int index) {
  std::string n = backend;
  for (char& ch : n)
    if (ch == '-') ch = '_';
  return n + "_" + std::to_string(index);
}

INSTANTIATE_TEST_SUITE_P(All, BackendVsRef,
                         ::testing::Combine(::testing::Values("fp32", "bf16-avx512", "bf16-amx"),
                                            ::testing::ValuesIn(kCases)),
                         [](const auto& info) {
                           const Case& c = std::get<1>(info.param);
                           return test_name(std::get<0>(info.param), int(info.index % std::size(kCases))) + "_" +
                                  std::to_string(c.M) + "x" + std::to_string(c.N) + "x" + std::to_string(c.K) + "_" +
                                  std::to_string(c.a_layout) + std::to_string(c.b_layout);
                         });

// The AMX driver (packing, blocking, epilogue) on scalar-emulated tiles: runs wherever
// AVX512_BF16 does, so the layout of bf16-amx is tested even on CPUs without AMX. (Small-K and
// small-M shapes go to FP32 before any backend kernel; the driver gets every shape here.)
TEST(GemmBackends, AmxDriverOnEmulatedTilesWithinTheBf16Bound) {
  if (!cpu_info().avx512_bf16) GTEST_SKIP() << "the emulation packs with AVX512_BF16, absent on " << cpu_info().model;
  for (const Case& c : kCases) {
    if (!bf16_suits(c.M, c.K)) continue;  // the backend never sends these to the driver
    expect_within_bound("amx-emulated", detail::gemm_bf16_amx_emulated, true, c);
    if (HasFatalFailure()) return;
  }
  // Row-major B with columns across two 16-column transposes, and K over one depth block.
  expect_within_bound("amx-emulated", detail::gemm_bf16_amx_emulated, true,
                      Case{70, 45, 700, 1, 1, 1.0f, Activation::kRelu, true});
}

class BackendThreads : public ::testing::TestWithParam<const char*> {};

TEST_P(BackendThreads, BitIdenticalForOneAndTwoThreads) {
  REQUIRE_BACKEND(backend, GetParam());
  for (int layout = 0; layout < 3; ++layout) {
    const int M = 200, N = 260, K = 300;
    const Operand A = make_operand(M, K, layout, 11), B = make_operand(K, N, (layout + 1) % 3, 12);
    std::vector<float> bias(M);
    fill_uniform(bias.data(), bias.size(), -1, 1, 7, 13, 0);
    std::vector<float> c1(size_t(M) * N, 0.25f), c2 = c1;
    const GemmEpilogue epi{bias.data(), Activation::kTanh};
    backend->gemm(M, N, K, A.buf.data(), A.rs, A.cs, B.buf.data(), B.rs, B.cs, 1.0f, c1.data(), M, 1, epi);
    backend->gemm(M, N, K, A.buf.data(), A.rs, A.cs, B.buf.data(), B.rs, B.cs, 1.0f, c2.data(), M, 2, epi);
    ASSERT_EQ(0, std::memcmp(c1.data(), c2.data(), c1.size() * sizeof(float))) << "layout " << layout;
  }
}

INSTANTIATE_TEST_SUITE_P(All, BackendThreads, ::testing::Values("fp32", "bf16-avx512", "bf16-amx"),
                         [](const auto& info) { return test_name(info.param, 0).substr(0, test_name(info.param, 0).size() - 2); });

// The fused epilogue equals the unfused sequence bit for bit on every backend: C = bias 1^T,
// C += A B, activation_forward.
TEST_P(BackendThreads, FusedEpilogueEqualsUnfused) {
  REQUIRE_BACKEND(backend, GetParam());
  const int M = 100, N = 40, K = 64;
  const Operand A = make_operand(M, K, 0, 21), B = make_operand(K, N, 0, 22);
  std::vector<float> bias(M), fused(size_t(M) * N), unfused(size_t(M) * N);
  fill_uniform(bias.data(), bias.size(), -1, 1, 7, 23, 0);
  for (Activation f : {Activation::kTanh, Activation::kRelu}) {
    backend->gemm(M, N, K, A.buf.data(), A.rs, A.cs, B.buf.data(), B.rs, B.cs, 0.0f, fused.data(), M, 1,
                  GemmEpilogue{bias.data(), f});
    for (int j = 0; j < N; ++j) std::memcpy(unfused.data() + size_t(j) * M, bias.data(), M * sizeof(float));
    backend->gemm(M, N, K, A.buf.data(), A.rs, A.cs, B.buf.data(), B.rs, B.cs, 1.0f, unfused.data(), M, 1, {});
    activation_forward(unfused.data(), M, M, N, f);
    ASSERT_EQ(0, std::memcmp(fused.data(), unfused.data(), fused.size() * sizeof(float)));
  }
}

TEST(GemmBackends, HardwareRoundingIsNearestEven) {
  if (!cpu_info().avx512_bf16) GTEST_SKIP() << "no AVX512_BF16 on " << cpu_info().model;
  std::vector<float> x(4096), y(x.size());
  fill_uniform(x.data(), x.size(), -1000, 1000, 7, 31, 0);
  // Ties (the rounding bit set, nothing below it) both ways, and exact bf16 values.
  const uint32_t ties[] = {0x3F808000u, 0x3F818000u, 0xBF808000u, 0x3F800000u, 0x7F7F0000u};
  for (size_t i = 0; i < std::size(ties); ++i) std::memcpy(&x[i], &ties[i], 4);
  round_to_bf16(x.data(), y.data(), ptrdiff_t(x.size()) - 3);  // a ragged tail too
  for (size_t i = 0; i + 3 < x.size(); ++i) ASSERT_EQ(y[i], bf16_rne(x[i])) << "x = " << x[i];
  EXPECT_EQ(y[0], 1.0f);          // 1 + 2^-8 ties to even: 1
  EXPECT_EQ(y[1], 1.015625f);     // 1 + 3 * 2^-8 ties to even: 1 + 2^-6
}

TEST(GemmBackends, SelectionErrorsNameWhatWasAskedAndWhatExists) {
  try {
    gemm_backend("bf17");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown GEMM backend 'bf17'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bf16-avx512"), std::string::npos) << e.what();
  }
  try {
    resolve_gemm_backend(Precision::kBf16, "fp32");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("computes in fp32 but the precision asked for is bf16"), std::string::npos)
        << e.what();
  }
  EXPECT_STREQ(resolve_gemm_backend(Precision::kFp32, "auto").name, "fp32");
  ::setenv("QMP_GEMM_BACKEND", "fp32", 1);
  EXPECT_STREQ(resolve_gemm_backend(Precision::kFp32, "auto").name, "fp32");
  EXPECT_THROW(resolve_gemm_backend(Precision::kBf16, "auto"), std::invalid_argument);  // env wins, mismatched
  ::unsetenv("QMP_GEMM_BACKEND");
  if (cpu_info().avx512_bf16) EXPECT_EQ(best_gemm_backend(Precision::kBf16).precision, Precision::kBf16);
  else EXPECT_THROW(best_gemm_backend(Precision::kBf16), std::invalid_argument);
}

TEST(GemmBackends, ScopedBackendRoutesNetworkProducts) {
  std::string why;
  const GemmBackend* bf = usable("bf16-avx512", &why);
  if (!bf) GTEST_SKIP() << why;
  // A product whose fp32 and bf16 results differ: through gemm() it follows the active backend.
  const int M = 32, N = 16, K = 64;
  const Operand A = make_operand(M, K, 0, 41), B = make_operand(K, N, 0, 42);
  std::vector<float> c32(M * N), c16(M * N), cgemm(M * N);
  sgemm(M, N, K, A.buf.data(), 1, A.cs, B.buf.data(), 1, B.cs, 0.0f, c32.data(), M);
  bf->gemm(M, N, K, A.buf.data(), 1, A.cs, B.buf.data(), 1, B.cs, 0.0f, c16.data(), M, 1, {});
  ASSERT_NE(0, std::memcmp(c32.data(), c16.data(), c32.size() * sizeof(float)));
  {
    ScopedGemmBackend scope(*bf);
    gemm(M, N, K, A.buf.data(), 1, A.cs, B.buf.data(), 1, B.cs, 0.0f, cgemm.data(), M);
    EXPECT_EQ(0, std::memcmp(cgemm.data(), c16.data(), c16.size() * sizeof(float)));
  }
  gemm(M, N, K, A.buf.data(), 1, A.cs, B.buf.data(), 1, B.cs, 0.0f, cgemm.data(), M);
  EXPECT_EQ(0, std::memcmp(cgemm.data(), c32.data(), c32.size() * sizeof(float)));
  EXPECT_STREQ(active_gemm_backend().name, "fp32");
}

}  // namespace
}  // namespace qmp::kernels
