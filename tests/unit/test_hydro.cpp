// SPH density, h solver and the conservation properties of the discrete equations.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "integrate/simulation.hpp"
#include "sph/hydro.hpp"
#include "util/simd_level.hpp"

using namespace emden;

namespace {

Box unit_box() {
  Box b;
  b.periodic = true;
  b.lo = Vec3(0, 0, 0);
  b.hi = Vec3(1, 1, 1);
  return b;
}

// Cubic lattice of n^3 particles in the periodic unit box, optionally jittered.
Particles lattice(int n, double rho0, double jitter, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-0.5, 0.5);
  Particles p;
  p.resize(static_cast<std::size_t>(n) * n * n);
  const double dx = 1.0 / n;
  std::size_t k = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int l = 0; l < n; ++l, ++k) {
        p.pos[k] = Vec3((i + 0.5 + jitter * U(rng)) * dx, (j + 0.5 + jitter * U(rng)) * dx,
                        (l + 0.5 + jitter * U(rng)) * dx);
        p.mass[k] = rho0 * dx * dx * dx;
        p.h[k] = 1.2 * dx * (1 + 0.3 * U(rng));  // deliberately off first guess
        p.u[k] = 1.0;
        p.id[k] = k + 1;
        p.alpha[k] = 1.0;
      }
  return p;
}

// Particles clustered in a clump inside an open domain.
Particles clustered(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> G(0.0, 1.0);
  std::uniform_real_distribution<double> U(-1, 1);
  Particles p;
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    const double s = (i % 3 == 0) ? 0.02 : 0.3;
    p.pos[i] = i % 5 == 0 ? Vec3(U(rng), U(rng), U(rng)) : Vec3(s * G(rng), s * G(rng), s * G(rng));
    p.mass[i] = 1.0 / n;
    p.h[i] = 0.1;
    p.u[i] = 1.0 + 0.5 * U(rng);
    p.vel[i] = Vec3(U(rng), U(rng), U(rng));
    p.id[i] = i + 1;
    p.alpha[i] = 1.0;
  }
  return p;
}

struct HydroSetup {
  Kernel kernel;
  EquationOfState eos;
  HydroSettings hs;
  explicit HydroSetup(const std::string& k = "cubic") : kernel(k) {
    eos.type = EosType::Ideal;
    eos.gamma = 5.0 / 3.0;
    hs.hfact = kernel.default_hfact();
    hs.h_tolerance = 1e-8;
  }
};

}  // namespace

class HydroKernels : public ::testing::TestWithParam<std::string> {};

TEST_P(HydroKernels, UniformLatticeDensityIsTrueDensity) {
  HydroSetup s(GetParam());
  Hydro hydro(s.kernel, s.eos, s.hs);
  Particles p = lattice(16, 2.5, 0.0, 1);
  Box box = unit_box();
  Octree tree;
  tree.build(p, box, s.kernel.support());
  hydro.density(p, tree, 0.0);
  // Wendland kernels overestimate the density by their self-contribution (Dehnen & Aly
  // 2012, sec. 2.4): about 1% for C2 at its default neighbour number, 0.2% for C4/C6.
  const std::string k = GetParam();
  const double tol = k == "wendland_c2" ? 1.2e-2 : (k.rfind("wendland", 0) == 0 ? 3e-3 : 1e-3);
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_NEAR(p.rho[i], 2.5, 2.5 * tol) << "particle " << i;
    EXPECT_NEAR(p.rho[i], p.rho[0], 1e-7);  // every site is equivalent (to the h tolerance)
    EXPECT_NEAR(p.h[i] / (s.hs.hfact * std::cbrt(p.mass[i] / p.rho[i])), 1.0, 1e-6);
  }
}

