// Whole-step properties of the integrator: conservation over many steps, reproducibility,
// exact output times and bitwise restarts (in process).
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "ics/initial_conditions.hpp"
#include "integrate/simulation.hpp"
#include "io/snapshot.hpp"
#include "io/ic_reader.hpp"
#include "test_files.hpp"
#include "test_setups.hpp"

using namespace emden;
namespace fs = std::filesystem;

namespace {

using emden_test::evrard_params;
using emden_test::stir;
using emden_test::TempDir;
using emden_test::turbulent_box_params;

}  // namespace

TEST(Simulation, MomentumConservedToRoundOffOverManySteps) {
  Params params = turbulent_box_params(2744);
  Simulation sim(params);
  InitialConditions ic = make_initial_conditions(params);
  stir(ic.particles, 3, 1.0);
  sim.start(std::move(ic));
  const Energies e0 = sim.energies();
  double pscale = 0;
  for (std::size_t i = 0; i < sim.particles().size(); ++i)
    pscale += sim.particles().mass[i] * norm(sim.particles().vel[i]);
  for (int s = 0; s < 60; ++s) sim.step(sim.timestep());
  const Energies e1 = sim.energies();
  EXPECT_LT(norm(e1.momentum - e0.momentum) / pscale, 1e-13);
  // The flow did something: kinetic energy was dissipated into heat.
  EXPECT_LT(e1.kin, 0.9 * e0.kin);
  // Energy: the time integration error of leapfrog, small but not round-off.
  EXPECT_LT(std::abs(e1.tot - e0.tot) / e0.tot, 2e-3);
}

TEST(Simulation, BitwiseReproducibleForFixedThreadCountAndAcrossCounts) {
  auto run = [](int threads) {
    omp_set_num_threads(threads);
    Params params = turbulent_box_params(1000);
    Simulation sim(params);
    InitialConditions ic = make_initial_conditions(params);
    stir(ic.particles, 5, 0.5);
    sim.start(std::move(ic));
    for (int s = 0; s < 10; ++s) sim.step(sim.timestep());
    return sim.particles();
  };
  const Particles a = run(1), b = run(2), c = run(2);
  omp_set_num_threads(2);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(b.pos.data(), c.pos.data(), b.pos.size() * sizeof(Vec3)));
  EXPECT_EQ(0, std::memcmp(a.pos.data(), b.pos.data(), a.pos.size() * sizeof(Vec3)));
  EXPECT_EQ(0, std::memcmp(a.u.data(), b.u.data(), a.u.size() * sizeof(double)));
}

