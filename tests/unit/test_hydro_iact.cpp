// The SPH pair terms (sph/hydro_iact.hpp): the same bits from V = double and from every
// vector width, lane by lane; and the pair's conservation properties (exchange of i and j).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "sph/kernel.hpp"
#include "util/vec3.hpp"
#include "util/simd_level.hpp"

namespace {

constexpr int kPairs = 64;  // a multiple of every vector width

// The inputs of every pair function, one entry per pair.
struct PairSet {
  double m[kPairs], w[kPairs], dw[kPairs], q[kPairs], r[kPairs], hi3[kPairs], hi4[kPairs];
  double dx[kPairs], dy[kPairs], dz[kPairs], ux[kPairs], uy[kPairs], uz[kPairs], gm[kPairs], g[kPairs];
  double rinv[kPairs], beta[kPairs], wv[kPairs], vd[kPairs], dw_i[kPairs], h4inv_i[kPairs], dw_j[kPairs],
      h4inv_j[kPairs];
  double rho_i[kPairs], rho_j[kPairs], alpha_i[kPairs], alpha_j[kPairs], cs_i[kPairs], cs_j[kPairs];
  double pterm_i[kPairs], qfac_i[kPairs], pterm_j[kPairs], qfac_j[kPairs], zom_i[kPairs], zom_j[kPairs];
  double P_i[kPairs], P_j[kPairs], alpha_u[kPairs], vsig_u[kPairs], u_i[kPairs], u_j[kPairs];
};

#define EMDEN_PAIR_TERMS(X) \
  X(rho) X(drho) X(mF) X(divv) X(cx) X(cy) X(cz) X(g) X(Fi) X(Fj) X(qi) X(qj) X(c) X(cg) X(pdv) X(visc) X(rhobar) \
  X(psig2) X(absw) X(cond) X(vsig)
struct PairTerms {
#define EMDEN_FIELD(name) double name[kPairs];
  EMDEN_PAIR_TERMS(EMDEN_FIELD)
#undef EMDEN_FIELD
};

// Random pairs with the cases the functions tell apart: approaching and receding (w < 0,
// w > 0, w = 0), r = 0 (the particle itself in the density sums), beyond one support
// (w' = 0), P_i = P_j, and a negative zero for abs_v.
PairSet random_pairs(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0), S(-1.0, 1.0);
  PairSet s;
  for (int k = 0; k < kPairs; ++k) {
    s.m[k] = 0.5 + U(rng);
    s.w[k] = U(rng);
    s.dw[k] = -U(rng);
    s.q[k] = 2.0 * U(rng);
    s.r[k] = k % 9 == 0 ? 0.0 : U(rng);
    const double hinv = 1.0 + U(rng);
    s.hi3[k] = hinv * hinv * hinv;
    s.hi4[k] = s.hi3[k] * hinv;
    s.dx[k] = S(rng), s.dy[k] = S(rng), s.dz[k] = S(rng);
    s.ux[k] = S(rng), s.uy[k] = S(rng), s.uz[k] = S(rng);
    s.gm[k] = k % 9 == 0 ? 0.0 : s.m[k];
    s.g[k] = S(rng);
    s.rinv[k] = 1.0 / (0.1 + U(rng));
    s.beta[k] = 2.0;
    s.wv[k] = k % 7 == 0 ? (k % 2 ? -0.0 : 0.0) : S(rng);
    s.vd[k] = s.wv[k] / s.rinv[k];
    s.dw_i[k] = -U(rng);
    s.dw_j[k] = k % 5 == 0 ? 0.0 : -U(rng);
    s.h4inv_i[k] = 1.0 + U(rng);
    s.h4inv_j[k] = 1.0 + U(rng);
    s.rho_i[k] = 0.5 + U(rng), s.rho_j[k] = 0.5 + U(rng);
    s.alpha_i[k] = U(rng), s.alpha_j[k] = U(rng);
    s.cs_i[k] = 0.1 + U(rng), s.cs_j[k] = 0.1 + U(rng);
    s.qfac_i[k] = 1.0 / (s.rho_i[k] * s.rho_i[k] * (0.8 + 0.4 * U(rng)));
    s.qfac_j[k] = 1.0 / (s.rho_j[k] * s.rho_j[k] * (0.8 + 0.4 * U(rng)));
    s.P_i[k] = 0.1 + U(rng);
    s.P_j[k] = k % 6 == 0 ? s.P_i[k] : 0.1 + U(rng);
    s.pterm_i[k] = s.P_i[k] * s.qfac_i[k];
    s.pterm_j[k] = s.P_j[k] * s.qfac_j[k];
    s.zom_i[k] = S(rng), s.zom_j[k] = S(rng);
    s.alpha_u[k] = U(rng);
    s.vsig_u[k] = U(rng);
    s.u_i[k] = 0.5 + U(rng), s.u_j[k] = 0.5 + U(rng);
  }
  return s;
}

}  // namespace

