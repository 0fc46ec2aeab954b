// The SPH density and force loops against a brute-force O(N^2) reference written here from
// the equations in the papers (Price 2012, JCP 231, 759; Price & Monaghan 2007, MNRAS 374,
// 1347; Monaghan 1997; Price 2008; Balsara 1995), sharing nothing with hydro.cpp but the
// kernel functions (which test_kernel.cpp checks against quadrature and finite differences).
// Also: Omega against a finite difference of the density sum, div v and curl v of linear
// velocity fields (exact on a lattice), and the pair symmetry of every pairwise term.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "sph/hydro.hpp"
#include "test_setups.hpp"  // particle sets only: no physics

using namespace emden;

namespace {

// Random state on top of given positions: velocities, u, alpha, unequal masses.
void randomise_state(Particles& p, unsigned seed, double mass_total) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    p.mass[i] = mass_total / n * (1.0 + 0.3 * U(rng));
    p.vel[i] = Vec3(U(rng), U(rng), U(rng));
    p.u[i] = 1.0 + 0.8 * U(rng);
    p.alpha[i] = 0.5 + 0.5 * U(rng);
    p.id[i] = i + 1;
    if (p.h[i] <= 0) p.h[i] = 0.1;
  }
}

Particles random_periodic(int n, unsigned seed) {
  Particles p = emden_test::seeded_particles(n, seed, 0, 1, [](Particles& q, int i, emden_test::Draws& d) {
    q.pos[i] = Vec3(d.u(), d.u(), d.u());
  });
  randomise_state(p, seed + 1, 1.0);
  return p;
}

Particles clustered_open(int n, unsigned seed) {
  Particles p = emden_test::seeded_particles(n, seed, -1, 1, [](Particles& q, int i, emden_test::Draws& d) {
    const double s = (i % 3 == 0) ? 0.05 : 0.3;
    q.pos[i] = i % 7 == 0 ? Vec3(d.u(), d.u(), d.u()) : Vec3(s * d.g(), s * d.g(), s * d.g());
  });
  randomise_state(p, seed + 1, 1.0);
  return p;
}

// Simple cubic lattice of n^3 particles, spacing dx, open domain, equal masses (density 1).
Particles cubic_lattice_open(int n, double dx) {
  Particles p;
  p.resize(static_cast<std::size_t>(n) * n * n);
  std::size_t k = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int l = 0; l < n; ++l, ++k) {
        p.pos[k] = Vec3(i * dx, j * dx, l * dx);
        p.mass[k] = dx * dx * dx;
        p.h[k] = 1.3 * dx;
        p.u[k] = 1.0;
        p.id[k] = k + 1;
        p.alpha[k] = 1.0;
      }
  return p;
}

Vec3 sep(const Box& box, const Vec3& a, const Vec3& b) { return box.periodic ? box.separation(a, b) : a - b; }

// ---------------------------------------------------------------- brute-force reference
struct RefDensity {
  std::vector<double> rho, omega, divv, curlv, zeta;
};

