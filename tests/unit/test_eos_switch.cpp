// Equations of state against their formulae, the viscosity switches against the equations of
// Morris & Monaghan (1997) and Cullen & Dehnen (2010), and the h-solver's failure report.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "sph/hydro.hpp"
#include "test_setups.hpp"

using namespace emden;

namespace {

EquationOfState make_eos(EosType t) {
  EquationOfState e;
  e.type = t;
  e.gamma = 5.0 / 3.0;
  e.K = 2.0;
  e.cs_iso = 0.3;
  e.rho_crit = 4.0;
  e.gamma_hi = 1.4;
  return e;
}

// du/drho = P / rho^2 by a central difference: u(rho) is the energy-conserving integral.
double dudrho_fd(const EquationOfState& e, double rho) {
  const double d = 1e-5 * rho;
  return (e.internal_energy(rho + d, 0.0) - e.internal_energy(rho - d, 0.0)) / (2 * d);
}
double dPdrho_fd(const EquationOfState& e, double rho) {
  const double d = 1e-5 * rho;
  return (e.pressure(rho + d, 0.0) - e.pressure(rho - d, 0.0)) / (2 * d);
}

// n particles in a Gaussian blob (sigma 0.3) about the origin, ids 1..n.
Particles gaussian_blob(int n, unsigned seed, double mass, double u, double h) {
  return emden_test::seeded_particles(n, seed, 0, 1, [&](Particles& p, int i, emden_test::Draws& d) {
    p.pos[i] = Vec3(0.3 * d.g(), 0.3 * d.g(), 0.3 * d.g());
    p.mass[i] = mass;
    p.u[i] = u;
    p.h[i] = h;
  });
}

}  // namespace

TEST(Eos, IdealGas) {
  EquationOfState e = make_eos(EosType::Ideal);
  EXPECT_TRUE(e.evolves_u());
  // P = (gamma - 1) rho u, c = sqrt(gamma (gamma - 1) u); numbers worked by hand.
  EXPECT_DOUBLE_EQ(e.pressure(3.0, 1.5), 3.0);
  EXPECT_DOUBLE_EQ(e.sound_speed(3.0, 1.5), std::sqrt(5.0 / 3.0));
  EXPECT_DOUBLE_EQ(e.internal_energy(3.0, 1.5), 1.5);  // u is evolved, returned unchanged
}

TEST(Eos, Isothermal) {
  EquationOfState e = make_eos(EosType::Isothermal);
  EXPECT_FALSE(e.evolves_u());
  for (double rho : {0.01, 0.5, 1.0, 7.0}) {
    EXPECT_DOUBLE_EQ(e.pressure(rho, 123.0), 0.09 * rho);  // P = c_s^2 rho, independent of u
    EXPECT_DOUBLE_EQ(e.sound_speed(rho, 123.0), 0.3);
    EXPECT_NEAR(e.internal_energy(rho, 123.0), 0.09 * std::log(rho), 1e-15);  // rho_ref = 1
    EXPECT_NEAR(dudrho_fd(e, rho), e.pressure(rho, 0) / (rho * rho), 1e-8 * e.pressure(rho, 0) / (rho * rho));
  }
}

TEST(Eos, Polytropic) {
  EquationOfState e = make_eos(EosType::Polytropic);
  EXPECT_FALSE(e.evolves_u());
  // K = 2, gamma = 5/3, rho = 8: P = 2 * 8^(5/3) = 64, c^2 = gamma P / rho = 40/3,
  // u = P / ((gamma - 1) rho) = 12.
  EXPECT_NEAR(e.pressure(8.0, 0.0), 64.0, 1e-12);
  EXPECT_NEAR(e.sound_speed(8.0, 0.0), std::sqrt(40.0 / 3.0), 1e-12);
  EXPECT_NEAR(e.internal_energy(8.0, 0.0), 12.0, 1e-12);
  EXPECT_NEAR(e.pressure(0.125, 0.0), 2.0 / 32.0, 1e-15);
  for (double rho : {0.01, 0.5, 3.0}) {
    EXPECT_NEAR(dudrho_fd(e, rho), e.pressure(rho, 0) / (rho * rho), 1e-7 * e.pressure(rho, 0) / (rho * rho));
    EXPECT_NEAR(e.sound_speed(rho, 0), std::sqrt(dPdrho_fd(e, rho)), 1e-8 * e.sound_speed(rho, 0));
  }
}

