// Run-time CPU feature detection for the vectorised kernels (private to lightfield).
#pragma once

#include <cpuid.h>

#include <cstdlib>

namespace vlight::lightfield::detail {

// AVX2 + FMA + F16C, with the OS saving YMM state; false when VLIGHT_PORTABLE_KERNELS is set
// (tests use it to run the portable paths). Read with cpuid: GCC and clang agree on it, unlike
// __builtin_cpu_supports("f16c").
inline bool have_avx2_fma_f16c() {
  static const bool yes = [] {
    if (std::getenv("VLIGHT_PORTABLE_KERNELS")) return false;
    unsigned a, b, c, d;
    if (!__get_cpuid(1, &a, &b, &c, &d)) return false;
    const bool fma = c & (1u << 12), osxsave = c & (1u << 27), avx = c & (1u << 28),
               f16c = c & (1u << 29);
    if (!(fma && osxsave && avx && f16c)) return false;
    unsigned xcr0_lo, xcr0_hi;
    __asm__("xgetbv" : "=a"(xcr0_lo), "=d"(xcr0_hi) : "c"(0));
    if ((xcr0_lo & 6) != 6) return false;  // XMM and YMM state enabled
    if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return false;
    return (b & (1u << 5)) != 0;  // AVX2
  }();
  return yes;
}

}  // namespace vlight::lightfield::detail
