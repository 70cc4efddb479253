// What this CPU and its OS let qmp run, read once from cpuid and XCR0 (never from compile-time
// macros), so one binary picks its fast paths on whichever machine it lands on.
#pragma once

#include <cstddef>
#include <string>

namespace qmp::kernels {

struct CpuInfo {
  std::string model;         // cpuid brand string, e.g. "AMD EPYC"
  bool avx512 = false;       // AVX-512 F, BW, DQ, VL with the zmm state enabled by the OS
  bool avx512_bf16 = false;  // and AVX512_BF16 (vdpbf16ps)
  bool amx_bf16_cpu = false; // AMX-TILE + AMX-BF16 in cpuid with the tile state in XCR0
  // Sizes from cpuid's cache leaves (0 when the CPU does not say).
  size_t l1d_bytes = 0, l2_bytes = 0, l3_bytes = 0;
};

// Read on first use; cheap afterwards.
const CpuInfo& cpu_info();

// AMX needs the kernel's permission for the tile data state (Linux >= 5.16:
// arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)). Asked once per process; true when
// granted. `why_not` (if given) receives the reason when it is not.
bool amx_permitted(std::string* why_not = nullptr);

}  // namespace qmp::kernels
