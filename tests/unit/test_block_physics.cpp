// Block time steps against independent answers: the wake-up's corrected kick and drift
// under a constant acceleration, the prediction of inactive particles in a homologous flow
// (rho proportional to (1 + H t)^-3), the Cullen-Dehnen switch rising in a converging flow
// with each particle's own step, and the fixed-softening time-step criterion.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "ics/initial_conditions.hpp"
#include "integrate/block_steps.hpp"
#include "integrate/simulation.hpp"
#include "integrate/timestep.hpp"

using namespace emden;

TEST(BlockWakeUp, CutStepIsTheLeapfrogStepTakenUnderAConstantAcceleration) {
  // A particle opens a step [tb, te] (half kick for the whole step), drifts in two pieces to
  // t1 < te with that half-step velocity, and is woken there.  After cut_step_short and the
  // closing half kick of its step [tb, t1], x and v are the exact ones of constant
  // acceleration (the leapfrog is exact for it): x0 + v0 T + a T^2 / 2, v0 + a T, T = t1 - tb;
  // u likewise under a constant du/dt.
  const double tb = 0.125, te = 0.875, t1 = 0.3125, T = t1 - tb;
  const Vec3 x0(0.3, -1.2, 2.0), v0(1.5, 0.25, -0.75), a(-2.0, 0.5, 3.0);
  const double u0 = 1.7, dudt = -0.4;
  Particles p;
  p.resize(1);
  p.pos[0] = x0;
  p.acc[0] = a;
  p.dudt[0] = dudt;
  p.vel_half[0] = v0 + (0.5 * (te - tb)) * a;  // the opening kick
  p.u_half[0] = u0 + 0.5 * (te - tb) * dudt;
  const double mid = tb + 0.375 * T;
  p.pos[0] += (mid - tb) * p.vel_half[0];
  p.pos[0] += (t1 - mid) * p.vel_half[0];
  const double shorten = cut_step_short(p, 0, tb, te, t1, true);
  EXPECT_DOUBLE_EQ(shorten, 0.5 * (t1 - te));
  const Vec3 v = p.vel_half[0] + (0.5 * T) * a;  // the closing kick
  const double u = p.u_half[0] + 0.5 * T * dudt;
  const Vec3 x_exact = x0 + T * v0 + (0.5 * T * T) * a, v_exact = v0 + T * a;
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(p.pos[0][k], x_exact[k], 1e-14) << k;
    EXPECT_NEAR(v[k], v_exact[k], 1e-14) << k;
  }
  EXPECT_NEAR(u, u0 + T * dudt, 1e-14);
  // a non-evolving EOS: u_half untouched
  Particles q = p;
  const double uh = q.u_half[0];
  cut_step_short(q, 0, tb, te, t1, false);
  EXPECT_EQ(q.u_half[0], uh);
}

namespace {
// A cube of 16^3 particles on a cubic lattice, no box walls, in homologous motion
// v = H (x - c): in the interior, far from the free surface, the flow is ballistic, so each
// particle's density follows rho(0) / (1 + H t)^3.  u0: the specific internal energy.
Params cube_params(const std::string& viscosity_switch) {
  Params p;
  p.set("ic.generator", std::string("uniform"));
  p.set("ic.particles", std::int64_t(4096));
  p.set("ic.lattice", std::string("cubic"));
  p.set("eos.gamma", 5.0 / 3.0);
  p.set("time.end", 0.4);
  p.set("viscosity.switch", viscosity_switch);
  p.set("viscosity.alpha", 0.05);
  p.set("viscosity.alpha_min", 0.05);
  p.set("viscosity.alpha_max", 1.0);
  return p;
}
InitialConditions homologous_cube(const Params& params, double H, double u0) {
  InitialConditions ic = make_initial_conditions(params);
  ic.box.periodic = false;
  for (std::size_t i = 0; i < ic.particles.size(); ++i) {
    ic.particles.vel[i] = H * (ic.particles.pos[i] - Vec3(0.5, 0.5, 0.5));
    ic.particles.u[i] = u0;
  }
  return ic;
}
// Steps of dt and 4 dt (dt = 0.4 / 2^k: bins of the segment [0, 0.4]) for alternate
// particles of the lattice's rows: each long step has short ones among its neighbours.
void alternate_steps(Simulation& sim, double dt) {
  Particles& p = sim.particles();
  for (std::size_t i = 0; i < p.size(); ++i) p.dt_allowed[i] = p.id[i] % 2 ? dt : 4.0 * dt;
}
struct Initial {
  Vec3 x;
  double rho, h, u;
};
}  // namespace

