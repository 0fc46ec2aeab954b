// SPH pair loops, included by hydro.cpp once per instruction set, each time inside its own
// namespace and (for AVX2 / AVX-512) a `#pragma GCC target` region, as gravity_simd.inc.
//
// Requires from the includer: hydro_detail::KernelPolys, CandidateBlock, Image, NearList,
// DensitySums, PairList, NearSelectFn, BoxSelectFn,
// ForceTarget, DensitySumsFn, ForceTermsFn, Vec3, the
// kernel shapes ShapeAt<0..kShapes-1>::type, and EMDEN_SIMD_MAX (2, 4 or 8).
//
// The kernel's piecewise polynomials are evaluated for several pairs at once: every segment
// on every lane, each lane keeping its own segment's value, so there is no branch on q.  A
// lane performs exactly the IEEE operations of a scalar Horner evaluation of its segment
// (no reassociation; no FMA: the includer compiles every copy with -ffp-contract=off), and
// the per-pair terms are summed afterwards one by one in list order, so the results are
// bitwise identical for every vector width and instruction set.

#include "util/simd_vec.inc"

#if EMDEN_SIMD_MAX >= 8
using VW = vd8;  // the widest vector: neighbour lists are padded to 8
#elif EMDEN_SIMD_MAX >= 4
using VW = vd4;
#else
using VW = vd2;
#endif

template <class V>
using VMask = decltype(V{} < V{});

// Polynomial c[0] + c[1] q + ... + c[D] q^D by Horner's scheme, as Poly::operator() (whose
// first step 0 q + c_D = c_D; coefficients above a segment's degree are zero).
template <int D, class V>
inline V horner(const double* c, V q) {
  V r = vset<V>(c[D]);
  for (int d = D - 1; d >= 0; --d) r = r * q + vset<V>(c[d]);
  return r;
}

// Segment of each lane (0 .. nseg-1).
template <class V, class S>
inline VMask<V> segment_of(const hydro_detail::KernelPolys& K, V q) {
  using VI = VMask<V>;
  constexpr int nseg = S::kSeg;
  VI sel = VI{};
  for (int s = 1; s < nseg; ++s) sel = q >= vset<V>(K.hi[s - 1]) ? VI{} + s : sel;
  return sel;
}

// |x| (clears the sign bit, as std::abs).
template <class V>
inline V vabs(V x) {
  using VI = VMask<V>;
  return (V)((VI)x & (VI{} + 0x7fffffffffffffffLL));
}

// w'(q) of kernel shape S; zero for q >= zeta.
template <class V, class S>
inline V kernel_dw(const hydro_detail::KernelPolys& K, V q) {
  using VI = VMask<V>;
  V* const tag = nullptr;
  constexpr int nseg = S::kSeg;
  const VI inside = q < vset<V>(K.zeta);
  const VI sel = segment_of<V, S>(K, q);
  V out = vset<V>(0.0);
  for (int s = 0; s < nseg; ++s) {
    const VI in = (sel == s) & inside;
    if (!mask_bits(in, tag)) continue;
    out = in ? horner<S::kDDW>(K.dw[s], q) : out;
  }
  return out;
}

// w(q), w'(q) and, with kGrav, dphi_dh(q) = pot(q) - q force(q) of kernel shape S on the
// lanes of `inside` (zero elsewhere and for q >= zeta), as Kernel::w_dw and
// Kernel::dphi_dh compute them.  Returns the lane bits of `inside` as given (the neighbour
// count counts r^2 < (zeta h)^2 even where rounding puts q at zeta, as the scalar code did).
template <class V, class S, bool kGrav>
inline unsigned w_dw_g(const hydro_detail::KernelPolys& K, V q, VMask<V> inside, V& w, V& dw, V& g) {
  using VI = VMask<V>;
  V* const tag = nullptr;
  constexpr int nseg = S::kSeg;
  const unsigned counted = mask_bits(inside, tag);
  inside &= q < vset<V>(K.zeta);
  const VI sel = segment_of<V, S>(K, q);
  w = dw = g = vset<V>(0.0);
  for (int s = 0; s < nseg; ++s) {
    const VI in = (sel == s) & inside;
    if (!mask_bits(in, tag)) continue;  // no lane on this segment
    w = in ? horner<S::kDW>(K.w[s], q) : w;
    dw = in ? horner<S::kDDW>(K.dw[s], q) : dw;
    if (kGrav) g = in ? horner<S::kDP>(K.pot[s], q) - q * horner<S::kDF>(K.force[s], q) : g;
  }
  return counted;
}

