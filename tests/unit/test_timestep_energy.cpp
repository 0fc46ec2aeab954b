// Whole-run physics through the public API: the time step against hand-computed criteria,
// energy conservation of the non-evolving equations of state, gravity against a direct sum
// written here (force and potential separately), dE/dt = 0 with adaptive softening from a
// finite difference of an independently summed potential energy, the relative opening
// criterion inside a run, and each viscosity switch in a shock tube.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <vector>

#include "gravity/gravity.hpp"
#include "ics/initial_conditions.hpp"
#include "integrate/simulation.hpp"
#include "sph/hydro.hpp"
#include "test_setups.hpp"

using namespace emden;

namespace {

using emden_test::evrard_params;
using emden_test::stir;

Params box_params() { return emden_test::turbulent_box_params(1000); }

}  // namespace

// dt = min_i min(C h_i / vsig_i, f sqrt(h_i / |a_i|), f_u u_i / |du_i/dt| (du/dt < 0)), dt_max
// (docs/physics.md, "Time steps"), computed here from the particle arrays for four settings in
// which a different criterion decides.
TEST(TimeStep, MatchesHandComputedCriteria) {
  struct Setting {
    double C, f, fe, dt_max;
    int expect;  // which criterion must decide: 0 Courant, 1 force, 2 energy, 3 dt_max
  };
  const Setting settings[] = {{0.3, 10.0, 0.0, 0.0, 0}, {10.0, 0.02, 0.0, 0.0, 1},
                              {10.0, 10.0, 1e-4, 0.0, 2}, {0.3, 0.25, 0.0, 1e-6, 3}};
  for (const Setting& st : settings) {
    Params params = box_params();
    params.set("time.courant", st.C);
    params.set("time.force_factor", st.f);
    params.set("time.energy_factor", st.fe);
    params.set("time.dt_max", st.dt_max);
    Simulation sim(params);
    InitialConditions ic = make_initial_conditions(params);
    stir(ic.particles, 4, 1.0);
    sim.start(std::move(ic));
    sim.step(sim.timestep());  // a state with shocks and cooling particles
    const Particles& p = sim.particles();
    double crit[4] = {INFINITY, INFINITY, INFINITY, st.dt_max > 0 ? st.dt_max : INFINITY};
    for (std::size_t i = 0; i < p.size(); ++i) {
      crit[0] = std::min(crit[0], st.C * p.h[i] / p.vsig_max[i]);
      const double a = std::sqrt(p.acc[i].x * p.acc[i].x + p.acc[i].y * p.acc[i].y + p.acc[i].z * p.acc[i].z);
      if (a > 0) crit[1] = std::min(crit[1], st.f * std::sqrt(p.h[i] / a));
      if (st.fe > 0 && p.dudt[i] < 0) crit[2] = std::min(crit[2], st.fe * p.u[i] / -p.dudt[i]);
    }
    const double expected = std::min(std::min(crit[0], crit[1]), std::min(crit[2], crit[3]));
    EXPECT_EQ(expected, crit[st.expect]) << "setting " << st.expect << " does not isolate its criterion";
    EXPECT_NEAR(sim.timestep(), expected, 1e-14 * expected) << "setting " << st.expect;
  }
}

// The time step of a uniform gas at rest: every pair has v_sig = c_i + c_j = 2c and a = 0,
// so dt = C h / (2 c) with c = sqrt(gamma P / rho) known by hand.
TEST(TimeStep, GasAtRestIsCourantLimitedByTheSoundSpeed) {
  Params params = box_params();
  params.set("ic.lattice", std::string("cubic"));
  params.set("ic.particles", std::int64_t(512));
  params.set("time.courant", 0.25);
  Simulation sim(params);
  sim.start(make_initial_conditions(params));
  const Particles& p = sim.particles();
  const double c = std::sqrt(5.0 / 3.0 * 1.0 / 1.0);  // P = 1, rho = 1
  double hmin = INFINITY;
  for (std::size_t i = 0; i < p.size(); ++i) hmin = std::min(hmin, p.h[i]);
  // a cubic lattice of spacing 1/8 at rho = 1: h = hfact / 8 (the lattice density is 1 to 1e-3)
  EXPECT_NEAR(hmin, 1.2 / 8, 2e-3);
  EXPECT_NEAR(sim.timestep(), 0.25 * hmin / (2 * c), 1e-3 * sim.timestep());
}