TEST(Eos, Barotropic) {
  EquationOfState e = make_eos(EosType::Barotropic);
  EXPECT_FALSE(e.evolves_u());
  // P = c_s^2 rho (1 + (rho/rho_crit)^(gamma_hi - 1)): at rho_crit it is twice the isothermal.
  EXPECT_NEAR(e.pressure(4.0, 0.0), 2 * 0.09 * 4.0, 1e-14);
  // rho = 4 * 2^(1/0.4): (rho/rho_crit)^0.4 = 2.
  const double rho2 = 4.0 * std::pow(2.0, 2.5);
  EXPECT_NEAR(e.pressure(rho2, 0.0), 3 * 0.09 * rho2, 1e-12 * rho2);
  // Far below rho_crit it is isothermal.
  EXPECT_NEAR(e.pressure(4e-10, 0.0) / 4e-10, 0.09, 2e-5);  // (1e-10)^0.4 = 1e-4
  // u = c_s^2 [ln rho + ((rho/rho_crit)^(gamma_hi-1) - 1)/(gamma_hi-1)]
  EXPECT_NEAR(e.internal_energy(4.0, 99.0), 0.09 * std::log(4.0), 1e-14);
  EXPECT_NEAR(e.internal_energy(rho2, 99.0), 0.09 * (std::log(rho2) + 1.0 / 0.4), 1e-13);
  for (double rho : {0.01, 1.0, 4.0, 50.0}) {
    const double pr2 = e.pressure(rho, 0) / (rho * rho);
    EXPECT_NEAR(dudrho_fd(e, rho), pr2, 1e-7 * pr2) << rho;
    EXPECT_NEAR(e.sound_speed(rho, 0), std::sqrt(dPdrho_fd(e, rho)), 1e-8 * e.sound_speed(rho, 0)) << rho;
  }
  // gamma_hi -> 1 (limit of the formula): P = 2 c_s^2 rho, u = c_s^2 (ln rho + ln(rho/rho_crit)).
  e.gamma_hi = 1.0;
  EXPECT_NEAR(e.internal_energy(2.0, 0.0), 0.09 * (std::log(2.0) + std::log(0.5)), 1e-15);
  EXPECT_NEAR(dudrho_fd(e, 2.0), e.pressure(2.0, 0) / 4.0, 1e-8);
}

// Hydro::density sets u, P and c from rho for the equations of state that do not evolve u.
TEST(Eos, DensitySetsUFromRhoForNonEvolvingEos) {
  for (EosType t : {EosType::Isothermal, EosType::Polytropic, EosType::Barotropic}) {
    EquationOfState e = make_eos(t);
    Kernel K("cubic");
    HydroSettings hs;
    hs.hfact = 1.2;
    Hydro hydro(K, e, hs);
    Particles p = gaussian_blob(500, 3, 0.01, 77.0, 0.1);  // u: a stale value that must be replaced
    Box open;
    Octree tree;
    tree.build(p, open, K.support());
    hydro.density(p, tree, 0.0);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double rho = p.rho[i];
      double u_expected = 0, P_expected = 0;
      if (t == EosType::Isothermal) u_expected = 0.09 * std::log(rho), P_expected = 0.09 * rho;
      if (t == EosType::Polytropic) P_expected = 2.0 * std::pow(rho, 5.0 / 3.0), u_expected = 1.5 * P_expected / rho;
      if (t == EosType::Barotropic) {
        const double x = std::pow(rho / 4.0, 0.4);
        P_expected = 0.09 * rho * (1 + x);
        u_expected = 0.09 * (std::log(rho) + (x - 1) / 0.4);
      }
      ASSERT_NEAR(p.u[i], u_expected, 1e-12 * (1 + std::abs(u_expected))) << static_cast<int>(t) << " " << i;
      ASSERT_NEAR(p.pressure[i], P_expected, 1e-12 * P_expected) << static_cast<int>(t) << " " << i;
    }
  }
}