// The vectorised pair loops against brute-force sums written here (every pair, scalar
// Kernel calls), for every kernel, open and periodic, and bit for bit across the SIMD paths.
namespace {
Vec3 min_image(const Box& box, const Vec3& a, const Vec3& b) { return box.separation(a, b); }

void run_pair_loops(const HydroSetup& s, bool periodic, Particles& p) {
  Hydro hydro(s.kernel, s.eos, s.hs);
  Octree tree;
  tree.build(p, periodic ? unit_box() : Box{}, s.kernel.support());
  hydro.density(p, tree, 0.0);
  hydro.forces(p, tree);
}

Particles pair_loop_set(bool periodic, unsigned seed) {
  Particles p = periodic ? lattice(9, 1.0, 0.8, seed) : clustered(1500, seed);
  std::mt19937_64 rng(seed + 1);
  std::uniform_real_distribution<double> U(-1, 1);
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.vel[i] = Vec3(U(rng), U(rng), U(rng));
    p.u[i] = 1.0 + 0.9 * U(rng);
    p.alpha[i] = 0.5 + 0.5 * U(rng);
  }
  return p;
}
}  // namespace

TEST_P(HydroKernels, PairLoopsMatchBruteForceSums) {
  for (bool periodic : {false, true}) {
    HydroSetup s(GetParam());
    s.hs.conductivity = false;
    s.hs.alpha = 0.0;  // pressure forces only: a_i = -sum m_j [A_i grad W(h_i) + A_j grad W(h_j)]
    s.hs.beta = 0.0;
    s.hs.viscosity_switch = ViscositySwitch::None;
    Particles p = pair_loop_set(periodic, 21);
    for (double& a : p.alpha) a = 0.0;
    run_pair_loops(s, periodic, p);
    const Box box = periodic ? unit_box() : Box{};
    const double zeta = s.kernel.support();
    const std::size_t n = p.size();
    double worst_rho = 0, worst_acc = 0, worst_dudt = 0;
    int worst_count = 0;
    for (std::size_t i = 0; i < n; i += 7) {
      double rho = 0, dudt = 0;
      int count = 0;
      Vec3 acc;
      const double Ai = p.pressure[i] / (p.omega[i] * p.rho[i] * p.rho[i]);
      double scale = 0;
      for (std::size_t j = 0; j < n; ++j) {
        const Vec3 d = min_image(box, p.pos[i], p.pos[j]);
        const double r = norm(d);
        if (norm2(d) < zeta * zeta * p.h[i] * p.h[i]) {  // the code's neighbour definition
          rho += p.mass[j] * s.kernel.W(r, p.h[i]);
          ++count;
        }
        if (j == i || (r >= zeta * p.h[i] && r >= zeta * p.h[j])) continue;
        const double Aj = p.pressure[j] / (p.omega[j] * p.rho[j] * p.rho[j]);
        const double Fi = s.kernel.dw(r / p.h[i]) / std::pow(p.h[i], 4) / r;
        const double Fj = s.kernel.dw(r / p.h[j]) / std::pow(p.h[j], 4) / r;
        acc -= (p.mass[j] * (Ai * Fi + Aj * Fj)) * d;
        scale += p.mass[j] * (std::abs(Ai * Fi) + std::abs(Aj * Fj)) * r;
        dudt += p.mass[j] * Ai * dot(p.vel[i] - p.vel[j], d) * Fi;
      }
      worst_rho = std::max(worst_rho, std::abs(p.rho[i] - rho) / rho);
      worst_acc = std::max(worst_acc, norm(p.acc[i] - acc) / scale);
      worst_dudt = std::max(worst_dudt, std::abs(p.dudt[i] - dudt) / (std::abs(dudt) + scale * norm(p.vel[i])));
      worst_count = std::max(worst_count, std::abs(p.nneigh[i] - count));
    }
    // (round-off: the high-degree Wendland C6 polynomials reach 2e-13; one missed
    // neighbour would be ~1e-3, and the neighbour counts must agree exactly)
    EXPECT_LT(worst_rho, 1e-12) << GetParam() << (periodic ? " periodic" : " open");
    EXPECT_LT(worst_acc, 1e-12) << GetParam() << (periodic ? " periodic" : " open");
    EXPECT_LT(worst_dudt, 1e-12) << GetParam() << (periodic ? " periodic" : " open");
    EXPECT_EQ(worst_count, 0) << GetParam();
  }
}