TEST(BlockPrediction, InactiveParticlesFollowAHomologousExpansion) {
  // At the first synchronisation point (t = 0.05) the particles on the long step are
  // inactive: their positions drift ballistically, and their rho, h and u are predicted
  // from div v = 3 H / (1 + H t):  rho -> rho (1 + H t)^-3 (the prediction's exponential of
  // -div v dt differs by 0.4% here), h -> h (1 + H t), u -> u (1 + H t)^-2 (adiabatic,
  // gamma = 5/3, to first order in the step: 0.8%).  Without the prediction they would
  // keep their t = 0 values, 16%, 5% and 10% off.  The particles just updated get the
  // same density from the SPH sum.
  const double H = 1.0, u0 = 1e-6;
  Params params = cube_params("none");
  Simulation sim(params);
  sim.start(homologous_cube(params, H, u0));
  std::map<std::uint64_t, Initial> at0;
  for (std::size_t i = 0; i < sim.particles().size(); ++i) {
    const Particles& p = sim.particles();
    at0[p.id[i]] = {p.pos[i], p.rho[i], p.h[i], p.u[i]};
  }
  alternate_steps(sim, 0.05);
  sim.begin_segment(0.4);
  sim.block_step();
  const double t = sim.time();
  ASSERT_DOUBLE_EQ(t, 0.05);
  const double s = 1.0 + H * t;
  const Particles& p = sim.particles();
  int inactive = 0, active = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Initial& a = at0.at(p.id[i]);
    if (norm(a.x - Vec3(0.5, 0.5, 0.5)) > 0.25) continue;  // (the interior)
    const Vec3 x_exact = Vec3(0.5, 0.5, 0.5) + s * (a.x - Vec3(0.5, 0.5, 0.5));
    EXPECT_LT(norm(p.pos[i] - x_exact), 1e-6) << p.id[i];
    EXPECT_LT(norm(p.vel[i] - H * (a.x - Vec3(0.5, 0.5, 0.5))), 1e-5) << p.id[i];
    if (p.ti_end[i] == sim.timeline().ti) {  // updated here: the SPH sum
      ++active;
      EXPECT_NEAR(p.rho[i] / a.rho, std::pow(s, -3.0), 2e-3) << p.id[i];
      continue;
    }
    ++inactive;
    EXPECT_NEAR(p.rho[i] / a.rho, std::pow(s, -3.0), 1e-2) << p.id[i];
    EXPECT_NEAR(p.h[i] / a.h, s, 1e-2) << p.id[i];
    EXPECT_NEAR(p.u[i] / a.u, std::pow(s, -2.0), 2e-2) << p.id[i];
    EXPECT_NEAR(p.pressure[i] / (2.0 / 3.0 * a.rho * a.u), std::pow(s, -5.0), 3e-2) << p.id[i];
  }
  EXPECT_GT(inactive, 100);
  EXPECT_GT(active, 100);
}