// The density sums of one particle (velocity vi) at trial h over its neighbour list
// (sph/hydro.cpp, Hydro::density), over the neighbours with r^2 < (zeta h)^2:
//   rho = sum m_j w(q) / h^3,  drho/dh = -sum m_j (3 w + q w') / h^4,
//   m_j grad_i W_ij = F (x_i - x_j), F = m_j w'(q) / (h^4 r),
//   div v = sum (v_i - v_j).(x_i - x_j) F,  curl v = sum F (v_i - v_j) x (x_i - x_j),
//   and with kGrav the gravity grad-h sum, sum_{j != i} m_j dphi_dh(q).
// The other pairs give exact zeros; the particle itself (d = 0, gm = 0) adds only to rho,
// drho/dh and the count.  Each term is the scalar code's, operation for operation, except
// for distinct particles at the same position: F = 0 there, where the scalar code's
// 0/0 made div v and curl v NaN.
template <class V, class S, bool kGrav>
DensitySums density_sums(const hydro_detail::KernelPolys& K, NearList& nl, const Vec3& vi, double h) {
  constexpr int W = vlanes<V>();
  const double hinv = 1.0 / h, hi3 = hinv * hinv * hinv, hi4 = hi3 * hinv;
  const double zeta = K.zeta;
  const V vhinv = vset<V>(hinv), vhi3 = vset<V>(hi3), vhi4 = vset<V>(hi4), three = vset<V>(3.0),
          zero = vset<V>(0.0), r2max = vset<V>(zeta * zeta * h * h);
  const V vix = vset<V>(vi.x), viy = vset<V>(vi.y), viz = vset<V>(vi.z);
  int count = 0;
  for (int k = 0; k < nl.n; k += W) {
    const V r2 = vload<V>(&nl.r2[k]);
    const V r = vsqrt(r2);
    const V q = r * vhinv;
    V w, dw, g;
    count += __builtin_popcount(w_dw_g<V, S, kGrav>(K, q, r2 < r2max, w, dw, g));
    const V m = vload<V>(&nl.m[k]);
    vstore(&nl.t_rho[k], m * w * vhi3);
    vstore(&nl.t_drho[k], m * (three * w + q * dw) * vhi4);
    const V F = r > zero ? m * dw * vhi4 / r : zero;
    const V dx = vload<V>(&nl.dx[k]), dy = vload<V>(&nl.dy[k]), dz = vload<V>(&nl.dz[k]);
    const V ux = vix - vload<V>(&nl.vx[k]), uy = viy - vload<V>(&nl.vy[k]), uz = viz - vload<V>(&nl.vz[k]);
    vstore(&nl.t_divv[k], (ux * dx + uy * dy + uz * dz) * F);
    vstore(&nl.t_cx[k], F * (uy * dz - uz * dy));
    vstore(&nl.t_cy[k], F * (uz * dx - ux * dz));
    vstore(&nl.t_cz[k], F * (ux * dy - uy * dx));
    if (kGrav) vstore(&nl.t_g[k], vload<V>(&nl.gm[k]) * g);
  }
  DensitySums s;
  for (int k = 0; k < nl.n; ++k) {
    s.rho += nl.t_rho[k];
    s.drho_dh -= nl.t_drho[k];
    s.divv += nl.t_divv[k];
    s.curl.x += nl.t_cx[k];
    s.curl.y += nl.t_cy[k];
    s.curl.z += nl.t_cz[k];
    if (kGrav) s.dphidh += nl.t_g[k];
  }
  s.n = count;  // (padding lanes lie beyond the support: never counted)
  return s;
}

