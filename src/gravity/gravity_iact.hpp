// The kernel-softened gravity of one pair of particles at separation r > 0 (Price &
// Monaghan 2007, MNRAS 374, 1347, eqs. 13-30; the kernel's pieces in sph/kernel.hpp):
//   a_i += m_j f (x_j - x_i),  phi_i -= m_j ph  (G not included),
//   f = F(q)/(h^2 r) and ph = Phi(q)/h with q = r/h on each softening length, Newtonian
//   (1/r^3, 1/r) for r >= support h; f and ph averaged over h_i and h_j (the pair's force is
//   symmetric in (h_i, h_j) and in the sign of the separation, so f_ij == f_ji bitwise).
//
// A template on the value type V: double (gravity.cpp: direct summation, one pair) or a GCC
// vector of doubles (gravity_simd.inc: queued softened pairs, one per lane), one definition,
// so that a lane performs the IEEE operations of the double version in the same order.
// The vector copy evaluates every segment any lane needs and selects per lane; the double
// copy only the pair's own branch.
//
// No include guard: the file is included inside each instruction set's namespace and
// `#pragma GCC target` region (gravity_simd.inc, after util/simd_vec.inc: EMDEN_SIMD_MAX
// defined, the vector overloads below use its vsqrt and mask_bits), so that each copy is
// compiled for its target, and once outside them for V = double (gravity.cpp).  Requires
// gravity_detail::SoftKernel (gravity/gravity.hpp).

namespace gravity_iact {

#define EMDEN_GIACT inline __attribute__((always_inline))

// A comparison's type and a per-lane segment index (one pair: bool and int).
template <class V>
struct Lanes {
  using Mask = decltype(V{} < V{});
  using Index = Mask;
  static constexpr bool kOne = false;
};
template <>
struct Lanes<double> {
  using Mask = bool;
  using Index = int;
  static constexpr bool kOne = true;
};

EMDEN_GIACT bool and_not(bool a, bool b) { return a && !b; }
EMDEN_GIACT bool any_lane(bool m, double*) { return m; }
EMDEN_GIACT double sqrt_v(double x) { return __builtin_sqrt(x); }  // (std::sqrt: no headers here)
#ifdef EMDEN_SIMD_MAX
template <class M>
EMDEN_GIACT M and_not(M a, M b) {
  return a & ~b;
}
template <class M, class V>
EMDEN_GIACT bool any_lane(M m, V* tag) {
  return mask_bits(m, tag) != 0;
}
template <class V>
EMDEN_GIACT V sqrt_v(V x) {
  return vsqrt(x);
}
#endif

// Kernel::force_pot(r / h) scaled to the pair's separation: fo = F(q) / (h^2 r),
// po = Phi(q) / h, Newtonian for r >= support h (also where rounding puts q = r (1/h) at
// the support although r < support h).  hinv = 1/h.
template <class V>
EMDEN_GIACT void soft_one(const gravity_detail::SoftKernel& K, V r, V rinv, V h, V hinv, V& fo, V& po) {
  using M = typename Lanes<V>::Mask;
  using Index = typename Lanes<V>::Index;
  V* const tag = nullptr;
  const V zero = V{};
  const M far = r >= K.support * h;
  if constexpr (Lanes<V>::kOne) {
    if (far) {
      fo = rinv * rinv * rinv;
      po = rinv;
      return;
    }
  }
  const V q = r * hinv;
  const M qfar = q >= K.support;
  Index sel = Index{};
  for (int k = 1; k < K.nseg; ++k) sel = q >= K.hi[k - 1] ? Index{} + k : sel;
  V f = zero, ph = zero;
  for (int k = 0; k < K.nseg; ++k) {
    const M in = sel == k;
    if (!any_lane(and_not(and_not(in, far), qfar), tag)) continue;  // no lane needs this segment
    V fk = zero, pk = zero;
    for (int d = K.fdeg[k]; d >= 0; --d) fk = fk * q + K.fc[k][d];
    for (int d = K.pdeg[k]; d >= 0; --d) pk = pk * q + K.pc[k][d];
    if (K.mass_const[k] != 0.0) {  // M(q) = mass_const + ...: F = mass_const/q^2 + ..., Phi = mass_const/q + ...
      const V qi = 1.0 / q;
      fk = K.mass_const[k] * qi * qi + fk;
      pk = K.mass_const[k] * qi + pk;
    }
    f = in ? fk : f;
    ph = in ? pk : ph;
  }
  if (any_lane(and_not(qfar, far), tag)) {  // rounding put q at the support although r < support h
    f = qfar ? 1.0 / (q * q) : f;
    ph = qfar ? 1.0 / q : ph;
  }
  f = f * (hinv * hinv * rinv);
  ph = ph * hinv;
  fo = far ? rinv * rinv * rinv : f;
  po = far ? rinv : ph;
}

// The pair's force factor f and potential ph at r^2 = r2 > 0 with softening lengths hi, hj
// (hinvi = 1/hi, hinvj = 1/hj): each length's, or their mean where they differ.
template <class V>
EMDEN_GIACT void soft_pair(const gravity_detail::SoftKernel& K, V r2, V hi, V hinvi, V hj, V hinvj, V& f, V& ph) {
  const V r = sqrt_v(r2);
  const V rinv = 1.0 / r;
  V fi, pi;
  soft_one(K, r, rinv, hi, hinvi, fi, pi);
  if constexpr (Lanes<V>::kOne) {
    if (hj == hi) {
      f = fi;
      ph = pi;
      return;
    }
  }
  V fj, pj;
  soft_one(K, r, rinv, hj, hinvj, fj, pj);
  const auto same = hj == hi;
  f = same ? fi : 0.5 * (fi + fj);
  ph = same ? pi : 0.5 * (pi + pj);
}

#undef EMDEN_GIACT

}  // namespace gravity_iact
