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
// (no reassociation; no FMA: the includer compiles every copy with -ffp-contract=off), the
// pair terms are sph/hydro_iact.hpp's (the same operations for a lane as for one double),
// and they are summed afterwards one by one in list order, so the results are bitwise
// identical for every vector width and instruction set.

#include "util/simd_vec.inc"
#include "sph/hydro_iact.hpp"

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

// w'(q) of kernel shape S; zero for q >= support.
template <class V, class S>
inline V kernel_dw(const hydro_detail::KernelPolys& K, V q) {
  using VI = VMask<V>;
  V* const tag = nullptr;
  constexpr int nseg = S::kSeg;
  const VI inside = q < vset<V>(K.support);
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
// lanes of `inside` (zero elsewhere and for q >= support), as Kernel::w_dw and
// Kernel::dphi_dh compute them.  Returns the lane bits of `inside` as given: the neighbour
// count counts r^2 < (support h)^2 even where rounding puts q at the support (the pair
// adds zeros).
template <class V, class S, bool kGrav>
inline unsigned w_dw_g(const hydro_detail::KernelPolys& K, V q, VMask<V> inside, V& w, V& dw, V& g) {
  using VI = VMask<V>;
  V* const tag = nullptr;
  constexpr int nseg = S::kSeg;
  const unsigned counted = mask_bits(inside, tag);
  inside &= q < vset<V>(K.support);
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
// (sph/hydro.cpp, Hydro::density), over the neighbours with r^2 < (support h)^2: rho,
// drho/dh, div v, curl v and, with kGrav, the gravity grad-h sum sum_{j != i} m_j dphi_dh(q)
// (the pair terms of sph/hydro_iact.hpp).  The other pairs give exact zeros; the particle
// itself (r = 0, gm = 0) adds only to rho, drho/dh and the count, and so does a distinct
// particle at the same position (no direction: F = 0).
template <class V, class S, bool kGrav>
DensitySums density_sums(const hydro_detail::KernelPolys& K, NearList& nl, const Vec3& vi, double h) {
  namespace I = sph_iact;
  constexpr int W = vlanes<V>();
  const double hinv = 1.0 / h, hi3 = hinv * hinv * hinv, hi4 = hi3 * hinv;
  const double support = K.support;
  const V vhinv = vset<V>(hinv), vhi3 = vset<V>(hi3), vhi4 = vset<V>(hi4), r2max = vset<V>(support * support * h * h);
  const V vix = vset<V>(vi.x), viy = vset<V>(vi.y), viz = vset<V>(vi.z);
  int count = 0;
  for (int k = 0; k < nl.n; k += W) {
    const V r2 = vload<V>(&nl.r2[k]);
    const V r = vsqrt(r2);
    const V q = r * vhinv;
    V w, dw, g;
    count += __builtin_popcount(w_dw_g<V, S, kGrav>(K, q, r2 < r2max, w, dw, g));
    const V m = vload<V>(&nl.m[k]);
    vstore(&nl.t_rho[k], I::rho_term(m, w, vhi3));
    vstore(&nl.t_drho[k], I::drho_dh_term(m, w, dw, q, vhi4));
    const V mF = I::density_grad_factor(m, dw, vhi4, r);
    const V dx = vload<V>(&nl.dx[k]), dy = vload<V>(&nl.dy[k]), dz = vload<V>(&nl.dz[k]);
    const V ux = vix - vload<V>(&nl.vx[k]), uy = viy - vload<V>(&nl.vy[k]), uz = viz - vload<V>(&nl.vz[k]);
    vstore(&nl.t_divv[k], I::divv_term(mF, dx, dy, dz, ux, uy, uz));
    const I::Vec3V<V> c = I::curlv_term(mF, dx, dy, dz, ux, uy, uz);
    vstore(&nl.t_cx[k], c.x);
    vstore(&nl.t_cy[k], c.y);
    vstore(&nl.t_cz[k], c.z);
    if (kGrav) vstore(&nl.t_g[k], I::grav_dphidh_term(vload<V>(&nl.gm[k]), g));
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
// sph/hydro.hpp, each term in sph/hydro_iact.hpp), for each neighbour j of the list,
// d = x_i - x_j, r = |d|: grad_i W_ij(h_i) = F_i d, F_i = w'(r/h_i) / (h_i^4 r) for
// r < support h_i (else 0), F_j with h_j; the acceleration and grad-h gravity coefficients
// (t_a = c d, t_g = c_g d, both subtracted), the pdV, viscous and conductive du/dt and the
// signal speed.
template <class V, class S>
void force_terms(const hydro_detail::KernelPolys& K, const ForceTarget& a, PairList& pl) {
  namespace I = sph_iact;
  constexpr int W = vlanes<V>();
  const V one = vset<V>(1.0), zero = vset<V>(0.0);
  const V hinv_i = vset<V>(a.hinv), h4inv_i = vset<V>(a.h4inv), pterm_i = vset<V>(a.pterm),
          qfac_i = vset<V>(a.qfac), alpha_i = vset<V>(a.alpha), zom_i = vset<V>(a.zom), rho_i = vset<V>(a.rho),
          cs_i = vset<V>(a.cs), u_i = vset<V>(a.u), P_i = vset<V>(a.P), vx_i = vset<V>(a.vel.x),
          vy_i = vset<V>(a.vel.y), vz_i = vset<V>(a.vel.z), beta = vset<V>(a.beta), alpha_u = vset<V>(a.alpha_u),
          s2_i = vset<V>(a.s2);
  for (int k = 0; k < pl.n; k += W) {
    const V r2 = vload<V>(&pl.r2[k]);
    const V r = vsqrt(r2);
    const V rinv = one / r;
    const V Fi = r2 < s2_i ? I::grad_factor(kernel_dw<V, S>(K, r * hinv_i), h4inv_i, rinv) : zero;
    const V Fj = r2 < vload<V>(&pl.s2[k])
                     ? I::grad_factor(kernel_dw<V, S>(K, r * vload<V>(&pl.hinv[k])), vload<V>(&pl.h4inv[k]), rinv)
                     : zero;
    const V dx = vload<V>(&pl.dx[k]), dy = vload<V>(&pl.dy[k]), dz = vload<V>(&pl.dz[k]);
    const V ux = vx_i - vload<V>(&pl.vx[k]), uy = vy_i - vload<V>(&pl.vy[k]), uz = vz_i - vload<V>(&pl.vz[k]);
    const V vd = ux * dx + uy * dy + uz * dz;  // v_ij . x_ij
    const V w = vd * rinv;
    const V rho_j = vload<V>(&pl.rho[k]), cs_j = vload<V>(&pl.cs[k]);
    const V qi = I::visc_q(rho_i, alpha_i, cs_i, beta, w);
    const V qj = I::visc_q(rho_j, vload<V>(&pl.alpha[k]), cs_j, beta, w);
    const V m = vload<V>(&pl.m[k]);
    const V c = I::accel_coeff(m, pterm_i, qi, qfac_i, Fi, vload<V>(&pl.pterm[k]), qj, vload<V>(&pl.qfac[k]), Fj);
    vstore(&pl.t_ax[k], c * dx);
    vstore(&pl.t_ay[k], c * dy);
    vstore(&pl.t_az[k], c * dz);
    if (a.grad_h) {
      const V cg = I::grad_h_grav_coeff(m, zom_i, Fi, vload<V>(&pl.zom[k]), Fj);
      vstore(&pl.t_gx[k], cg * dx);
      vstore(&pl.t_gy[k], cg * dy);
      vstore(&pl.t_gz[k], cg * dz);
    } else {
      vstore(&pl.t_gx[k], zero);
      vstore(&pl.t_gy[k], zero);
      vstore(&pl.t_gz[k], zero);
    }
    vstore(&pl.t_pdv[k], I::pdv_term(m, pterm_i, vd, Fi));
    vstore(&pl.t_visc[k], I::visc_heat_term(m, qi, qfac_i, vd, Fi));
    if (a.conduct) {
      const V rhobar = I::rho_bar(rho_i, rho_j);
      const V vsig_u = a.pressure_signal ? vsqrt(I::pressure_signal2(P_i, vload<V>(&pl.P[k]), rhobar)) : I::abs_v(w);
      vstore(&pl.t_cond[k], I::conduction_term(m, alpha_u, vsig_u, u_i, vload<V>(&pl.u[k]), Fi, Fj, r, rhobar));
    } else {
      vstore(&pl.t_cond[k], zero);
    }
    vstore(&pl.t_vsig[k], I::signal_speed(cs_i, cs_j, beta, w));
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
