#include "kernels/cpu.hpp"

#include <cpuid.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <mutex>

namespace qmp::kernels {

namespace {

struct Regs {
  unsigned a = 0, b = 0, c = 0, d = 0;
};

Regs cpuid(unsigned leaf, unsigned sub = 0) {
  Regs r;
  if (!__get_cpuid_count(leaf, sub, &r.a, &r.b, &r.c, &r.d)) r = {};
  return r;
}

// XCR0: which register states the OS saves on a context switch. Read with inline asm so this
// file needs no -mxsave.
uint64_t xcr0() {
  uint32_t lo = 0, hi = 0;
  __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  return (uint64_t(hi) << 32) | lo;
}

bool bit(unsigned reg, int b) { return (reg >> b) & 1u; }

std::string brand() {
  const unsigned max_ext = cpuid(0x80000000u).a;
  if (max_ext < 0x80000004u) return "unknown x86-64";
  char s[49] = {};
  for (unsigned i = 0; i < 3; ++i) {
    const Regs r = cpuid(0x80000002u + i);
    std::memcpy(s + 16 * i, &r, 16);
  }
  std::string out(s);
  const auto b = out.find_first_not_of(' ');
  const auto e = out.find_last_not_of(' ');
  return b == std::string::npos ? "unknown x86-64" : out.substr(b, e - b + 1);
}

// Deterministic cache parameters: leaf 4 (Intel) or 0x8000001D (AMD), same register layout.
void read_caches(CpuInfo& info) {
  const bool amd = cpuid(0x80000000u).a >= 0x8000001Du && bit(cpuid(0x80000001u).c, 22);
  const unsigned leaf = amd ? 0x8000001Du : 4u;
  if (!amd && cpuid(0).a < 4) return;
  for (unsigned sub = 0; sub < 16; ++sub) {
    const Regs r = cpuid(leaf, sub);
    const unsigned type = r.a & 0x1f;  // 1 data, 2 instruction, 3 unified
    if (type == 0) break;
    const unsigned level = (r.a >> 5) & 0x7;
    const size_t ways = ((r.b >> 22) & 0x3ff) + 1, parts = ((r.b >> 12) & 0x3ff) + 1;
    const size_t line = (r.b & 0xfff) + 1, sets = size_t(r.c) + 1;
    const size_t bytes = ways * parts * line * sets;
    if (level == 1 && type == 1) info.l1d_bytes = bytes;
    if (level == 2 && type != 2) info.l2_bytes = bytes;
    if (level == 3 && type != 2) info.l3_bytes = bytes;
  }
}

CpuInfo detect() {
  CpuInfo info;
  info.model = brand();
  const Regs l1 = cpuid(1);
  const bool osxsave = bit(l1.c, 27);
  const uint64_t xcr = osxsave ? xcr0() : 0;
  const Regs l7 = cpuid(7, 0), l7s1 = cpuid(7, 1);
  // opmask, upper zmm0-15 and zmm16-31 state (XCR0 bits 5-7) plus SSE/AVX (1-2).
  const bool os_zmm = (xcr & 0xE6) == 0xE6;
  info.avx512 = os_zmm && bit(l7.b, 16) && bit(l7.b, 17) && bit(l7.b, 30) && bit(l7.b, 31);  // F DQ BW VL
  info.avx512_bf16 = info.avx512 && bit(l7s1.a, 5);
  const bool os_tiles = (xcr & (uint64_t(3) << 17)) == (uint64_t(3) << 17);  // XTILECFG, XTILEDATA
  info.amx_bf16_cpu = info.avx512 && os_tiles && bit(l7.d, 24) && bit(l7.d, 22);  // AMX-TILE, AMX-BF16
  read_caches(info);
  if (info.l1d_bytes == 0 && cpuid(0x80000000u).a >= 0x80000006u) {
    // AMD's legacy leaves (virtual CPUs often hide the topology leaf): sizes in KiB.
    info.l1d_bytes = size_t(cpuid(0x80000005u).c >> 24) << 10;
    info.l2_bytes = size_t(cpuid(0x80000006u).c >> 16) << 10;
    info.l3_bytes = size_t(cpuid(0x80000006u).d >> 18) * (512u << 10);
  }
  return info;
}

}  // namespace

const CpuInfo& cpu_info() {
  static const CpuInfo info = detect();
  return info;
}

bool amx_permitted(std::string* why_not) {
  static std::once_flag once;
  static bool granted = false;
  static std::string reason;
  std::call_once(once, [] {
    if (!cpu_info().amx_bf16_cpu) {
      reason = "the CPU (or the OS's XCR0) has no AMX-TILE + AMX-BF16";
      return;
    }
    constexpr long kArchReqXcompPerm = 0x1023, kXfeatureXtiledata = 18;
    if (syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) != 0) {
      reason = "the kernel refused arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA) (Linux < 5.16?)";
      return;
    }
    granted = true;
  });
  if (!granted && why_not) *why_not = reason;
  return granted;
}

}  // namespace qmp::kernels
