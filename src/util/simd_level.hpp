// Which instruction set the vectorised loops (gravity tree, SPH pair sums, batched tree
// walks) run: 0 SSE2, 1 AVX2 with FMA, 2 AVX-512.  Every level gives bitwise identical
// results (each lane performs the scalar operations in the same order; no implicit fused
// multiply-add, and the explicit ones, vfma, are correctly rounded on every level); the
// default is the best the CPU supports.  Settable for tests and benchmarks.
#pragma once

// AVX2 and AVX-512 copies of the inner loops, chosen at run time (GCC on x86-64).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define EMDEN_MULTI_ISA 1
#include <immintrin.h>
#else
#define EMDEN_MULTI_ISA 0
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#endif

namespace emden {
namespace simd {
int level();
int max_level();
void set_level(int level);  // clamped to [0, max_level()]
}  // namespace simd
}  // namespace emden