// rho_i = sum_j m_j W(r_ij, h_i); Omega_i = 1 - dh/drho sum_j m_j dW/dh with
// dh/drho = -h/(3 rho) and dW/dh = -(3 w + q w')/h^4 (Price 2012, eqs. 103-104);
// div v_i = -1/(Omega_i rho_i) sum_j m_j v_ij . grad W_ij(h_i);
// curl v_i = -1/(Omega_i rho_i) sum_j m_j v_ij x grad W_ij(h_i)  (|.| kept);
// zeta_i = dh/drho sum_j m_j dphi_ij/dh,  dphi/dh = G [Phi(q) - M(q)/q]/h^2 (Price & Monaghan 2007).
RefDensity reference_density(const Particles& p, const Box& box, const Kernel& K, double G, bool zeta_on) {
  const std::size_t n = p.size();
  RefDensity r;
  r.rho.assign(n, 0);
  r.omega.assign(n, 0);
  r.divv.assign(n, 0);
  r.curlv.assign(n, 0);
  r.zeta.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const double h = p.h[i];
    double rho = 0, dWdh_sum = 0, dphidh_sum = 0, div = 0;
    Vec3 curl;
    for (std::size_t j = 0; j < n; ++j) {
      const Vec3 d = sep(box, p.pos[i], p.pos[j]);
      const double rr = norm(d);
      const double q = rr / h;
      if (q >= K.support()) continue;
      rho += p.mass[j] * K.w(q) / (h * h * h);
      dWdh_sum += p.mass[j] * (-(3.0 * K.w(q) + q * K.dw(q)) / std::pow(h, 4));
      if (j == i) continue;
      const Vec3 gradW = (K.dw(q) / std::pow(h, 4) / rr) * d;
      const Vec3 vij = p.vel[i] - p.vel[j];
      div += p.mass[j] * dot(vij, gradW);
      curl += p.mass[j] * cross(vij, gradW);
      if (zeta_on) dphidh_sum += p.mass[j] * G * K.dphi_dh(q) / (h * h);
    }
    const double dhdrho = -h / (3.0 * rho);
    r.rho[i] = rho;
    r.omega[i] = 1.0 - dhdrho * dWdh_sum;
    r.divv[i] = -div / (r.omega[i] * rho);
    r.curlv[i] = norm(curl) / (r.omega[i] * rho);
    r.zeta[i] = zeta_on ? dhdrho * dphidh_sum : 0.0;
  }
  return r;
}

struct RefForces {
  std::vector<Vec3> acc, acc_gh;
  std::vector<double> dudt, vsig, scale_a, scale_u;
};

// Momentum and energy equations of the grad-h formulation (Price 2012, eqs. 120-121) with
// the signal-velocity viscosity q_i = -rho_i/2 (alpha_i c_i - beta w) w for w = v_ij.rhat < 0
// (Monaghan 1997, per particle as in Phantom), conductivity (Price 2008) and the grad-h gravity
// term -sum_j m_j/2 [zeta_i/Omega_i grad W(h_i) + zeta_j/Omega_j grad W(h_j)] (PM07 eq. 37).
// Inputs are the code's density-stage arrays (checked separately against reference_density).
RefForces reference_forces(const Particles& p, const Box& box, const Kernel& K, const HydroSettings& s) {
  const std::size_t n = p.size();
  RefForces f;
  f.acc.assign(n, Vec3());
  f.acc_gh.assign(n, Vec3());
  f.dudt.assign(n, 0);
  f.vsig.assign(n, 0);
  f.scale_a.assign(n, 0);
  f.scale_u.assign(n, 0);
  std::vector<double> alpha(n);
  for (std::size_t i = 0; i < n; ++i) {
    alpha[i] = p.alpha[i];
    if (s.balsara) {
      const double a = std::abs(p.divv[i]);
      alpha[i] *= a / (a + p.curlv[i] + 1e-4 * p.cs[i] / p.h[i] + 1e-300);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    f.vsig[i] = p.cs[i];
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const Vec3 d = sep(box, p.pos[i], p.pos[j]);
      const double r = norm(d);
      const double qi = r / p.h[i], qj = r / p.h[j];
      if (qi >= K.support() && qj >= K.support()) continue;
      const Vec3 rhat = d / r;
      const double Fi = K.dw(qi) / std::pow(p.h[i], 4);  // dW/dr at h_i (<= 0)
      const double Fj = K.dw(qj) / std::pow(p.h[j], 4);
      const Vec3 gWi = Fi * rhat, gWj = Fj * rhat;
      const Vec3 vij = p.vel[i] - p.vel[j];
      const double w = dot(vij, rhat);
      double visc_i = 0, visc_j = 0;
      if (w < 0) {
        visc_i = -0.5 * p.rho[i] * (alpha[i] * p.cs[i] - s.beta * w) * w;
        visc_j = -0.5 * p.rho[j] * (alpha[j] * p.cs[j] - s.beta * w) * w;
        f.vsig[i] = std::max(f.vsig[i], p.cs[i] + p.cs[j] - s.beta * w);
      } else {
        f.vsig[i] = std::max(f.vsig[i], p.cs[i] + p.cs[j]);
      }
      const double Ai = (p.pressure[i] + visc_i) / (p.omega[i] * p.rho[i] * p.rho[i]);
      const double Aj = (p.pressure[j] + visc_j) / (p.omega[j] * p.rho[j] * p.rho[j]);
      const Vec3 term = -p.mass[j] * (Ai * gWi + Aj * gWj);
      f.acc[i] += term;
      f.scale_a[i] += norm(term);
      if (s.gravity_grad_h) {
        const Vec3 t = -0.5 * p.mass[j] * (p.zeta[i] / p.omega[i] * gWi + p.zeta[j] / p.omega[j] * gWj);
        f.acc_gh[i] += t;
        f.scale_a[i] += norm(t);
      }
      const double du = p.mass[j] * Ai * dot(vij, gWi);
      f.dudt[i] += du;
      f.scale_u[i] += std::abs(du);
      if (s.conductivity) {
        const double rhobar = 0.5 * (p.rho[i] + p.rho[j]);
        const double vs = s.conductivity_pressure_signal
                              ? std::sqrt(std::abs(p.pressure[i] - p.pressure[j]) / rhobar)
                              : std::abs(w);
        const double dc = p.mass[j] * s.alpha_u * vs * (p.u[i] - p.u[j]) * 0.5 * (Fi + Fj) / rhobar;
        f.dudt[i] += dc;
        f.scale_u[i] += std::abs(dc);
      }
    }
  }
  return f;
}