// Appends k + l for each set bit l of `bits` to out[m..] (in lane order); the new count.
// (AVX-512: one compress-store of the indices; the others branch-free.)
template <int W>
inline int store_selected(int* out, int m, int k, unsigned bits) {
#if EMDEN_SIMD_MAX >= 8
  _mm512_mask_compressstoreu_epi32(out + m, static_cast<__mmask16>(bits),
                                   _mm512_add_epi32(_mm512_set1_epi32(k),
                                                    _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 0, 0, 0, 0, 0, 0, 0, 0)));
  return m + __builtin_popcount(bits);
#else
  for (int l = 0; l < W; ++l) {
    out[m] = k + l;
    m += (bits >> l) & 1u;
  }
  return m;
#endif
}

// The candidates k of block b near x_i, in increasing k, into out (room for b.n + 8):
//   density (kForces false): r_ik^2 < r2max;
//   forces: r_ik^2 < r2max or r_ik^2 < supp2[k] (the neighbour's own support), and
//   b.index[k] != self.
// Separations under the minimum image with the same operations as hydro.cpp's image(), so
// the selection agrees with the separations recomputed there.  Padding points are far.
template <bool kForces, bool kPeriodic>
int near_select(const CandidateBlock& b, const double* supp2, const Vec3& xi, const Image& im, double r2max,
                int self, int* out) {
  using V = VW;
  constexpr int W = vlanes<V>();
  V* const tag = nullptr;
  const V x0 = vset<V>(xi.x), y0 = vset<V>(xi.y), z0 = vset<V>(xi.z), lim = vset<V>(r2max), zero = vset<V>(0.0);
  const V Lx = vset<V>(im.L[0]), Ly = vset<V>(im.L[1]), Lz = vset<V>(im.L[2]);
  const V hx = vset<V>(im.half[0]), hy = vset<V>(im.half[1]), hz = vset<V>(im.half[2]);
  int m = 0;
  for (int k = 0; k < b.n; k += W) {
    V dx = x0 - vload<V>(&b.x[k]), dy = y0 - vload<V>(&b.y[k]), dz = z0 - vload<V>(&b.z[k]);
    if (kPeriodic) {
      dx = dx + ((dx > hx ? -Lx : zero) + (dx < -hx ? Lx : zero));
      dy = dy + ((dy > hy ? -Ly : zero) + (dy < -hy ? Ly : zero));
      dz = dz + ((dz > hz ? -Lz : zero) + (dz < -hz ? Lz : zero));
    }
    const V r2 = dx * dx + dy * dy + dz * dz;
    unsigned bits;
    if (kForces) {
      bits = mask_bits((r2 < lim) | (r2 < vload<V>(&supp2[k])), tag);
      for (int l = 0; l < W; ++l) bits &= ~(static_cast<unsigned>(b.index[k + l] == self) << l);
    } else {
      bits = mask_bits(r2 < lim, tag);
    }
    if (k + W > b.n) bits &= (1u << (b.n - k)) - 1;  // (padding lanes)
    m = store_selected<W>(out, m, k, bits);
  }
  return m;
}