// ---------------------------------------------------------------- switches
namespace {
Particles switch_particles() {
  Particles p;
  p.resize(4);
  for (std::size_t i = 0; i < 4; ++i) {
    p.h[i] = 0.05 * (1 + i);
    p.cs[i] = 0.7 + 0.1 * i;
    p.alpha[i] = 0.4;
    p.id[i] = i + 1;
  }
  p.divv = {-2.0, 2.0, -0.5, 0.0};       // compression, expansion, compression, none
  p.curlv = {0.0, 0.0, 1.5, 0.0};        // particle 2 also shears
  p.ddivv_dt = {-300.0, 30.0, -30.0, 0.0};  // becoming convergent / divergent
  return p;
}
HydroSettings switch_settings(ViscositySwitch sw) {
  HydroSettings s;
  s.viscosity_switch = sw;
  s.alpha = 0.8;
  s.alpha_min = 0.05;
  s.alpha_max = 1.5;
  s.decay = 0.2;
  return s;
}
// One switch's Hydro on the four particles above (the Hydro holds K and e by reference).
struct SwitchRig {
  explicit SwitchRig(ViscositySwitch sw) : hydro(K, e, switch_settings(sw)) {}
  // The particles after one update by dt.
  Particles updated(double dt) {
    Particles p = switch_particles();
    hydro.update_viscosity_switch(p, dt);
    return p;
  }
  Kernel K;
  EquationOfState e;
  Hydro hydro;
};
}  // namespace

TEST(ViscositySwitch, NoneHoldsAlphaFixed) {
  Particles p = SwitchRig(ViscositySwitch::None).updated(0.01);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(p.alpha[i], 0.8);
    EXPECT_EQ(p.dalpha_dt[i], 0.0);
  }
}

// Morris & Monaghan (1997, eq. 6 with S = max(-div v, 0) (alpha_max - alpha)):
//   d alpha/dt = -(alpha - alpha_min) / tau + max(-div v, 0) (alpha_max - alpha),
//   tau = h / (l c)   (l = viscosity.decay).
TEST(ViscositySwitch, MorrisMonaghanRate) {
  Particles p = SwitchRig(ViscositySwitch::MorrisMonaghan).updated(0.01);
  const double decay0 = -(0.4 - 0.05) * 0.2 * 0.7 / 0.05;           // -0.98 * ... by hand
  EXPECT_NEAR(p.dalpha_dt[0], decay0 + 2.0 * (1.5 - 0.4), 1e-12);   // compression: rises
  EXPECT_NEAR(p.dalpha_dt[1], -(0.4 - 0.05) * 0.2 * 0.8 / 0.10, 1e-12);  // expansion: decays only
  EXPECT_NEAR(p.dalpha_dt[2], -(0.4 - 0.05) * 0.2 * 0.9 / 0.15 + 0.5 * 1.1, 1e-12);
  EXPECT_NEAR(p.dalpha_dt[3], -(0.4 - 0.05) * 0.2 * 1.0 / 0.20, 1e-12);
  EXPECT_GT(p.dalpha_dt[0], 0.0);
  EXPECT_LT(p.dalpha_dt[1], 0.0);
}