struct Case {
  std::string kernel;
  int set;  // 0 random periodic, 1 clustered open, 2 jittered lattice periodic
};

std::string set_name(int s) { return s == 0 ? "random_periodic" : s == 1 ? "clustered_open" : "lattice_periodic"; }

Particles make_set(int s, unsigned seed) {
  if (s == 0) return random_periodic(1200, seed);
  if (s == 1) return clustered_open(1200, seed);
  // jittered cubic lattice 10^3 in the periodic unit box
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-0.5, 0.5);
  Particles p;
  const int m = 10;
  p.resize(m * m * m);
  std::size_t k = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j)
      for (int l = 0; l < m; ++l, ++k)
        p.pos[k] = Vec3((i + 0.5 + 0.4 * U(rng)) / m, (j + 0.5 + 0.4 * U(rng)) / m, (l + 0.5 + 0.4 * U(rng)) / m);
  randomise_state(p, seed + 1, 1.0);
  return p;
}

class ReferenceLoops : public ::testing::TestWithParam<Case> {};

// h solved tightly (tolerance tol, at most 100 evaluations) at the kernel's own hfact.
HydroSettings tight_h(const Kernel& K, double tol) {
  HydroSettings hs;
  hs.hfact = K.default_hfact();
  hs.h_tolerance = tol;
  hs.h_max_iterations = 100;
  return hs;
}

// The code's density stage on an open set; its tree is returned for later stages.
Octree solve_density_open(const Hydro& hydro, Particles& p) {
  Octree tree;
  tree.build(p, Box(), hydro.kernel().support());
  hydro.density(p, tree, 0.0);
  return tree;
}

}  // namespace