TEST_P(HydroKernels, PairLoopsBitwiseForEverySimdPath) {
  struct RestoreLevel {  // (also when an assertion returns early)
    int saved = simd::level();
    ~RestoreLevel() { simd::set_level(saved); }
  } restore;
  for (bool periodic : {false, true})
    for (int variant = 0; variant < 2; ++variant) {
      HydroSetup s(GetParam());
      s.hs.gravity_grad_h = variant == 1;  // with the gravity grad-h sums
      s.hs.conductivity_pressure_signal = variant == 0;
      s.hs.balsara = variant == 1;
      Particles ref = pair_loop_set(periodic, 5);
      simd::set_level(0);
      run_pair_loops(s, periodic, ref);
      for (int level = 1; level <= simd::max_level(); ++level) {
        simd::set_level(level);
        Particles p = pair_loop_set(periodic, 5);
        run_pair_loops(s, periodic, p);
        ASSERT_EQ(p.size(), ref.size());
        for (std::size_t i = 0; i < p.size(); ++i) {
          ASSERT_EQ(p.rho[i], ref.rho[i]) << GetParam() << " level " << level << " particle " << i;
          ASSERT_EQ(p.h[i], ref.h[i]);
          ASSERT_EQ(p.omega[i], ref.omega[i]);
          ASSERT_EQ(p.divv[i], ref.divv[i]);
          ASSERT_EQ(p.curlv[i], ref.curlv[i]);
          ASSERT_EQ(p.zeta[i], ref.zeta[i]);
          ASSERT_EQ(p.nneigh[i], ref.nneigh[i]);
          for (int k = 0; k < 3; ++k) ASSERT_EQ(p.acc[i][k], ref.acc[i][k]) << " level " << level;
          ASSERT_EQ(p.dudt[i], ref.dudt[i]);
          ASSERT_EQ(p.vsig_max[i], ref.vsig_max[i]);
        }
      }
    }
  if (simd::max_level() == 0) GTEST_SKIP() << "this CPU has only the SSE2 path";
}

INSTANTIATE_TEST_SUITE_P(AllKernels, HydroKernels, ::testing::ValuesIn(Kernel::names()));

TEST(Hydro, HSolverConvergesOnClusteredParticles) {
  for (const char* kname : {"cubic", "quintic", "wendland_c4"}) {
    HydroSetup s(kname);
    Hydro hydro(s.kernel, s.eos, s.hs);
    Particles p = clustered(4000, 3);
    Box open;
    Octree tree;
    tree.build(p, open, s.kernel.support());
    DensityStats st = hydro.density(p, tree, 0.0);
    EXPECT_GT(st.mean_neighbours, 20);
    for (std::size_t i = 0; i < p.size(); i += 7) {
      // h = hfact (m/rho)^(1/3) to the tolerance, and rho the brute-force sum at that h.
      const double h_expected = s.hs.hfact * std::cbrt(p.mass[i] / p.rho[i]);
      EXPECT_NEAR(p.h[i] / h_expected, 1.0, 1e-6) << kname << " particle " << i;
      double rho = 0;
      for (std::size_t j = 0; j < p.size(); ++j) rho += p.mass[j] * s.kernel.W(norm(p.pos[i] - p.pos[j]), p.h[i]);
      EXPECT_NEAR(rho / p.rho[i], 1.0, 1e-12) << kname << " particle " << i;
      EXPECT_GT(p.omega[i], 0.2);  // sane grad-h factor (isolated particles exceed 1)
      EXPECT_LT(p.omega[i], 3.0);
    }
  }
}