// For the equations of state that do not evolve u, u = int P/rho^2 drho makes
// E_kin + E_therm + E_pot the conserved energy: in a collapsing, stirred cloud the thermal
// term must change by much more than the total does.  Without viscosity: a non-evolving gas
// cannot take up the viscous heating, which is lost from E_tot by design.
TEST(EosEnergy, BarotropicPolytropicIsothermalConserveTotalEnergy) {
  for (const char* eos : {"barotropic", "polytropic", "isothermal"}) {
    Params params;
    params.set("ic.generator", std::string("turbulent_cloud"));
    params.set("ic.particles", std::int64_t(1500));
    params.set("ic.turb_grid", std::int64_t(16));
    params.set("ic.virial_ratio", 0.5);
    params.set("eos.type", std::string(eos));
    params.set("eos.cs", 0.3);
    params.set("eos.rho_crit", 0.2);  // the mean cloud density is 0.24: both regimes
    params.set("eos.gamma_hi", 5.0 / 3.0);
    params.set("eos.gamma", 5.0 / 3.0);
    params.set("eos.K", 0.3);
    params.set("gravity.enabled", true);
    params.set("gravity.solver", std::string("direct"));
    params.set("conductivity.signal", std::string("velocity"));
    params.set("time.courant", 0.2);
    params.set("viscosity.switch", std::string("none"));
    params.set("viscosity.alpha", 0.0);
    params.set("viscosity.beta", 0.0);
    Simulation sim(params);
    sim.start(make_initial_conditions(params));
    const Energies e0 = sim.energies();
    double worst = 0, dtherm = 0;
    for (int s = 0; s < 40; ++s) {
      sim.step(sim.timestep());
      const Energies e = sim.energies();
      worst = std::max(worst, std::abs(e.tot - e0.tot));
      dtherm = std::max(dtherm, std::abs(e.therm - e0.therm));
    }
    SCOPED_TRACE(eos);
    std::printf("  %-10s max |E_tot - E_tot(0)| / |E_pot| = %.2e, max |dE_therm| / |E_pot| = %.2e\n", eos,
                worst / std::abs(e0.pot), dtherm / std::abs(e0.pot));
    // Leapfrog at C = 0.2 over 40 steps: second order, a few 1e-4 of |E_pot|.
    EXPECT_LT(worst, 2e-3 * std::abs(e0.pot));
    EXPECT_GT(dtherm, 20 * worst) << "E_therm does not follow the pdV work";
  }
}

namespace {

// Direct sums written here: phi_i = -G sum_{j != i} m_j 1/2 [Phi(r/h_i)/h_i + Phi(r/h_j)/h_j],
// a_i = -G sum_j m_j 1/2 [F(r/h_i)/h_i^2 + F(r/h_j)/h_j^2] rhat_ij  (Price & Monaghan 2007),
// with the kernel's Phi and F = M(q)/q^2 (test_kernel.cpp checks them by quadrature).
double own_potential_energy(const Particles& p, const Kernel& K, double eps_fixed) {
  double E = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      const double r = norm(p.pos[i] - p.pos[j]);
      const double hi = eps_fixed > 0 ? eps_fixed : p.h[i], hj = eps_fixed > 0 ? eps_fixed : p.h[j];
      E -= p.mass[i] * p.mass[j] * 0.5 * (K.pot(r / hi) / hi + K.pot(r / hj) / hj);
    }
  return E;
}