// One copy of the pair functions per instruction set, as sph/hydro.cpp compiles them.
namespace iact_base {
typedef double vd2 __attribute__((vector_size(16)));
#include "sph/hydro_iact.hpp"
#include "hydro_iact_lanes.inc"
void eval_double(const PairSet& s, PairTerms& t) { eval_pairs<double>(s, t); }
void eval_vd2(const PairSet& s, PairTerms& t) { eval_pairs<vd2>(s, t); }
}  // namespace iact_base
#if EMDEN_MULTI_ISA
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace iact_avx2 {
typedef double vd4 __attribute__((vector_size(32)));
#include "sph/hydro_iact.hpp"
#include "hydro_iact_lanes.inc"
void eval_vd4(const PairSet& s, PairTerms& t) { eval_pairs<vd4>(s, t); }
}  // namespace iact_avx2
#pragma GCC pop_options
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
namespace iact_avx512 {
typedef double vd8 __attribute__((vector_size(64)));
#include "sph/hydro_iact.hpp"
#include "hydro_iact_lanes.inc"
void eval_vd8(const PairSet& s, PairTerms& t) { eval_pairs<vd8>(s, t); }
}  // namespace iact_avx512
#pragma GCC pop_options
#endif

namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same_terms(const PairTerms& ref, const PairTerms& t, const char* what) {
  for (int k = 0; k < kPairs; ++k) {
#define EMDEN_CHECK(name) \
  EXPECT_TRUE(same_bits(ref.name[k], t.name[k])) << what << " " #name " pair " << k << ": " << ref.name[k] << " " << t.name[k];
    EMDEN_PAIR_TERMS(EMDEN_CHECK)
#undef EMDEN_CHECK
  }
}

}  // namespace

TEST(HydroPairTerms, EveryVectorWidthGivesTheBitsOfDouble) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const PairSet s = random_pairs(seed);
    PairTerms ref, t;
    iact_base::eval_double(s, ref);
    iact_base::eval_vd2(s, t);
    expect_same_terms(ref, t, "vd2");
#if EMDEN_MULTI_ISA
    if (emden::simd::max_level() >= 1) {
      iact_avx2::eval_vd4(s, t);
      expect_same_terms(ref, t, "vd4");
    }
    if (emden::simd::max_level() >= 2) {
      iact_avx512::eval_vd8(s, t);
      expect_same_terms(ref, t, "vd8");
    }
#endif
  }
  // (the special cases are there: r = 0 gives no gradient, |-0| = +0)
  const PairSet s = random_pairs(1);
  PairTerms t;
  iact_base::eval_double(s, t);
  EXPECT_EQ(t.mF[0], 0.0);
  EXPECT_EQ(t.divv[0], 0.0);
  EXPECT_TRUE(same_bits(t.absw[7], 0.0));
  EXPECT_EQ(t.psig2[0], 0.0);
}

namespace {

namespace I = iact_base::sph_iact;

// One particle of a pair as the force loop sees it.
struct Side {
  emden::Vec3 x, v;
  double m, h, rho, omega, P, cs, alpha, u, zeta;
  double pterm() const { return P * qfac(); }
  double qfac() const { return 1.0 / (omega * rho * rho); }
};

// What the pair adds to a's sums with neighbour b: acceleration, du/dt from pdV and
// viscosity, du/dt from conduction, grad-h gravity acceleration; with unit_mass, per unit m_b.
struct PairResult {
  emden::Vec3 acc, acc_gh;
  double du, du_visc, du_cond, c, cg;
};
PairResult pair(const emden::Kernel& K, const Side& a, const Side& b, bool unit_mass = false) {
  const double dx = a.x.x - b.x.x, dy = a.x.y - b.x.y, dz = a.x.z - b.x.z;
  const double ux = a.v.x - b.v.x, uy = a.v.y - b.v.y, uz = a.v.z - b.v.z;
  const double r = std::sqrt(dx * dx + dy * dy + dz * dz), rinv = 1.0 / r;
  auto F = [&](const Side& s) {
    const double hinv = 1.0 / s.h;
    return r < K.support() * s.h ? I::grad_factor(K.dw(r * hinv), hinv * hinv * hinv * hinv, rinv) : 0.0;
  };
  const double Fa = F(a), Fb = F(b);
  const double vd = ux * dx + uy * dy + uz * dz, w = vd * rinv;
  const double beta = 2.0;
  const double qa = I::visc_q(a.rho, a.alpha, a.cs, beta, w), qb = I::visc_q(b.rho, b.alpha, b.cs, beta, w);
  const double m = unit_mass ? 1.0 : b.m;
  PairResult out;
  out.c = I::accel_coeff(m, a.pterm(), qa, a.qfac(), Fa, b.pterm(), qb, b.qfac(), Fb);
  out.acc = emden::Vec3(-out.c * dx, -out.c * dy, -out.c * dz);
  out.cg = I::grad_h_grav_coeff(m, a.zeta / a.omega, Fa, b.zeta / b.omega, Fb);
  out.acc_gh = emden::Vec3(-out.cg * dx, -out.cg * dy, -out.cg * dz);
  out.du_visc = I::visc_heat_term(m, qa, a.qfac(), vd, Fa);
  out.du = I::pdv_term(m, a.pterm(), vd, Fa) + out.du_visc;
  const double rhobar = I::rho_bar(a.rho, b.rho);
  const double vsig_u = std::sqrt(I::pressure_signal2(a.P, b.P, rhobar));
  out.du_cond = I::conduction_term(m, 1.0, vsig_u, a.u, b.u, Fa, Fb, r, rhobar);
  return out;
}

}  // namespace

