// The machine's FP32 FMA peak, measured (not assumed), so every kernel can report its share.
#pragma once

namespace qmp::kernels {

// "avx512f", "avx2+fma", "sse2", ...: the widest float vector ISA this build was compiled for.
const char* simd_isa_name();
int simd_float_lanes();

// Runs an FMA-throughput loop (independent accumulators, no memory traffic) on `threads`
// OpenMP threads for about `seconds` and returns the achieved GFLOP/s (an FMA counts as 2).
double measure_fma_peak_gflops(int threads, double seconds = 0.2);

// The same measurement for any register-only loop: loop(iters, sink) returns the flops it did.
double measure_loop_peak_gflops(double (*loop)(long iters, float& sink), int threads, double seconds = 0.2);

// Best-of-a-few measurement, cached per thread count for the life of the process.
double fma_peak_gflops(int threads);

}  // namespace qmp::kernels