// Cullen & Dehnen (2010, eqs. 13-16): A = xi max(-d(div v)/dt, 0),
// xi = (div v)^2 / ((div v)^2 + |curl v|^2), alpha_loc = alpha_max h^2 A / (c^2 + h^2 A)
// (at least alpha_min); alpha jumps up to alpha_loc, else decays towards it as
// alpha_loc + (alpha - alpha_loc) exp(-dt / tau), tau = h / (l c).
TEST(ViscositySwitch, CullenDehnenRiseAndDecay) {
  SwitchRig rig(ViscositySwitch::CullenDehnen);
  const double dt = 0.01;
  Particles p = rig.updated(dt);
  // particle 0: xi = 1, A = 300, h^2 A = 0.75, alpha_loc = 1.5 * 0.75 / (0.49 + 0.75) > 0.4
  const double loc0 = 1.5 * 0.75 / (0.49 + 0.75);
  EXPECT_NEAR(p.alpha[0], loc0, 1e-14);
  // particle 1: diverging, A = 0: decays from 0.4 towards alpha_min on tau = h / (l c)
  const double tau1 = 0.10 / (0.2 * 0.8);
  EXPECT_NEAR(p.alpha[1], 0.05 + 0.35 * std::exp(-dt / tau1), 1e-14);
  // particle 2: shear weight xi = 0.25 / (0.25 + 2.25) = 0.1, A = 3, h^2 A = 0.0675
  const double loc2 = 1.5 * 0.0675 / (0.81 + 0.0675);
  ASSERT_LT(loc2, 0.4);
  const double tau2 = 0.15 / (0.2 * 0.9);
  EXPECT_NEAR(p.alpha[2], loc2 + (0.4 - loc2) * std::exp(-dt / tau2), 1e-14);
  const double tau3 = 0.20 / (0.2 * 1.0);
  EXPECT_NEAR(p.alpha[3], 0.05 + 0.35 * std::exp(-dt / tau3), 1e-14);
  // Many steps without a source: e-folding time tau exactly (alpha - alpha_min halves in tau ln 2).
  Particles q = switch_particles();
  q.ddivv_dt.assign(4, 0.0);
  const int steps = 50;
  for (int k = 0; k < steps; ++k) rig.hydro.update_viscosity_switch(q, dt);
  for (std::size_t i = 0; i < 4; ++i) {
    const double tau = q.h[i] / (0.2 * q.cs[i]);
    EXPECT_NEAR((q.alpha[i] - 0.05) / 0.35, std::exp(-steps * dt / tau), 1e-12) << i;
  }
}

// ---------------------------------------------------------------- h solver failure report
TEST(Hydro, UnconvergedParticlesAreReported) {
  Kernel K("cubic");
  EquationOfState e;
  e.gamma = 5.0 / 3.0;
  Particles base = gaussian_blob(400, 9, 1.0 / 400, 1.0, 0.5);  // h far from the answer
  for (std::size_t i = 0; i < base.size(); ++i) base.id[i] = 1000 + 3 * i;
  // One density solve of a copy of base with the given tolerance and iteration limit.
  auto solve = [&](Particles& p, const HydroSettings& hs) {
    Hydro hydro(K, e, hs);
    p = base;
    Octree tree;
    tree.build(p, Box(), K.support());
    return hydro.density(p, tree, 0.0);
  };
  {  // converges with the defaults
    HydroSettings hs;
    hs.h_tolerance = 1e-6;
    Particles p;
    const DensityStats st = solve(p, hs);
    EXPECT_EQ(st.unconverged, 0);
    EXPECT_TRUE(st.unconverged_ids.empty());
    EXPECT_LE(st.max_iterations, hs.h_max_iterations);
  }
  {  // one evaluation allowed: nearly every particle is reported, IDs in particle order
    HydroSettings hs;
    hs.h_tolerance = 1e-6;
    hs.h_max_iterations = 1;
    Particles p;
    const DensityStats st = solve(p, hs);
    EXPECT_GT(st.unconverged, 350);
    EXPECT_EQ(st.max_iterations, 1);
    ASSERT_EQ(st.unconverged_ids.size(), 5u);
    // The first five unconverged in particle order: recompute which they are.
    std::vector<std::uint64_t> expect;
    for (std::size_t i = 0; i < p.size() && expect.size() < 5; ++i) {
      const double h_eq = hs.hfact * std::cbrt(p.mass[i] / p.rho[i]);
      if (std::abs(p.h[i] / h_eq - 1.0) > 1e-6) expect.push_back(p.id[i]);
    }
    EXPECT_EQ(st.unconverged_ids, expect);
  }
  {  // an impossible tolerance: every particle, after exactly h_max_iterations evaluations
    HydroSettings hs;
    hs.h_tolerance = 0.0;
    hs.h_max_iterations = 12;
    Particles p;
    const DensityStats st = solve(p, hs);
    EXPECT_EQ(st.unconverged, static_cast<std::int64_t>(p.size()));
    EXPECT_EQ(st.iterations, 12 * static_cast<std::int64_t>(p.size()));
    ASSERT_EQ(st.unconverged_ids.size(), 5u);
    for (int k = 0; k < 5; ++k) EXPECT_EQ(st.unconverged_ids[k], p.id[k]);
  }
}
