#include "util/simd_level.hpp"

#include <algorithm>
#include <atomic>

namespace emden {
namespace simd {
namespace {
int detect() {
#if EMDEN_MULTI_ISA
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return 2;
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return 1;  // (the octupole loop fuses)
#endif
  return 0;
}
std::atomic<int> g_level{-1};  // -1: not chosen yet (then: the best available)
}  // namespace

int max_level() {
  static const int level = detect();
  return level;
}
int level() {
  const int l = g_level.load(std::memory_order_relaxed);
  return l >= 0 ? l : max_level();
}
void set_level(int l) { g_level = std::max(0, std::min(l, max_level())); }
}  // namespace simd
}  // namespace emden