// The tree code's density stage and forces equal the brute-force reference to round-off, for
// every kernel on random, clustered and periodic sets (as SWIFT's cell tests do); each set
// switches on a different combination of Balsara, conductivity signal and grad-h gravity.
TEST_P(ReferenceLoops, TreeCodeMatchesBruteForce) {
  const Case c = GetParam();
  Kernel K(c.kernel);
  EquationOfState eos;
  eos.type = EosType::Ideal;
  eos.gamma = 5.0 / 3.0;
  HydroSettings hs = tight_h(K, 1e-10);
  hs.viscosity_switch = ViscositySwitch::None;
  hs.beta = 2.0;
  hs.conductivity = true;
  hs.conductivity_pressure_signal = c.set != 1;
  hs.balsara = c.set != 0;
  hs.gravity_grad_h = c.set == 1;
  hs.G = 1.0;
  Hydro hydro(K, eos, hs);
  Particles p = make_set(c.set, 17 + c.set);
  const Box box = c.set == 1 ? Box{} : emden_test::unit_box();
  Octree tree;
  tree.build(p, box, K.support());
  const DensityStats st = hydro.density(p, tree, 0.0);
  ASSERT_EQ(st.unconverged, 0);
  // Some gravity so that acc = hydro + acc_grav is tested as a sum too.
  for (std::size_t i = 0; i < p.size(); ++i) p.acc_grav[i] = Vec3(0.01 * i, -0.02, 0.003 * (i % 5));
  const std::vector<Vec3> grav_before = p.acc_grav;
  hydro.forces(p, tree);

  const RefDensity rd = reference_density(p, box, K, hs.G, hs.gravity_grad_h);
  const RefForces rf = reference_forces(p, box, K, hs);
  const std::size_t n = p.size();
  double max_zeta = 0;
  for (std::size_t i = 0; i < n; ++i) {
    SCOPED_TRACE(c.kernel + " " + set_name(c.set) + " particle " + std::to_string(i));
    ASSERT_NEAR(p.rho[i] / rd.rho[i], 1.0, 1e-12);
    ASSERT_NEAR(p.omega[i], rd.omega[i], 1e-11 * std::abs(rd.omega[i]));
    const double vscale = std::abs(rd.divv[i]) + rd.curlv[i] + 1e-12;
    ASSERT_NEAR(p.divv[i], rd.divv[i], 1e-10 * vscale);
    ASSERT_NEAR(p.curlv[i], rd.curlv[i], 1e-10 * vscale);
    ASSERT_NEAR(p.zeta[i], rd.zeta[i], 1e-11 * std::abs(rd.zeta[i]) + 1e-300);
    max_zeta = std::max(max_zeta, std::abs(rd.zeta[i]));
    // Ideal gas: P = (gamma - 1) rho u, c = sqrt(gamma P / rho).
    ASSERT_NEAR(p.pressure[i], (eos.gamma - 1.0) * p.rho[i] * p.u[i], 1e-14 * p.pressure[i]);
    ASSERT_NEAR(p.cs[i], std::sqrt(eos.gamma * p.pressure[i] / p.rho[i]), 1e-14 * p.cs[i]);
    const Vec3 acc_ref = rf.acc[i] + rf.acc_gh[i] + grav_before[i];
    ASSERT_LT(norm(p.acc[i] - acc_ref), 1e-11 * (rf.scale_a[i] + norm(grav_before[i])));
    ASSERT_LT(norm(p.acc_grav[i] - (grav_before[i] + rf.acc_gh[i])), 1e-11 * (rf.scale_a[i] + norm(grav_before[i])));
    ASSERT_NEAR(p.dudt[i], rf.dudt[i], 1e-11 * rf.scale_u[i]);
    ASSERT_NEAR(p.vsig_max[i], rf.vsig[i], 1e-13 * rf.vsig[i]);
  }
  if (hs.gravity_grad_h) {
    EXPECT_GT(max_zeta, 0.0);
  }
}

namespace {
std::vector<Case> all_cases() {
  std::vector<Case> v;
  for (const std::string& k : Kernel::names())
    for (int s = 0; s < 3; ++s) v.push_back({k, s});
  return v;
}
}  // namespace

INSTANTIATE_TEST_SUITE_P(AllKernelsAndSets, ReferenceLoops, ::testing::ValuesIn(all_cases()),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return info.param.kernel + "_" + set_name(info.param.set);
                         });

class ReferenceKernels : public ::testing::TestWithParam<std::string> {};

