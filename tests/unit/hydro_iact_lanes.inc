// Every pair function of sph/hydro_iact.hpp over the pairs of a PairSet, lanes<V>() pairs at
// a time, into a PairTerms (test_hydro_iact.cpp).  Included after sph/hydro_iact.hpp inside
// the namespace of each instruction set, as sph/hydro_simd.inc includes the header.

template <class V>
inline V ld(const double* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
inline void st(double* p, const V& v) {
  std::memcpy(p, &v, sizeof v);
}

template <class V>
void eval_pairs(const PairSet& s, PairTerms& t) {
  namespace I = sph_iact;
  constexpr int W = static_cast<int>(sizeof(V) / sizeof(double));
  for (int k = 0; k < kPairs; k += W) {
    // density pairs
    const V m = ld<V>(s.m + k), w = ld<V>(s.w + k), dw = ld<V>(s.dw + k), q = ld<V>(s.q + k), r = ld<V>(s.r + k);
    const V hi3 = ld<V>(s.hi3 + k), hi4 = ld<V>(s.hi4 + k);
    const V dx = ld<V>(s.dx + k), dy = ld<V>(s.dy + k), dz = ld<V>(s.dz + k);
    const V ux = ld<V>(s.ux + k), uy = ld<V>(s.uy + k), uz = ld<V>(s.uz + k);
    st(t.rho + k, I::rho_term(m, w, hi3));
    st(t.drho + k, I::drho_dh_term(m, w, dw, q, hi4));
    const V mF = I::density_grad_factor(m, dw, hi4, r);
    st(t.mF + k, mF);
    st(t.divv + k, I::divv_term(mF, dx, dy, dz, ux, uy, uz));
    const I::Vec3V<V> c = I::curlv_term(mF, dx, dy, dz, ux, uy, uz);
    st(t.cx + k, c.x);
    st(t.cy + k, c.y);
    st(t.cz + k, c.z);
    st(t.g + k, I::grav_dphidh_term(ld<V>(s.gm + k), ld<V>(s.g + k)));
    // force pairs
    const V rinv = ld<V>(s.rinv + k), beta = ld<V>(s.beta + k), wv = ld<V>(s.wv + k);
    const V Fi = I::grad_factor(ld<V>(s.dw_i + k), ld<V>(s.h4inv_i + k), rinv);
    const V Fj = I::grad_factor(ld<V>(s.dw_j + k), ld<V>(s.h4inv_j + k), rinv);
    const V rho_i = ld<V>(s.rho_i + k), rho_j = ld<V>(s.rho_j + k);
    const V qi = I::visc_q(rho_i, ld<V>(s.alpha_i + k), ld<V>(s.cs_i + k), beta, wv);
    const V qj = I::visc_q(rho_j, ld<V>(s.alpha_j + k), ld<V>(s.cs_j + k), beta, wv);
    const V pterm_i = ld<V>(s.pterm_i + k), qfac_i = ld<V>(s.qfac_i + k), vd = ld<V>(s.vd + k);
    st(t.Fi + k, Fi);
    st(t.Fj + k, Fj);
    st(t.qi + k, qi);
    st(t.qj + k, qj);
    st(t.c + k, I::accel_coeff(m, pterm_i, qi, qfac_i, Fi, ld<V>(s.pterm_j + k), qj, ld<V>(s.qfac_j + k), Fj));
    st(t.cg + k, I::grad_h_grav_coeff(m, ld<V>(s.zom_i + k), Fi, ld<V>(s.zom_j + k), Fj));
    st(t.pdv + k, I::pdv_term(m, pterm_i, vd, Fi));
    st(t.visc + k, I::visc_heat_term(m, qi, qfac_i, vd, Fi));
    const V rhobar = I::rho_bar(rho_i, rho_j);
    st(t.rhobar + k, rhobar);
    st(t.psig2 + k, I::pressure_signal2(ld<V>(s.P_i + k), ld<V>(s.P_j + k), rhobar));
    st(t.absw + k, I::abs_v(wv));
    st(t.cond + k, I::conduction_term(m, ld<V>(s.alpha_u + k), ld<V>(s.vsig_u + k), ld<V>(s.u_i + k), ld<V>(s.u_j + k), Fi, Fj, r,
                                      rhobar));
    st(t.vsig + k, I::signal_speed(ld<V>(s.cs_i + k), ld<V>(s.cs_j + k), beta, wv));
  }
}