// The candidates of block b that may lie within reach of a point of the box [lo, hi] (open
// boundaries): squared distance to the box below r2max or, with supp2, below supp2[k].  The
// rounded distance to the box is at most the rounded r^2 of near_select for any point of
// the box (each rounded gap, max(0, lo - x, x - hi), is at most the rounded |x_i - x_j| on
// its axis, and squares and sums round monotonically), so with the pair tests' own limits
// no candidate a pair test would take is dropped.  Block indices into out, in order.
int box_select(const CandidateBlock& b, const double* supp2, const Vec3& lo, const Vec3& hi, double r2max, int* out) {
  using V = VW;
  constexpr int W = vlanes<V>();
  V* const tag = nullptr;
  const V lx = vset<V>(lo.x), ly = vset<V>(lo.y), lz = vset<V>(lo.z);
  const V ux = vset<V>(hi.x), uy = vset<V>(hi.y), uz = vset<V>(hi.z);
  const V lim = vset<V>(r2max), zero = vset<V>(0.0);
  auto gap = [&](V x, V l, V u) {
    const V a = l - x, c = x - u;
    const V m = a < c ? c : a;  // std::max(a, c)
    return zero < m ? m : zero;  // std::max(0.0, .)
  };
  int m = 0;
  for (int k = 0; k < b.n; k += W) {
    const V gx = gap(vload<V>(&b.x[k]), lx, ux), gy = gap(vload<V>(&b.y[k]), ly, uy), gz = gap(vload<V>(&b.z[k]), lz, uz);
    const V d2 = gx * gx + gy * gy + gz * gz;
    unsigned bits = supp2 ? mask_bits((d2 < lim) | (d2 < vload<V>(&supp2[k])), tag) : mask_bits(d2 < lim, tag);
    if (k + W > b.n) bits &= (1u << (b.n - k)) - 1;  // (padding lanes)
    m = store_selected<W>(out, m, k, bits);
  }
  return m;
}

NearSelectFn select_fn(bool forces, bool periodic) {
  if (forces) return periodic ? &near_select<true, true> : &near_select<true, false>;
  return periodic ? &near_select<false, true> : &near_select<false, false>;
}

