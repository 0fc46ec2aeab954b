// SIMD vector helpers (GCC vector extensions), included once per instruction set inside
// each includer's namespace and `#pragma GCC target` region (gravity/gravity_simd.inc,
// sph/hydro_simd.inc), so that every function here is compiled for that region's target.
//
// Requires: EMDEN_SIMD_MAX = the widest vector in doubles (2, 4 or 8) the region may use.
// vd2 / vd4 / vd8: 2, 4, 8 doubles; vload / vstore / vadd_store, vset (broadcast), vsqrt, vfma,
// mask_bits (lane bits of a comparison), vlanes<V>.

typedef double vd2 __attribute__((vector_size(16)));
#if EMDEN_SIMD_MAX >= 4
typedef double vd4 __attribute__((vector_size(32)));
#endif
#if EMDEN_SIMD_MAX >= 8
typedef double vd8 __attribute__((vector_size(64)));
#endif

#if defined(__SSE2__)
inline vd2 vsqrt(vd2 v) { return (vd2)_mm_sqrt_pd((__m128d)v); }
#else
inline vd2 vsqrt(vd2 v) { return vd2{__builtin_sqrt(v[0]), __builtin_sqrt(v[1])}; }
#endif
#if EMDEN_SIMD_MAX >= 4
inline vd4 vsqrt(vd4 v) { return (vd4)_mm256_sqrt_pd((__m256d)v); }
#endif
#if EMDEN_SIMD_MAX >= 8
// (maskz: GCC 12's _mm512_sqrt_pd trips -Wmaybe-uninitialized on its undefined source)
inline vd8 vsqrt(vd8 v) { return (vd8)_mm512_maskz_sqrt_pd(0xFF, (__m512d)v); }
#endif

// Fused multiply-add a * b + c, rounded once (IEEE 754 fusedMultiplyAdd): the same bits
// from the FMA instructions of the AVX2 and AVX-512 copies and from the correctly rounded
// library fma of the SSE2 copy (slow there, but only CPUs without FMA run that copy).
#if EMDEN_SIMD_MAX >= 4
inline vd2 vfma(vd2 a, vd2 b, vd2 c) { return (vd2)_mm_fmadd_pd((__m128d)a, (__m128d)b, (__m128d)c); }
inline vd4 vfma(vd4 a, vd4 b, vd4 c) { return (vd4)_mm256_fmadd_pd((__m256d)a, (__m256d)b, (__m256d)c); }
#else
inline vd2 vfma(vd2 a, vd2 b, vd2 c) { return vd2{__builtin_fma(a[0], b[0], c[0]), __builtin_fma(a[1], b[1], c[1])}; }
#endif
#if EMDEN_SIMD_MAX >= 8
inline vd8 vfma(vd8 a, vd8 b, vd8 c) { return (vd8)_mm512_fmadd_pd((__m512d)a, (__m512d)b, (__m512d)c); }
#endif

template <class V>
inline V vload(const double* p) {
  V v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
inline void vadd_store(double* p, V v) {
  V a;
  __builtin_memcpy(&a, p, sizeof a);
  a += v;
  __builtin_memcpy(p, &a, sizeof a);
}
// Broadcast (not V{} + a: that costs a scalar add per call, 0 + a being inexact for a = -0).
template <class V>
struct VSet;
template <>
struct VSet<vd2> {
#if defined(__SSE2__)
  static vd2 get(double a) { return (vd2)_mm_set1_pd(a); }
#else
  static vd2 get(double a) { return vd2{a, a}; }
#endif
};
#if EMDEN_SIMD_MAX >= 4
template <>
struct VSet<vd4> {
  static vd4 get(double a) { return (vd4)_mm256_set1_pd(a); }
};
#endif
#if EMDEN_SIMD_MAX >= 8
template <>
struct VSet<vd8> {
  static vd8 get(double a) { return (vd8)_mm512_set1_pd(a); }
};
#endif
template <class V>
inline V vset(double a) {
  return VSet<V>::get(a);
}

template <class V>
inline void vstore(double* p, V v) {
  __builtin_memcpy(p, &v, sizeof v);
}
template <class V>
constexpr int vlanes() {
  return static_cast<int>(sizeof(V) / sizeof(double));
}

// Eight lanes of doubles whatever the region's widest vector, for the batched tree walks
// (one lane per group: gravity_simd.inc walk_batch, tree/octree_simd.inc); lane_bits8 gives
// the lanes of a comparison as bits.
typedef double vd8l __attribute__((vector_size(64)));
typedef long long vm8l __attribute__((vector_size(64)));
// (No element indexing of these vectors outside AVX-512: GCC 12 at -O1 with the sanitizers
// miscomputes the index, found by make sanitize; they go through arrays instead.)
inline unsigned lane_bits8(const vm8l& m) {
#if EMDEN_SIMD_MAX == 8
  return static_cast<unsigned>(_mm512_cmpneq_epi64_mask((__m512i)m, _mm512_setzero_si512()));
#else
  long long a[8];
  __builtin_memcpy(a, &m, sizeof a);
  unsigned b = 0;
  for (int l = 0; l < 8; ++l) b |= (a[l] != 0 ? 1u : 0u) << l;
  return b;
#endif
}
// v = (x, x, ..., x)
inline void splat8(vd8l& v, double x) {
#if EMDEN_SIMD_MAX == 8
  v = (vd8l)_mm512_set1_pd(x);
#else
  double a[8];
  for (int l = 0; l < 8; ++l) a[l] = x;
  __builtin_memcpy(&v, a, sizeof a);
#endif
}

// Lane bits of a comparison mask (all ones / all zeros per lane).
#if EMDEN_SIMD_MAX == 8
template <class M>
inline unsigned mask_bits(M m, vd8*) {
  return _mm512_cmpneq_epi64_mask((__m512i)m, _mm512_setzero_si512());
}
#endif
#if EMDEN_SIMD_MAX >= 4
template <class M>
inline unsigned mask_bits(M m, vd4*) {
  return static_cast<unsigned>(_mm256_movemask_pd((__m256d)m));
}
#endif
template <class M>
inline unsigned mask_bits(M m, vd2*) {
#if defined(__SSE2__)
  return static_cast<unsigned>(_mm_movemask_pd((__m128d)m));
#else
  return (m[0] ? 1u : 0u) | (m[1] ? 2u : 0u);
#endif
}