// Omega_i = 1 + h_i/(3 rho_i) d rho_i/d h_i (the grad-h term, Price 2012 eq. 104) with the
// derivative taken by a central finite difference of the brute-force density sum.
TEST_P(ReferenceKernels, OmegaEqualsFiniteDifferenceOfDensity) {
  Kernel K(GetParam());
  EquationOfState eos;
  eos.gamma = 5.0 / 3.0;
  Hydro hydro(K, eos, tight_h(K, 1e-10));
  Particles p = clustered_open(800, 5);
  solve_density_open(hydro, p);
  double omega_min = 1e300, omega_max = -1e300;
  for (std::size_t i = 0; i < p.size(); i += 3) {
    auto rho_at = [&](double h) {
      double r = 0;
      for (std::size_t j = 0; j < p.size(); ++j) r += p.mass[j] * K.W(norm(p.pos[i] - p.pos[j]), h);
      return r;
    };
    const double h = p.h[i], dh = 1e-4 * h;
    const double drho_dh = (rho_at(h + dh) - rho_at(h - dh)) / (2 * dh);
    const double omega_fd = 1.0 + h / (3.0 * rho_at(h)) * drho_dh;
    EXPECT_NEAR(p.omega[i], omega_fd, 2e-6) << GetParam() << " particle " << i;
    omega_min = std::min(omega_min, omega_fd);
    omega_max = std::max(omega_max, omega_fd);
  }
  // The set is irregular enough that Omega differs from 1 both ways (a test that sees it).
  EXPECT_LT(omega_min, 0.97);
  EXPECT_GT(omega_max, 1.03);
}

// On a cubic lattice (cubic point symmetry) the SPH estimates of div v and curl v with the
// Omega factor are exact for a linear field v = A x + v0: interior particles must give
// tr A and |curl| = |(A32 - A23, A13 - A31, A21 - A12)| to round-off; and d(div v)/dt is the
// difference of two such fields over dt.
TEST_P(ReferenceKernels, DivergenceAndCurlOfLinearFieldsAreExact) {
  Kernel K(GetParam());
  EquationOfState eos;
  eos.gamma = 5.0 / 3.0;
  Hydro hydro(K, eos, tight_h(K, 1e-12));
  const int n = 14;
  const double dx = 0.1;
  Particles p = cubic_lattice_open(n, dx);
  const double A1[3][3] = {{0.7, -1.3, 0.4}, {0.9, -0.2, 2.1}, {-0.5, 0.3, 1.1}};
  const double A2[3][3] = {{-0.4, 0.6, 1.5}, {-0.8, -1.2, 0.2}, {0.7, 0.1, -0.9}};
  auto set_field = [&](const double A[3][3]) {
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec3 x = p.pos[i];
      p.vel[i] = Vec3(A[0][0] * x.x + A[0][1] * x.y + A[0][2] * x.z + 0.3,
                      A[1][0] * x.x + A[1][1] * x.y + A[1][2] * x.z - 0.2,
                      A[2][0] * x.x + A[2][1] * x.y + A[2][2] * x.z + 0.1);
    }
  };
  auto curl_of = [](const double A[3][3]) {
    return std::sqrt(std::pow(A[2][1] - A[1][2], 2) + std::pow(A[0][2] - A[2][0], 2) + std::pow(A[1][0] - A[0][1], 2));
  };
  const double tr1 = A1[0][0] + A1[1][1] + A1[2][2], tr2 = A2[0][0] + A2[1][1] + A2[2][2];
  set_field(A1);
  Octree tree = solve_density_open(hydro, p);
  // Interior: the whole support (<= 3.2 dx for every kernel at its default hfact) in the lattice.
  const double margin = 3.6 * dx, top = (n - 1) * dx - margin;
  auto interior = [&](const Vec3& x) {
    return x.x > margin && x.y > margin && x.z > margin && x.x < top && x.y < top && x.z < top;
  };
  int checked = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!interior(p.pos[i])) continue;
    ASSERT_LT(K.support() * p.h[i], margin);
    EXPECT_NEAR(p.divv[i], tr1, 1e-11) << GetParam() << " particle " << i;
    EXPECT_NEAR(p.curlv[i], curl_of(A1), 1e-11) << GetParam() << " particle " << i;
    ++checked;
  }
  EXPECT_GT(checked, 100);
  const double dt = 0.01;
  set_field(A2);
  hydro.density(p, tree, dt);
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!interior(p.pos[i])) continue;
    EXPECT_NEAR(p.divv[i], tr2, 1e-11) << GetParam() << " particle " << i;
    EXPECT_NEAR(p.curlv[i], curl_of(A2), 1e-11) << GetParam() << " particle " << i;
    EXPECT_NEAR(p.ddivv_dt[i], (tr2 - tr1) / dt, 1e-8) << GetParam() << " particle " << i;
  }
}