// The pair terms of particle i's force sums (sph/hydro.cpp, Hydro::forces; equations in
// sph/hydro.hpp), for each neighbour j of the list, d = x_i - x_j, r = |d|:
//   grad_i W_ij(h_i) = F_i d, F_i = w'(r/h_i) / (h_i^4 r) for r < zeta h_i (else 0), F_j
//   with h_j;
//   w = v_ij.d / r; for w < 0, q_i = -1/2 rho_i (alpha_i c_i - beta w) w, q_j likewise;
//   acceleration  m_j [(P_i/(Omega rho^2)_i + q_i/(Omega rho^2)_i) F_i + (same)_j F_j] d,
//   grad-h gravity m_j/2 (zeta_i/Omega_i F_i + zeta_j/Omega_j F_j) d (both subtracted),
//   du/dt: pdV m_j P_i/(Omega rho^2)_i v_ij.d F_i, viscous m_j q_i/(Omega rho^2)_i v_ij.d F_i,
//   conductive m_j alpha_u v_sig^u (u_i - u_j) 1/2 (F_i + F_j) r / rhobar;
//   signal speed c_i + c_j - beta min(w, 0).
// Each term is the scalar code's, operation for operation.
template <class V, class S>
void force_terms(const hydro_detail::KernelPolys& K, const ForceTarget& a, PairList& pl) {
  constexpr int W = vlanes<V>();
  const V one = vset<V>(1.0), zero = vset<V>(0.0), half = vset<V>(0.5), mhalf = vset<V>(-0.5);
  const V hinv_i = vset<V>(a.hinv), h4inv_i = vset<V>(a.h4inv), pterm_i = vset<V>(a.pterm),
          qfac_i = vset<V>(a.qfac), alpha_i = vset<V>(a.alpha), zom_i = vset<V>(a.zom), rho_i = vset<V>(a.rho),
          cs_i = vset<V>(a.cs), u_i = vset<V>(a.u), P_i = vset<V>(a.P), vx_i = vset<V>(a.vel.x),
          vy_i = vset<V>(a.vel.y), vz_i = vset<V>(a.vel.z), beta = vset<V>(a.beta), alpha_u = vset<V>(a.alpha_u),
          s2_i = vset<V>(a.s2);
  for (int k = 0; k < pl.n; k += W) {
    const V r2 = vload<V>(&pl.r2[k]);
    const V r = vsqrt(r2);
    const V rinv = one / r;
    const V Fi = r2 < s2_i ? kernel_dw<V, S>(K, r * hinv_i) * h4inv_i * rinv : zero;
    const V Fj = r2 < vload<V>(&pl.s2[k]) ? kernel_dw<V, S>(K, r * vload<V>(&pl.hinv[k])) * vload<V>(&pl.h4inv[k]) * rinv
                                          : zero;
    const V dx = vload<V>(&pl.dx[k]), dy = vload<V>(&pl.dy[k]), dz = vload<V>(&pl.dz[k]);
    const V ux = vx_i - vload<V>(&pl.vx[k]), uy = vy_i - vload<V>(&pl.vy[k]), uz = vz_i - vload<V>(&pl.vz[k]);
    const V vd = ux * dx + uy * dy + uz * dz;
    const V w = vd * rinv;
    const auto approaching = w < zero;
    const V rho_j = vload<V>(&pl.rho[k]), cs_j = vload<V>(&pl.cs[k]);
    const V qi = approaching ? mhalf * rho_i * (alpha_i * cs_i - beta * w) * w : zero;
    const V qj = approaching ? mhalf * rho_j * (vload<V>(&pl.alpha[k]) * cs_j - beta * w) * w : zero;
    const V Ai = pterm_i + qi * qfac_i;
    const V Aj = vload<V>(&pl.pterm[k]) + qj * vload<V>(&pl.qfac[k]);
    const V m = vload<V>(&pl.m[k]);
    const V c = m * (Ai * Fi + Aj * Fj);
    vstore(&pl.t_ax[k], c * dx);
    vstore(&pl.t_ay[k], c * dy);
    vstore(&pl.t_az[k], c * dz);
    if (a.grad_h) {
      const V cg = m * half * (zom_i * Fi + vload<V>(&pl.zom[k]) * Fj);
      vstore(&pl.t_gx[k], cg * dx);
      vstore(&pl.t_gy[k], cg * dy);
      vstore(&pl.t_gz[k], cg * dz);
    } else {
      vstore(&pl.t_gx[k], zero);
      vstore(&pl.t_gy[k], zero);
      vstore(&pl.t_gz[k], zero);
    }
    const V vdotgrad = vd * Fi;  // v_ij . grad_i W_ij(h_i)
    vstore(&pl.t_pdv[k], m * pterm_i * vdotgrad);
    vstore(&pl.t_visc[k], m * qi * qfac_i * vdotgrad);
    if (a.conduct) {
      const V rhobar = half * (rho_i + rho_j);
      const V vsig_u = a.pressure_signal ? vsqrt(vabs(P_i - vload<V>(&pl.P[k])) / rhobar) : vabs(w);
      const V Fbar = half * (Fi + Fj) * r;
      vstore(&pl.t_cond[k], m * alpha_u * vsig_u * (u_i - vload<V>(&pl.u[k])) * Fbar / rhobar);
    } else {
      vstore(&pl.t_cond[k], zero);
    }
    vstore(&pl.t_vsig[k], cs_i + cs_j - beta * (zero < w ? zero : w));  // std::min(w, 0)
  }
}

template <class S>
DensitySumsFn density_fn_for(bool grav) {
  return grav ? &density_sums<VW, S, true> : &density_sums<VW, S, false>;
}

DensitySumsFn density_fn(int shape, bool grav) {
  static_assert(kShapes == 6, "one case per shape");
  switch (shape) {
    case 0: return density_fn_for<ShapeAt<0>::type>(grav);
    case 1: return density_fn_for<ShapeAt<1>::type>(grav);
    case 2: return density_fn_for<ShapeAt<2>::type>(grav);
    case 3: return density_fn_for<ShapeAt<3>::type>(grav);
    case 4: return density_fn_for<ShapeAt<4>::type>(grav);
    default: return density_fn_for<ShapeAt<5>::type>(grav);
  }
}

ForceTermsFn forces_fn(int shape) {
  switch (shape) {
    case 0: return &force_terms<VW, ShapeAt<0>::type>;
    case 1: return &force_terms<VW, ShapeAt<1>::type>;
    case 2: return &force_terms<VW, ShapeAt<2>::type>;
    case 3: return &force_terms<VW, ShapeAt<3>::type>;
    case 4: return &force_terms<VW, ShapeAt<4>::type>;
    default: return &force_terms<VW, ShapeAt<5>::type>;
  }
}
