// Run-time CPU feature detection for the vectorised kernels: lightfield's internal detail,
// shared by its targets (compositor, colour, methods); not for other modules.
// VLIGHT_X86_SIMD is 1 where the AVX2 + F16C kernels are compiled: x86-64, unless the build
// turned them off (-DVLIGHT_SIMD=OFF defines VLIGHT_NO_SIMD). Elsewhere only the portable
// paths exist, and have_avx2_fma_f16c() is false.
#pragma once

#include <cstdlib>

#if (defined(__x86_64__) || defined(__i386__)) && !defined(VLIGHT_NO_SIMD)
#define VLIGHT_X86_SIMD 1
#include <cpuid.h>
#include <immintrin.h>
#else
#define VLIGHT_X86_SIMD 0
#endif

namespace vlight::lightfield::detail {

// AVX2 + FMA + F16C, with the OS saving YMM state; false when VLIGHT_PORTABLE_KERNELS is set
// (tests use it to run the portable paths). Read with cpuid: GCC and clang agree on it, unlike
// __builtin_cpu_supports("f16c").
inline bool have_avx2_fma_f16c() {
#if VLIGHT_X86_SIMD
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
#else
  return false;
#endif
}

// binary16 -> float for the portable paths: a 256 KiB table built once (image.cpp).
const float* half_to_float_table();

}  // namespace vlight::lightfield::detail