TEST(Simulation, RestartContinuesBitwiseIdentically) {
  const TempDir tmp("emden_sim");
  const std::string& dir = tmp.str();
  auto params_for = [&](const std::string& sub, double t_end) {
    Params params = turbulent_box_params(1000);
    params.set("output.dir", dir + "/" + sub);
    params.set("output.progress_interval", 1e9);
    params.set("output.snapshot_interval", 0.01);
    params.set("time.end", t_end);
    return params;
  };
  auto stirred_ic = [](const Params& params) {
    InitialConditions ic = make_initial_conditions(params);
    stir(ic.particles, 8, 1.0);
    return ic;
  };
  // Reference: uninterrupted to t = 0.02.
  Simulation ref(params_for("full", 0.02));
  ref.start(stirred_ic(params_for("full", 0.02)));
  ASSERT_EQ(ref.run(), 0);
  // Interrupted: to t = 0.01 (restart file at the end), then a new run object continues.
  {
    Simulation first(params_for("part", 0.01));
    first.start(stirred_ic(params_for("part", 0.01)));
    ASSERT_EQ(first.run(), 0);
  }
  Simulation second(params_for("part", 0.02));
  second.restart(dir + "/part/restart_0000.hdf5");
  ASSERT_EQ(second.run(), 0);
  const Particles& a = ref.particles();
  const Particles& b = second.particles();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_GT(ref.steps(), 4);
  EXPECT_EQ(ref.steps(), second.steps());
  EXPECT_EQ(ref.time(), second.time());
  EXPECT_EQ(0, std::memcmp(a.pos.data(), b.pos.data(), a.size() * sizeof(Vec3)));
  EXPECT_EQ(0, std::memcmp(a.vel.data(), b.vel.data(), a.size() * sizeof(Vec3)));
  EXPECT_EQ(0, std::memcmp(a.u.data(), b.u.data(), a.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(a.h.data(), b.h.data(), a.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(a.alpha.data(), b.alpha.data(), a.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(a.id.data(), b.id.data(), a.size() * sizeof(std::uint64_t)));
}

TEST(Simulation, OutputsLandExactlyOnRequestedTimes) {
  const TempDir tmp("emden_sim");
  const std::string& dir = tmp.str();
  Params params = turbulent_box_params(512);
  params.set("output.dir", dir);
  params.set("output.snapshot_interval", 0.01);
  params.set("output.progress_interval", 1e9);
  params.set("time.end", 0.03);
  Simulation sim(params);
  InitialConditions ic = make_initial_conditions(params);
  stir(ic.particles, 2, 2.0);
  sim.start(std::move(ic));
  ASSERT_EQ(sim.run(), 0);
  for (int k = 0; k <= 3; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "/snapshot_%04d.hdf5", k);
    ASSERT_TRUE(fs::exists(dir + name)) << name;
    InitialConditions back = read_initial_conditions(dir + name);
    EXPECT_EQ(back.time, k == 3 ? 0.03 : k * 0.01) << name;
  }
  EXPECT_FALSE(fs::exists(dir + "/snapshot_0004.hdf5"));
}

TEST(Simulation, SelfGravitatingRunConservesMomentumAndAngularMomentum) {
  Params params = evrard_params(1500);
  params.set("gravity.solver", std::string("direct"));
  params.set("conductivity.signal", std::string("velocity"));
  Simulation sim(params);
  InitialConditions ic = make_initial_conditions(params);
  // Give the sphere a spin and a drift so L and P are not trivially zero.
  for (std::size_t i = 0; i < ic.particles.size(); ++i) {
    const Vec3 x = ic.particles.pos[i];
    ic.particles.vel[i] = Vec3(-0.3 * x.y + 0.1, 0.3 * x.x, 0.0);
  }
  sim.start(std::move(ic));
  const Energies e0 = sim.energies();
  for (int s = 0; s < 30; ++s) sim.step(sim.timestep());
  const Energies e1 = sim.energies();
  double mv = 0, mxv = 0;
  for (std::size_t i = 0; i < sim.particles().size(); ++i) {
    mv += sim.particles().mass[i] * norm(sim.particles().vel[i]);
    mxv += sim.particles().mass[i] * norm(sim.particles().pos[i]) * norm(sim.particles().vel[i]);
  }
  EXPECT_LT(norm(e1.momentum - e0.momentum) / mv, 1e-13);
  EXPECT_LT(norm(e1.angular_momentum - e0.angular_momentum) / mxv, 1e-12);
  EXPECT_LT(std::abs(e1.tot - e0.tot) / std::abs(e0.tot), 1e-3);
}

TEST(Simulation, PolytropeRelaxationHoldsEntropyThenAppliesEnergyFactor) {
  Params params;
  params.set("ic.generator", std::string("polytrope"));
  params.set("ic.particles", std::int64_t(1500));
  params.set("ic.relax_time", 0.3);
  params.set("ic.energy_factor", 0.5);
  params.set("ic.omega", 0.2);
  params.set("eos.gamma", 5.0 / 3.0);
  params.set("gravity.enabled", true);
  params.set("conductivity.signal", std::string("velocity"));
  InitialConditions ic = make_initial_conditions(params);
  const Relaxation rx = ic.relax;
  ASSERT_GT(rx.time, 0.0);
  Simulation sim(params);
  sim.start(std::move(ic));
  EXPECT_EQ(sim.time(), 0.0);
  EXPECT_EQ(sim.steps(), 0);
  const Particles& p = sim.particles();
  for (std::size_t i = 0; i < p.size(); i += 7) {
    // u = f K rho^(Gamma-1) / (gamma - 1) with rho the density the relaxation ended on
    // (before the last force evaluation re-solved it at the same positions).
    const double u_eq = rx.K * std::pow(p.rho[i], rx.Gamma - 1.0) / (2.0 / 3.0);
    EXPECT_NEAR(p.u[i] / (0.5 * u_eq), 1.0, 1e-9) << i;
    const Vec3 x = p.pos[i];
    EXPECT_NEAR(norm(p.vel[i] - 0.2 * Vec3(-x.y, x.x, 0.0)), 0.0, 1e-14) << i;
  }
}