void own_gravity(const Particles& p, const Kernel& K, double eps_fixed, std::vector<Vec3>& acc,
                 std::vector<double>& pot) {
  const std::size_t n = p.size();
  acc.assign(n, Vec3());
  pot.assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const Vec3 d = p.pos[i] - p.pos[j];
      const double r = norm(d);
      const double hi = eps_fixed > 0 ? eps_fixed : p.h[i], hj = eps_fixed > 0 ? eps_fixed : p.h[j];
      pot[i] -= p.mass[j] * 0.5 * (K.pot(r / hi) / hi + K.pot(r / hj) / hj);
      acc[i] -= (p.mass[j] * 0.5 * (K.force(r / hi) / (hi * hi) + K.force(r / hj) / (hj * hj)) / r) * d;
    }
}

Particles plummer_like(int n, unsigned seed) {
  return emden_test::seeded_particles(n, seed, -1, 1, [n](Particles& p, int i, emden_test::Draws& d) {
    const double s = i % 4 == 0 ? 0.05 : 0.3;
    p.pos[i] = Vec3(s * d.g(), s * d.g(), s * d.g());
    p.vel[i] = Vec3(d.u(), d.u(), d.u());
    p.mass[i] = (1.0 + 0.5 * d.u()) / n;
    p.u[i] = 0.5 + 0.3 * d.u();
    p.h[i] = 0.1;
    p.alpha[i] = 0.5;
  });
}

}  // namespace

// Gravity::compute_direct and the tree against the sums above, potential and force each, for
// adaptive (eps = h) and fixed softening and every kernel; and the code's force is minus the
// gradient of the independently summed potential energy (central differences, fixed h).
TEST(GravityReference, ForceAndPotentialFromSeparateCode) {
  for (const std::string& kname : Kernel::names()) {
    for (double eps : {0.0, 0.04}) {
      Kernel K(kname);
      Particles p = plummer_like(400, 3);
      for (std::size_t i = 0; i < p.size(); ++i) p.h[i] = 0.02 + 0.1 * std::abs(p.pos[i].x);
      GravitySettings gs;
      gs.softening = eps;
      gs.theta = 0.3;
      Gravity grav(K, gs);
      Box open;
      Octree tree;
      tree.build(p, open, K.support());
      std::vector<Vec3> acc;
      std::vector<double> pot;
      own_gravity(p, K, eps, acc, pot);
      SCOPED_TRACE(kname + (eps > 0 ? " fixed softening" : " adaptive softening"));
      grav.compute_direct(p);
      double amax = 0;
      for (std::size_t i = 0; i < p.size(); ++i) amax = std::max(amax, norm(acc[i]));
      for (std::size_t i = 0; i < p.size(); ++i) {
        ASSERT_NEAR(p.potential[i], pot[i], 1e-12 * std::abs(pot[i])) << i;
        ASSERT_LT(norm(p.acc_grav[i] - acc[i]), 1e-12 * norm(acc[i]) + 1e-14 * amax) << i;
      }
      grav.compute(p, tree);
      // Quadrupole tree at theta = 0.3: the first neglected (octupole) term of a node at the
      // opening limit is ~theta^4 = 8e-3 of its monopole (an upper bound on the relative error).
      for (std::size_t i = 0; i < p.size(); ++i) {
        ASSERT_LT(std::abs(p.potential[i] - pot[i]), 8e-3 * std::abs(pot[i])) << i;
        ASSERT_LT(norm(p.acc_grav[i] - acc[i]), 8e-3 * norm(acc[i]) + 1e-6 * amax) << i;
      }
      // m_i a_i = -dE_pot/dx_i by central differences of own_potential_energy (h fixed).
      grav.compute_direct(p);
      for (std::size_t i = 0; i < p.size(); i += 37) {
        Vec3 grad;
        for (int k = 0; k < 3; ++k) {
          Particles q = p;
          const double dx = 1e-6;
          q.pos[i][k] += dx;
          const double ep = own_potential_energy(q, K, eps);
          q.pos[i][k] -= 2 * dx;
          const double em = own_potential_energy(q, K, eps);
          grad[k] = (ep - em) / (2 * dx);
        }
        EXPECT_LT(norm(p.mass[i] * p.acc_grav[i] + grad), 1e-6 * p.mass[i] * norm(p.acc_grav[i])) << i;
      }
    }
  }
}

