// Energy bookkeeping of a non-evolving (barotropic) gas: u = u(rho) takes up the pdV work,
// and the viscous heating it cannot hold is counted in E_lost (energy.txt), so that
// E_kin + E_therm + E_pot + E_lost is conserved as the discrete equations conserve
// energy; without E_lost the total falls by the whole dissipated energy.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "ics/initial_conditions.hpp"
#include "integrate/simulation.hpp"

using namespace emden;

namespace {
// A self-gravitating turbulent cloud (turbulence grid 16^3) with the given equation of state.
Params cloud_params(int particles, const std::string& eos, double t_end) {
  Params p;
  p.set("ic.generator", std::string("turbulent_cloud"));
  p.set("ic.particles", std::int64_t(particles));
  p.set("ic.turb_grid", std::int64_t(16));
  p.set("eos.type", eos);
  p.set("gravity.enabled", true);
  p.set("time.end", t_end);
  return p;
}
}  // namespace

TEST(EnergyBookkeeping, BarotropicCloudConservesEnergyWithTheLostHeating) {
  Params p = cloud_params(1500, "barotropic", 0.2);
  p.set("eos.cs", 0.1);
  p.set("eos.rho_crit", 1000.0);
  p.set("conductivity.enabled", false);
  Simulation sim(p);
  sim.start(make_initial_conditions(p));
  const Energies e0 = sim.energies();
  double t = 0;
  while (t < 0.2) {
    const double dt = std::min(sim.timestep(), 0.2 - t + 1e-15);
    sim.step(dt);
    t += dt;
  }
  const Energies e1 = sim.energies();
  const double lost = sim.energy_lost();
  // Supersonic turbulence dissipates a good part of its kinetic energy by t = 0.2.
  EXPECT_GT(lost, 0.05 * e0.kin);
  // Conserved to the leapfrog's O(dt^2) error: 1e-3 of |E_pot|, the bound used for every
  // self-gravitating run (docs/validation.md).
  EXPECT_LT(std::abs(e1.tot + lost - e0.tot), 1e-3 * std::abs(e0.pot));
  // E_therm follows u(rho) = int P / rho^2 drho: it changes, but not by the lost heating.
  EXPECT_GT(std::abs(e1.tot - e0.tot), 10 * std::abs(e1.tot + lost - e0.tot));
}

TEST(EnergyBookkeeping, IdealGasLosesNothing) {
  const Params p = cloud_params(800, "ideal", 0.05);
  Simulation sim(p);
  sim.start(make_initial_conditions(p));
  for (int k = 0; k < 5; ++k) sim.step(sim.timestep());
  EXPECT_EQ(sim.energy_lost(), 0.0);
}