TEST(Hydro, HSolverRecoversFromTerribleGuesses) {
  HydroSetup s;
  // 100x off and a tolerance of 1e-8 (runs use 1e-4): allow more than the default 30
  // evaluations (a few of the 2000 need 31-40).
  s.hs.h_max_iterations = 60;
  Hydro hydro(s.kernel, s.eos, s.hs);
  Particles p = clustered(2000, 5);
  for (std::size_t i = 0; i < p.size(); ++i) p.h[i] = (i % 2) ? 1e-4 : 3.0;  // 100x too small / large
  Box open;
  Octree tree;
  tree.build(p, open, s.kernel.support());
  const DensityStats st = hydro.density(p, tree, 0.0);
  EXPECT_EQ(st.unconverged, 0) << "max iterations " << st.max_iterations;
  for (std::size_t i = 0; i < p.size(); ++i)
    ASSERT_NEAR(p.h[i] / (s.hs.hfact * std::cbrt(p.mass[i] / p.rho[i])), 1.0, 1e-6) << i;
}

// The discrete equations conserve energy and momentum exactly (to round-off):
//   sum_i m_i (v_i . a_i + du_i/dt) = 0,  sum_i m_i a_i = 0,  sum_i m_i x_i x a_i = 0.
static void check_conservation(bool periodic, const std::string& sw, bool conductivity, bool balsara) {
  HydroSetup s;
  s.hs.viscosity_switch = sw == "none" ? ViscositySwitch::None
                        : sw == "mm" ? ViscositySwitch::MorrisMonaghan : ViscositySwitch::CullenDehnen;
  s.hs.conductivity = conductivity;
  s.hs.balsara = balsara;
  Hydro hydro(s.kernel, s.eos, s.hs);
  Particles p = periodic ? lattice(12, 1.0, 0.6, 9) : clustered(3000, 11);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> U(-1, 1);
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.vel[i] = Vec3(U(rng), U(rng), U(rng));
    p.u[i] = 1.0 + 0.9 * U(rng);
    p.alpha[i] = 0.5 + 0.5 * U(rng);
  }
  Box box = periodic ? unit_box() : Box{};
  Octree tree;
  tree.build(p, box, s.kernel.support());
  hydro.density(p, tree, 0.0);
  // A second density call after the velocities changed gives d(div v)/dt; then the switch
  // sets alpha (Cullen-Dehnen directly, Morris-Monaghan through one step of d alpha/dt, as
  // Simulation::step integrates it), so the forces see the switch's per-particle alpha.
  const double dt = 0.01;
  for (std::size_t i = 0; i < p.size(); ++i) p.vel[i] *= 1.0 + 0.5 * U(rng);
  hydro.density(p, tree, dt);
  hydro.update_viscosity_switch(p, dt);
  if (s.hs.viscosity_switch == ViscositySwitch::MorrisMonaghan)
    for (std::size_t i = 0; i < p.size(); ++i)
      p.alpha[i] = std::min(std::max(p.alpha[i] + dt * p.dalpha_dt[i], s.hs.alpha_min), s.hs.alpha_max);
  double amin = 1e300, amax = -1e300;
  for (double a : p.alpha) amin = std::min(amin, a), amax = std::max(amax, a);
  if (s.hs.viscosity_switch == ViscositySwitch::None) {
    EXPECT_EQ(amin, s.hs.alpha);
    EXPECT_EQ(amax, s.hs.alpha);
  } else {
    EXPECT_GT(amax - amin, 0.1) << "the switch left alpha uniform";
  }
  hydro.forces(p, tree);
  double dE = 0, scale = 0;
  Vec3 P, L;
  double pscale = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double m = p.mass[i];
    dE += m * (dot(p.vel[i], p.acc[i]) + p.dudt[i]);
    scale += m * (std::abs(dot(p.vel[i], p.acc[i])) + std::abs(p.dudt[i]));
    P += m * p.acc[i];
    L += m * cross(p.pos[i], p.acc[i]);
    pscale += m * norm(p.acc[i]);
  }
  EXPECT_LT(std::abs(dE) / scale, 1e-13) << "energy";
  EXPECT_LT(norm(P) / pscale, 1e-13) << "momentum";
  if (!periodic) { EXPECT_LT(norm(L) / pscale, 1e-12) << "angular momentum"; }
}