// Exchanging i and j: the acceleration per unit neighbour mass, c / m_j, is the same bits
// (so m_i a_i + m_j a_j = 0: momentum), the pair's pdV and viscous du/dt balance its
// kinetic energy change, the conductive du/dt conserves m_i u_i + m_j u_j, and viscosity
// only heats.
TEST(HydroPairTerms, PairConservesMomentumAndEnergyUnderExchange) {
  const emden::Kernel K("cubic");
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> U(0.0, 1.0), S(-1.0, 1.0);
  int approaching = 0, heated = 0;
  for (int n = 0; n < 2000; ++n) {
    Side s[2];
    for (Side& a : s) {
      a.x = emden::Vec3(S(rng), S(rng), S(rng));
      a.v = emden::Vec3(S(rng), S(rng), S(rng));
      a.m = 0.5 + U(rng);
      a.h = 0.6 + U(rng);
      a.rho = 0.5 + U(rng);
      a.omega = 0.8 + 0.4 * U(rng);
      a.P = 0.1 + U(rng);
      a.cs = 0.1 + U(rng);
      a.alpha = U(rng);
      a.u = 0.5 + U(rng);
      a.zeta = S(rng);
    }
    const Side &i = s[0], &j = s[1];
    // per unit neighbour mass: bitwise the same coefficients from either side
    const PairResult pi1 = pair(K, i, j, true), pj1 = pair(K, j, i, true);
    ASSERT_EQ(pi1.c, pj1.c) << n;
    ASSERT_EQ(pi1.cg, pj1.cg) << n;
    for (int k = 0; k < 3; ++k) ASSERT_EQ(pi1.acc[k], -pj1.acc[k]) << n;

    const PairResult pi = pair(K, i, j), pj = pair(K, j, i);
    const double scale = std::abs(i.m * emden::dot(pi.acc, i.v)) + std::abs(j.m * emden::dot(pj.acc, j.v)) +
                         std::abs(i.m * pi.du) + std::abs(j.m * pj.du);
    const double dE = i.m * emden::dot(pi.acc, i.v) + j.m * emden::dot(pj.acc, j.v) + i.m * pi.du + j.m * pj.du;
    EXPECT_LE(std::abs(dE), 1e-14 * scale) << n;
    for (int k = 0; k < 3; ++k)
      EXPECT_LE(std::abs(i.m * pi.acc[k] + j.m * pj.acc[k]), 4e-15 * std::abs(i.m * pi.acc[k])) << n;
    EXPECT_LE(std::abs(i.m * pi.du_cond + j.m * pj.du_cond), 4e-15 * std::abs(i.m * pi.du_cond)) << n;
    EXPECT_GE(pi.du_visc, 0.0);
    EXPECT_GE(pj.du_visc, 0.0);
    const double vd = emden::dot(i.v - j.v, i.x - j.x);
    approaching += vd < 0;
    heated += pi.du_visc > 0;
  }
  EXPECT_GT(approaching, 500);  // (the cases are there)
  EXPECT_GT(heated, 100);
}

// The signal speed is c_i + c_j for receding pairs and grows with the approach speed.
TEST(HydroPairTerms, SignalSpeed) {
  EXPECT_EQ(I::signal_speed(1.0, 2.0, 2.0, 0.5), 3.0);
  EXPECT_EQ(I::signal_speed(1.0, 2.0, 2.0, -0.5), 4.0);
  EXPECT_EQ(I::visc_q(1.0, 1.0, 1.0, 2.0, 0.5), 0.0);
  EXPECT_EQ(I::visc_q(2.0, 1.0, 1.0, 2.0, -0.5), -0.5 * 2.0 * (1.0 + 1.0) * -0.5);
}