// With adaptive softening the softening lengths follow h(x), so E_pot depends on the
// positions also through h: the grad-h gravity term (zeta, Price & Monaghan 2007 eq. 37)
// makes dE/dt = sum m (v.a + du/dt) + dE_pot/dt vanish.  dE_pot/dt is the central difference
// of own_potential_energy along the velocities with h re-solved at the moved positions.
TEST(GravityReference, AdaptiveSofteningConservesEnergyWithZeta) {
  for (const std::string& kname : {std::string("cubic"), std::string("quintic"), std::string("wendland_c4")}) {
    Kernel K(kname);
    EquationOfState eos;
    eos.gamma = 5.0 / 3.0;
    HydroSettings hs;
    hs.hfact = K.default_hfact();
    hs.h_tolerance = 1e-13;
    hs.h_max_iterations = 200;
    hs.gravity_grad_h = true;
    hs.viscosity_switch = ViscositySwitch::None;
    hs.G = 1.0;
    Hydro hydro(K, eos, hs);
    GravitySettings gs;
    gs.direct = true;
    Gravity grav(K, gs);
    Box open;
    auto solve_h = [&](Particles& q) {
      Octree t;
      t.build(q, open, K.support());
      const DensityStats st = hydro.density(q, t, 0.0);
      EXPECT_EQ(st.unconverged, 0);
      return t;
    };
    Particles p = plummer_like(500, 11);
    Octree tree = solve_h(p);
    grav.compute_direct(p);
    hydro.forces(p, tree);
    double dEdt_code = 0, power_grav = 0, power_zeta = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      dEdt_code += p.mass[i] * (dot(p.vel[i], p.acc[i]) + p.dudt[i]);
      power_grav += p.mass[i] * std::abs(dot(p.vel[i], p.acc_grav[i]));
    }
    // The zeta term alone: the same forces without it.
    {
      HydroSettings h0 = hs;
      h0.gravity_grad_h = false;
      Hydro no_zeta(K, eos, h0);
      Particles q = p;
      Octree t = solve_h(q);
      grav.compute_direct(q);
      no_zeta.forces(q, t);
      double dE0 = 0;
      for (std::size_t i = 0; i < q.size(); ++i) dE0 += q.mass[i] * (dot(q.vel[i], q.acc[i]) + q.dudt[i]);
      power_zeta = std::abs(dEdt_code - dE0);
    }
    const double ds = 1e-5;
    Particles qp = p, qm = p;
    for (std::size_t i = 0; i < p.size(); ++i) qp.pos[i] += ds * p.vel[i], qm.pos[i] -= ds * p.vel[i];
    solve_h(qp);
    solve_h(qm);
    const double dEpot_dt = (own_potential_energy(qp, K, 0.0) - own_potential_energy(qm, K, 0.0)) / (2 * ds);
    SCOPED_TRACE(kname);
    std::printf("  %-12s zeta power / gravity power %.2e, |dE/dt| / zeta power %.2e\n", kname.c_str(),
                power_zeta / power_grav, std::abs(dEdt_code + dEpot_dt) / power_zeta);
    // The zeta power is a visible part of the gravitational power, so leaving it out shows.
    EXPECT_GT(power_zeta, 1e-3 * power_grav);
    EXPECT_LT(std::abs(dEdt_code + dEpot_dt), 1e-4 * power_zeta);  // measured 3e-7 (FD error)
  }
}