TEST(Hydro, ConservesEnergyAndMomentumExactlyPeriodic) { check_conservation(true, "cd", true, false); }
TEST(Hydro, ConservesWithCullenDehnenAndBalsaraPeriodic) { check_conservation(true, "cd", true, true); }
TEST(Hydro, ConservesWithMorrisMonaghanNoConductivityOpen) { check_conservation(false, "mm", false, false); }
TEST(Hydro, ConservesEnergyAndMomentumExactlyOpen) { check_conservation(false, "cd", true, false); }
TEST(Hydro, ConservesWithMorrisMonaghanAndBalsara) { check_conservation(false, "mm", true, true); }
TEST(Hydro, ConservesWithFixedViscosityNoConductivity) { check_conservation(true, "none", false, false); }

TEST(Hydro, NeighbourCacheGivesTheForcesOfAFreshWalkBitForBit) {
  // forces() takes each group's candidates from the density walk when they still cover a
  // fresh symmetric walk (hydro_detail::NeighbourCache).  With and without the cache the
  // force loop must give the same bits: every particle (one global step), a random half of
  // them (block steps: the density walk and the force loop then cover the active ones only),
  // and after h has grown past the walk's margin for a few particles (the cache must refuse
  // its lists and walk again; a list that missed a neighbour changes the sums).
  for (bool periodic : {false, true})
    for (int variant = 0; variant < 3; ++variant) {
      HydroSetup s;
      s.hs.gravity_grad_h = true;
      Particles base = periodic ? lattice(12, 1.0, 0.9, 31) : clustered(3000, 31);
      std::vector<unsigned char> active(base.size(), 1);
      std::vector<double> dt(base.size(), 1e-3);
      std::mt19937_64 rng(77);
      if (variant == 1)
        for (auto& a : active) a = rng() % 2;
      ActiveSet act;
      act.active = active.data();
      act.dt = dt.data();
      Particles out[2];
      std::int64_t used[2] = {0, 0}, walked[2] = {0, 0};
      for (int cached = 0; cached < 2; ++cached) {
        Particles p = base;
        Hydro hydro(s.kernel, s.eos, s.hs);
        hydro.set_neighbour_cache(cached == 1);
        Octree tree;
        tree.build(p, periodic ? unit_box() : Box{}, s.kernel.support());
        hydro.density(p, tree, 0.0);  // every particle's h solved once
        hydro.density(p, tree, 0.0, variant == 1 ? &act : nullptr);
        if (variant == 2) {  // a few supports grow 1.5x (past the 1.2x margin) after the walk
          for (std::size_t i = 0; i < p.size(); i += 97) p.h[i] *= 1.5;
          tree.refit(p, s.kernel.support());
        }
        hydro.forces(p, tree, variant == 1 ? &act : nullptr);
        used[cached] = hydro.cache_used();
        walked[cached] = hydro.cache_walked();
        out[cached] = p;
      }
      const std::string what = std::string(periodic ? "periodic" : "open") + " variant " + std::to_string(variant);
      EXPECT_EQ(used[0], 0) << what;
      if (variant == 2) {
        EXPECT_EQ(used[1], 0) << what;  // refused: the lists may miss a neighbour
        EXPECT_EQ(walked[1], walked[0]) << what;
      } else {
        EXPECT_EQ(walked[1], 0) << what;  // every group from the cache
        EXPECT_EQ(used[1], walked[0]) << what;
        EXPECT_GT(used[1], 10) << what;
      }
      for (std::size_t i = 0; i < base.size(); ++i) {
        if (variant == 1 && !active[i]) continue;
        for (int k = 0; k < 3; ++k) ASSERT_EQ(out[1].acc[i][k], out[0].acc[i][k]) << what << " particle " << i;
        ASSERT_EQ(out[1].acc_grav[i].x, out[0].acc_grav[i].x) << what;
        ASSERT_EQ(out[1].dudt[i], out[0].dudt[i]) << what;
        ASSERT_EQ(out[1].vsig_max[i], out[0].vsig_max[i]) << what;
      }
    }
}