// Pair symmetry of every pairwise term separately (pressure, viscosity, conductivity, the
// grad-h gravity term): on a clustered set of unequal particles each term alone conserves momentum (sum m a = 0) and, for the hydro terms, energy
// (sum m (v.a + du/dt) = 0) to round-off.
TEST_P(ReferenceKernels, EveryPairwiseTermIsAntisymmetric) {
  Kernel K(GetParam());
  EquationOfState eos;
  eos.gamma = 5.0 / 3.0;
  for (int term = 0; term < 4; ++term) {
    for (int pair_only = 0; pair_only < 1; ++pair_only) {
      HydroSettings hs = tight_h(K, 1e-10);
      hs.viscosity_switch = ViscositySwitch::None;
      hs.conductivity = term == 2;
      hs.gravity_grad_h = term == 3;
      hs.beta = term == 1 ? 2.0 : 0.0;
      Hydro hydro(K, eos, hs);
      Particles p = clustered_open(600, 23 + pair_only);
      const Octree tree = solve_density_open(hydro, p);
      const std::size_t n = p.size();
      for (std::size_t i = 0; i < n; ++i) {
        if (term == 0) p.alpha[i] = 0.0;                       // pressure only
        if (term >= 2) p.alpha[i] = 0.0;
      }
      hydro.forces(p, tree);
      std::vector<Vec3> a = p.acc;
      std::vector<double> du = p.dudt;
      if (term >= 1) {  // isolate the term: the same call without it (pressure alone)
        std::vector<double> alpha = p.alpha;
        HydroSettings h0 = hs;
        h0.conductivity = false;
        h0.gravity_grad_h = false;
        h0.beta = 0.0;
        Hydro base(K, eos, h0);
        std::fill(p.alpha.begin(), p.alpha.end(), 0.0);
        std::fill(p.acc_grav.begin(), p.acc_grav.end(), Vec3());
        base.forces(p, tree);
        for (std::size_t i = 0; i < n; ++i) a[i] -= p.acc[i], du[i] -= p.dudt[i];
        p.alpha = alpha;
      }
      Vec3 P, L;
      double dE = 0, scale = 0, escale = 0;
      for (std::size_t i = 0; i < n; ++i) {
        P += p.mass[i] * a[i];
        L += p.mass[i] * cross(p.pos[i], a[i]);
        scale += p.mass[i] * norm(a[i]) * (1.0 + norm(p.pos[i]));
        dE += p.mass[i] * (dot(p.vel[i], a[i]) + du[i]);
        escale += p.mass[i] * (std::abs(dot(p.vel[i], a[i])) + std::abs(du[i]));
      }
      SCOPED_TRACE(GetParam() + " term " + std::to_string(term));
      ASSERT_GT(term == 2 ? escale : scale, 0.0) << "the term is not exercised";  // conduction: du/dt only
      EXPECT_LE(norm(P), 1e-13 * scale);
      EXPECT_LE(norm(L), 1e-12 * scale);
      if (term < 3) { EXPECT_LT(std::abs(dE), 1e-13 * escale); }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllKernels, ReferenceKernels, ::testing::ValuesIn(Kernel::names()));