TEST(BlockCullenDehnen, SwitchRisesToItsFormulaWithEachParticlesOwnStep) {
  // A homologous contraction v = -H (x - c): div v = -3 H / (1 - H t), so over a particle's
  // own step [tb, t1] the shock indicator is A = -(div v(t1) - div v(tb)) / (t1 - tb)
  // = 3 H^2 / ((1 - H tb)(1 - H t1)), and at its first update alpha rises from alpha_min
  // to alpha_loc = alpha_max h^2 A / (c_s^2 + h^2 A) (Cullen & Dehnen 2010, eq. 14, with
  // the particle's own sound speed as the signal speed, from u predicted to t1 as the
  // switch sees it; no shear: xi = 1).  Starting from c_s = sqrt(3) h H puts alpha_loc
  // near alpha_max / 2, far from both bounds (0.5% agreement measured), so a rate
  // from the wrong step length shows.  The particles take steps of different lengths
  // (alternate 0.025 and 0.1, and those the limiter cuts short).
  const double H = 1.0;
  Params params = cube_params("cullen_dehnen");
  const double h_guess = 1.2 / 16.0, cs = std::sqrt(3.0) * h_guess * H;
  const double u0 = cs * cs / (5.0 / 3.0 * 2.0 / 3.0);
  Simulation sim(params);
  sim.start(homologous_cube(params, -H, u0));
  std::map<std::uint64_t, Vec3> x0;
  std::map<std::uint64_t, double> u_rate;  // du/dt at t = 0
  for (std::size_t i = 0; i < sim.particles().size(); ++i) {
    x0[sim.particles().id[i]] = sim.particles().pos[i];
    u_rate[sim.particles().id[i]] = sim.particles().dudt[i];
  }
  alternate_steps(sim, 0.025);
  sim.begin_segment(0.4);
  std::map<std::uint64_t, bool> seen;
  std::map<double, int> step_lengths;
  int checked = 0;
  double worst = 0.0;
  while (sim.time() < 0.1 - 1e-12) {
    sim.block_step();
    const Particles& p = sim.particles();
    const BlockTimeline& tl = sim.timeline();
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.ti_end[i] != tl.ti || seen[p.id[i]]) continue;
      seen[p.id[i]] = true;
      if (norm(x0.at(p.id[i]) - Vec3(0.5, 0.5, 0.5)) > 0.25) continue;  // (the interior)
      const double tb = tl.time_of(p.ti_begin[i]), t1 = sim.time();
      const double A = 3.0 * H * H / ((1.0 - H * tb) * (1.0 - H * t1));
      const double h2A = p.h[i] * p.h[i] * A;
      // (the sound speed the switch saw: from u predicted to t1 with the du/dt of t = 0)
      const double cs2 = 5.0 / 3.0 * 2.0 / 3.0 * (u0 + t1 * u_rate.at(p.id[i]));
      const double alpha_loc = 1.0 * h2A / (cs2 + h2A);
      ASSERT_GT(alpha_loc, 0.3);
      ASSERT_LT(alpha_loc, 0.7);
      worst = std::max(worst, std::abs(p.alpha[i] / alpha_loc - 1.0));
      EXPECT_NEAR(p.alpha[i], alpha_loc, 0.02 * alpha_loc) << p.id[i] << " step [" << tb << ", " << t1 << "]";
      ++step_lengths[t1 - tb];
      ++checked;
    }
  }
  std::printf("alpha against its formula: %d particles, largest relative difference %.2e\n", checked, worst);
  for (const auto& [len, count] : step_lengths) std::printf("  own step %.4g: %d particles\n", len, count);
  EXPECT_GT(checked, 200);  // (of the ~270 interior particles)
  EXPECT_GE(step_lengths.size(), 2u) << "every particle took the same step: no block steps";
}

TEST(TimestepCriteria, FixedSofteningUsesTheSofteningLengthForGravity) {
  // dt = f sqrt(eps / |a_grav|) with a fixed softening eps (GADGET-4's criterion, Power
  // et al. 2003, with eps for h), dt = f sqrt(h / |a_hydro|) for the rest of the force;
  // the adaptive softening (eps_fixed = 0) uses h for the whole |a|.
  Particles p;
  p.resize(1);
  p.h[0] = 0.04;
  p.vsig_max[0] = 1e-6;  // (the Courant step out of the way)
  p.acc_grav[0] = Vec3(3.0, -4.0, 0.0);  // |a_grav| = 5
  p.acc[0] = p.acc_grav[0] + Vec3(0.0, 0.0, 0.2);
  TimestepCriteria c;
  c.force_factor = 0.25;
  c.eps_fixed = 0.01;
  EXPECT_DOUBLE_EQ(c.particle(p, 0), 0.25 * std::sqrt(0.01 / 5.0));
  c.eps_fixed = 1.0;  // now the hydro part decides
  EXPECT_DOUBLE_EQ(c.particle(p, 0), 0.25 * std::sqrt(0.04 / 0.2));
  c.eps_fixed = 0.0;
  EXPECT_DOUBLE_EQ(c.particle(p, 0), 0.25 * std::sqrt(0.04 / norm(p.acc[0])));
  c.dt_max = 1e-3;
  EXPECT_DOUBLE_EQ(c.capped(c.particle(p, 0)), 1e-3);
}
