// The SPH pair terms: what one neighbour j adds to particle i's density and force sums.
//
// Every function is a template on the value type V: double (one pair) or a GCC vector of
// doubles (one pair per lane, sph/hydro_simd.inc), one definition for both, so that a lane
// performs exactly the IEEE operations of the double version in the same order (no
// reassociation; no fused multiply-add: the project builds with -ffp-contract=off).  Only
// arithmetic, comparisons and `mask ? a : b` are used (GCC provides them for vectors, a
// scalar operand broadcast); square roots and the kernel's w(q), w'(q) are the caller's.
//
// No include guard: the file is included inside each instruction set's namespace and
// `#pragma GCC target` region (by sph/hydro_simd.inc), so that each copy is compiled for its
// region's target and inlined there (a copy defined outside the regions would be compiled
// for the default target: vectors wider than its registers passed by value, -Wpsabi).  For
// V = double include it in a namespace of one's own (tests/unit/test_hydro_iact.cpp).
//
// Notation: x_ij = x_i - x_j = (dx, dy, dz), r = |x_ij|, v_ij = v_i - v_j = (ux, uy, uz),
// q = r / h; grad_i W_ij(h) = F x_ij with F = w'(q) / (h^4 r) (3D, W = w(q) / h^3).

namespace sph_iact {

#define EMDEN_IACT inline __attribute__((always_inline))

template <class V>
struct Vec3V {
  V x, y, z;
};

// |x| with the sign bit cleared (as std::abs, also for -0 and NaN).
EMDEN_IACT double abs_v(double x) { return __builtin_fabs(x); }
template <class V>
EMDEN_IACT V abs_v(V x) {
  using M = decltype(x < x);
  return (V)((M)x & (M{} + 0x7fffffffffffffffLL));
}

// ---- Density pairs: the sums of the h-rho solve (sph/h_solve.hpp) and the SPH velocity
// derivatives (Price 2012, J. Comput. Phys. 231, 759).

// m_j W_ij(h) = m_j w(q) / h^3: rho_i = sum_j of these.
template <class V>
EMDEN_IACT V rho_term(V m, V w, V hi3) {
  return m * w * hi3;
}

// -m_j dW_ij/dh = m_j (3 w + q w') / h^4 : drho/dh = -sum of these.
template <class V>
EMDEN_IACT V drho_dh_term(V m, V w, V dw, V q, V hi4) {
  return m * (3.0 * w + q * dw) * hi4;
}

// m_j F, m_j grad_i W_ij(h) = m_j F x_ij; zero for r = 0 (the particle itself, or a
// distinct particle at the same position: no direction, no gradient).
template <class V>
EMDEN_IACT V density_grad_factor(V m, V dw, V hi4, V r) {
  const V zero = V{};
  return r > zero ? m * dw * hi4 / r : zero;
}

// m_j v_ij . grad_i W_ij: div v_i = -sum_j of these / (Omega_i rho_i).
template <class V>
EMDEN_IACT V divv_term(V mF, V dx, V dy, V dz, V ux, V uy, V uz) {
  return (ux * dx + uy * dy + uz * dz) * mF;
}

// m_j v_ij x grad_i W_ij: |curl v_i| = |sum_j of these| / (Omega_i rho_i).
template <class V>
EMDEN_IACT Vec3V<V> curlv_term(V mF, V dx, V dy, V dz, V ux, V uy, V uz) {
  return {mF * (uy * dz - uz * dy), mF * (uz * dx - ux * dz), mF * (ux * dy - uy * dx)};
}

// m_j dphi_dh(q) of the softened potential phi = -G m Phi(q)/h (Price & Monaghan 2007, MNRAS
// 374, 1347, eq. 34: zeta_i = -h_i/(3 rho_i) G sum_j m_j dphi_dh(q_ij)/h_i^2); gm = 0 for j = i.
template <class V>
EMDEN_IACT V grav_dphidh_term(V gm, V dphi_dh) {
  return gm * dphi_dh;
}

// ---- Force pairs: the grad-h momentum and energy equations (Price 2012; sph/hydro.hpp) with
// the signal-velocity viscosity (Monaghan 1997, J. Comput. Phys. 136, 298).  Per particle
// pterm = P/(Omega rho^2) and qfac = 1/(Omega rho^2); Fi, Fj the kernel-gradient factors
// with h_i and h_j (zero beyond each support).

// F = w'(q) / (h^4 r): grad_i W_ij(h) = F x_ij.
template <class V>
EMDEN_IACT V grad_factor(V dw, V h4inv, V rinv) {
  return dw * h4inv * rinv;
}

// Viscous pressure of one particle of the pair in the signal-velocity form (Monaghan 1997),
// written per particle as in Phantom (Price et al. 2018, PASA 35, e031):
//   q = -1/2 rho (alpha c - beta w) w  for approaching pairs (w = v_ij . x_ij / r < 0), else 0,
// alpha the particle's own coefficient (the Cullen & Dehnen 2010 or Morris & Monaghan 1997
// switch, Balsara-limited if asked), beta the quadratic (von Neumann-Richtmyer) term.
template <class V>
EMDEN_IACT V visc_q(V rho, V alpha, V cs, V beta, V w) {
  const V zero = V{};
  return w < zero ? -0.5 * rho * (alpha * cs - beta * w) * w : zero;
}

// The pair's acceleration coefficient c: dv_i/dt gets -c x_ij (the grad-h momentum equation,
// Price 2012, with P + q in place of P),
//   c = m_j [(P_i + q_i)/(Omega_i rho_i^2) F_i + (P_j + q_j)/(Omega_j rho_j^2) F_j].
// Antisymmetric: j gets +c x_ij (the same c, with i and j exchanged, for x_ji = -x_ij).
template <class V>
EMDEN_IACT V accel_coeff(V m, V pterm_i, V q_i, V qfac_i, V Fi, V pterm_j, V q_j, V qfac_j, V Fj) {
  const V Ai = pterm_i + q_i * qfac_i;
  const V Aj = pterm_j + q_j * qfac_j;
  return m * (Ai * Fi + Aj * Fj);
}

// The grad-h gravity correction's coefficient (Price & Monaghan 2007, eq. 37): dv_i/dt gets
//   -m_j/2 (zeta_i/Omega_i F_i + zeta_j/Omega_j F_j) x_ij;  zom = zeta/Omega.
template <class V>
EMDEN_IACT V grad_h_grav_coeff(V m, V zom_i, V Fi, V zom_j, V Fj) {
  return m * 0.5 * (zom_i * Fi + zom_j * Fj);
}

// m_j v_ij . grad_i W_ij(h_i) = m_j vd F_i, vd = v_ij . x_ij; du_i/dt terms of the pair:
// pdV work m_j P_i/(Omega_i rho_i^2) v_ij . grad_i W_ij(h_i) (the grad-h energy equation)...
template <class V>
EMDEN_IACT V pdv_term(V m, V pterm_i, V vd, V Fi) {
  return m * pterm_i * (vd * Fi);
}
// ... and viscous heating m_j q_i/(Omega_i rho_i^2) v_ij . grad_i W_ij(h_i) (with the pdV
// terms, the pair's du/dt of i and j balances its kinetic energy change).
template <class V>
EMDEN_IACT V visc_heat_term(V m, V q_i, V qfac_i, V vd, V Fi) {
  return m * q_i * qfac_i * (vd * Fi);
}

// Artificial conductivity (Price 2008, J. Comput. Phys. 227, 10040): du_i/dt gets
//   m_j alpha_u v_sig^u (u_i - u_j) Fbar r / rhobar,
//   Fbar = (F_i + F_j)/2, rhobar = (rho_i + rho_j)/2
// (Fbar r = -|grad W| averaged over h_i and h_j; the sum is antisymmetric in i, j, so the
// pair conserves m_i u_i + m_j u_j).  v_sig^u = sqrt(|P_i - P_j| / rhobar) (Price 2008;
// pressure_signal2 is its square, the caller takes the root) or |w|.
template <class V>
EMDEN_IACT V rho_bar(V rho_i, V rho_j) {
  return 0.5 * (rho_i + rho_j);
}
template <class V>
EMDEN_IACT V pressure_signal2(V P_i, V P_j, V rhobar) {
  return abs_v(P_i - P_j) / rhobar;
}
template <class V>
EMDEN_IACT V conduction_term(V m, V alpha_u, V vsig_u, V u_i, V u_j, V Fi, V Fj, V r, V rhobar) {
  const V Fbar = 0.5 * (Fi + Fj) * r;
  return m * alpha_u * vsig_u * (u_i - u_j) * Fbar / rhobar;
}

// Signal speed of the pair for the time step, v_sig = c_i + c_j - beta min(w, 0) (Monaghan
// 1997's v_sig; the largest over the neighbours sets the Courant step).
template <class V>
EMDEN_IACT V signal_speed(V cs_i, V cs_j, V beta, V w) {
  const V zero = V{};
  return cs_i + cs_j - beta * (zero < w ? zero : w);  // std::min(w, 0)
}

#undef EMDEN_IACT

}  // namespace sph_iact