// The relative opening criterion (GADGET-2 style, gravity.criterion = "relative") inside a
// whole run: after a few steps (so every |a_old| exists) the gravity the run computed agrees
// with a direct summation written here to the requested tolerance.  A fixed softening keeps
// the grad-h term out of acc_grav, so the run's acc_grav is the tree's alone.
TEST(GravityReference, RelativeCriterionInsideARun) {
  Params params = evrard_params(2000);
  params.set("gravity.criterion", std::string("relative"));
  params.set("gravity.error_tolerance", 0.002);
  params.set("gravity.softening", 0.02);
  params.set("conductivity.signal", std::string("velocity"));
  Simulation sim(params);
  sim.start(make_initial_conditions(params));
  for (int s = 0; s < 4; ++s) sim.step(sim.timestep());
  const Particles& p = sim.particles();
  std::vector<Vec3> acc;
  std::vector<double> pot;
  own_gravity(p, Kernel("cubic"), 0.02, acc, pot);
  std::vector<double> err(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) err[i] = norm(p.acc_grav[i] - acc[i]) / norm(acc[i]);
  std::sort(err.begin(), err.end());
  std::printf("  relative criterion: median %.2e max %.2e\n", err[err.size() / 2], err.back());
  // Each accepted node errs by at most about tol |a_old|; errors of different nodes partly
  // cancel: the median must be below tol, the worst below 10 tol.
  EXPECT_LT(err[err.size() / 2], 0.002);
  EXPECT_LT(err.back(), 0.02);
  // A direct sum agrees with this one to round-off, ~1e-13 at N = 2000; the tree's
  // truncation error is orders of magnitude above it (the run used the tree).
  EXPECT_GT(err[err.size() / 2], 1e-10);
}

// ---------------------------------------------------------------- switches in a shock tube
namespace {

struct TubeResult {
  double alpha_front_max = 0;      // largest alpha within 2 h of the exact shock position
  double alpha_ahead_max = 0;      // largest alpha well ahead of the shock (unshocked gas)
  double decay_ratio = 0;          // measured / predicted e-folding rate behind the shock
  int decay_samples = 0;
  double alpha_all_min = 1e300, alpha_all_max = 0;
};

// Colliding-flow shock tube (the sod generator with both states rho = 1, P = 1 and
// v = +1 / -1, spacing 1/32, gamma = 1.4): two shocks run out from x = 0 and leave hot gas
// at rest between them, shocked at once and then free of any source, where alpha must decay
// on the switch's time scale.  Exact shock speed for gas of sound speed c running at u into
// gas at rest:  w = (gamma - 3)/4 u + sqrt(((gamma + 1)/4 u)^2 + c^2)  = 0.9266.
TubeResult run_tube(const std::string& sw, bool balsara, double decay) {
  Params params;
  params.set("ic.generator", std::string("sod"));
  params.set("ic.spacing", 1.0 / 32);
  params.set("ic.cross_section", std::int64_t(8));
  params.set("ic.rho_right", 1.0);
  params.set("ic.p_right", 1.0);
  params.set("ic.v_left", 1.0);
  params.set("ic.v_right", -1.0);
  params.set("eos.gamma", 1.4);
  params.set("viscosity.switch", sw);
  params.set("viscosity.balsara", balsara);
  params.set("viscosity.alpha", sw == "none" ? 1.0 : 0.05);
  params.set("viscosity.alpha_min", 0.05);
  params.set("viscosity.alpha_max", 1.0);
  params.set("viscosity.decay", decay);
  const double t_end = 0.12;
  params.set("time.end", t_end);
  Simulation sim(params);
  sim.start(make_initial_conditions(params));
  // alpha of every particle at t1 = t_end - 0.04 and its peak before then.
  std::map<std::uint64_t, double> peak, t_peak, alpha1;
  const double t1 = t_end - 0.04;
  double t1_actual = -1;
  while (sim.time() < t_end - 1e-12) {
    sim.step(std::min(sim.timestep(), t_end - sim.time()));
    const Particles& p = sim.particles();
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.alpha[i] > peak[p.id[i]]) peak[p.id[i]] = p.alpha[i], t_peak[p.id[i]] = sim.time();
    }
    if (t1_actual < 0 && sim.time() >= t1) {
      t1_actual = sim.time();
      for (std::size_t i = 0; i < p.size(); ++i) alpha1[p.id[i]] = p.alpha[i];
    }
  }
  const Particles& p = sim.particles();
  const double c = std::sqrt(1.4), w = (1.4 - 3) / 4 + std::sqrt(0.36 + c * c);
  const double xs = w * t_end;
  TubeResult r;
  std::vector<double> ratios;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double x = std::abs(p.pos[i].x), a = p.alpha[i];
    r.alpha_all_min = std::min(r.alpha_all_min, a);
    r.alpha_all_max = std::max(r.alpha_all_max, a);
    if (std::abs(x - xs) < 2 * p.h[i]) r.alpha_front_max = std::max(r.alpha_front_max, a);
    if (x > xs + 3 * p.h[i] && x < 0.6) r.alpha_ahead_max = std::max(r.alpha_ahead_max, a);
    // Gas shocked (peak alpha well above alpha_min) before t1 - 0.01 and now well behind the
    // shock: from t1 to t_end alpha decays on tau = h / (l c), alpha - alpha_min ~ exp(-t/tau).
    const double pk = peak[p.id[i]], a1 = alpha1[p.id[i]], dt = t_end - t1_actual;
    if (x < xs - 3 * p.h[i] && pk - 0.05 > 0.15 && t_peak[p.id[i]] < t1 - 0.01 && a - 0.05 > 1e-6) {
      const double measured = -std::log((a - 0.05) / (a1 - 0.05)) / dt;
      const double predicted = decay * p.cs[i] / p.h[i];
      ratios.push_back(measured / predicted);
    }
  }
  std::sort(ratios.begin(), ratios.end());
  r.decay_samples = static_cast<int>(ratios.size());
  if (!ratios.empty())
    std::printf("  %s%s: alpha at the shock %.3f, ahead %.4f, decay rate / (l c/h) %.3f (%zu particles)\n",
                sw.c_str(), balsara ? "+balsara" : "", r.alpha_front_max, r.alpha_ahead_max,
                ratios[ratios.size() / 2], ratios.size());
  if (!ratios.empty()) r.decay_ratio = ratios[ratios.size() / 2];
  return r;
}

// A switch at work: alpha well above alpha_min at the shock and at alpha_min ahead of it.
void expect_rises_in_the_shock(const TubeResult& r) {
  EXPECT_GT(r.alpha_front_max, 0.2);
  EXPECT_LT(r.alpha_ahead_max, 0.06);
}

// ... and behind it alpha decays at half to twice the predicted rate, over enough particles.
void expect_rises_and_decays(const TubeResult& r) {
  expect_rises_in_the_shock(r);
  ASSERT_GT(r.decay_samples, 20);
  EXPECT_GT(r.decay_ratio, 0.5);
  EXPECT_LT(r.decay_ratio, 2.0);
}

}  // namespace

TEST(SwitchShockTube, NoneKeepsAlphaFixed) {
  const TubeResult r = run_tube("none", false, 0.3);
  EXPECT_EQ(r.alpha_all_min, 1.0);
  EXPECT_EQ(r.alpha_all_max, 1.0);
}

TEST(SwitchShockTube, MorrisMonaghanRisesInTheShockAndDecaysBehindIt) {
  expect_rises_and_decays(run_tube("morris_monaghan", false, 0.3));
}

TEST(SwitchShockTube, CullenDehnenRisesInTheShockAndDecaysBehindIt) {
  expect_rises_and_decays(run_tube("cullen_dehnen", false, 0.3));
}

TEST(SwitchShockTube, CullenDehnenWithBalsaraRisesInTheShock) {
  // A 1D shock has no curl: the Balsara limiter leaves alpha alone (alpha is the switch's;
  // the limiter acts in the force), so the switch behaves as without it.
  expect_rises_in_the_shock(run_tube("cullen_dehnen", true, 0.3));
}
