// Self-gravity: softened pair force and potential against the analytic cubic-spline
// (M4) formulae, tree against direct summation, potential energies of uniform and Plummer
// spheres, momentum and angular-momentum conservation, thread-count reproducibility.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "gravity/gravity.hpp"
#include "util/simd_level.hpp"

using namespace emden;

namespace {

constexpr double kPi = 3.14159265358979323846;

// ---- cubic spline (M4, support 2h) softening, written out from Price & Monaghan (2007)
// (and Monaghan & Lattanzio 1985 / GADGET): the magnitude of the softened attraction
// G m F(r, h) and the softened potential G m P(r, h), piecewise in q = r/h.
double m4_force(double r, double h) {  // F = M(q)/r^2
  const double q = r / h;
  if (q < 1) return (4. / 3 * q - 6. / 5 * std::pow(q, 3) + 0.5 * std::pow(q, 4)) / (h * h);
  if (q < 2)
    return (8. / 3 * q - 3 * q * q + 6. / 5 * std::pow(q, 3) - 1. / 6 * std::pow(q, 4) - 1. / (15 * q * q)) / (h * h);
  return 1 / (r * r);
}
double m4_pot(double r, double h) {  // phi = G m P
  const double q = r / h;
  if (q < 1) return (2. / 3 * q * q - 3. / 10 * std::pow(q, 4) + 1. / 10 * std::pow(q, 5) - 7. / 5) / h;
  if (q < 2)
    return (4. / 3 * q * q - q * q * q + 3. / 10 * std::pow(q, 4) - 1. / 30 * std::pow(q, 5) - 8. / 5 + 1. / (15 * q)) / h;
  return -1 / r;
}

Particles make(int n) {
  Particles p;
  p.resize(n);
  for (int i = 0; i < n; ++i) p.id[i] = i + 1;
  return p;
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> N(0.0, 1.0);
  for (;;) {
    Vec3 v(N(rng), N(rng), N(rng));
    const double r = norm(v);
    if (r > 1e-12) return v / r;
  }
}

// h_i = 1.2 (m / rho(x_i))^(1/3) from the analytic density.
template <class Rho>
void set_h(Particles& p, Rho rho) {
  for (std::size_t i = 0; i < p.size(); ++i) p.h[i] = 1.2 * std::cbrt(p.mass[i] / rho(p.pos[i]));
}

Particles uniform_cube(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Particles p = make(n);
  for (int i = 0; i < n; ++i) {
    p.pos[i] = Vec3(U(rng), U(rng), U(rng));
    p.mass[i] = 1.0 / n;
  }
  set_h(p, [](const Vec3&) { return 1.0; });
  return p;
}

Particles uniform_sphere(int n, unsigned seed, double R = 1.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Particles p = make(n);
  for (int i = 0; i < n; ++i) {
    Vec3 x;
    do x = Vec3(U(rng), U(rng), U(rng));
    while (norm2(x) >= 1.0);
    p.pos[i] = x * R;
    p.mass[i] = 1.0 / n;
  }
  const double rho = 1.0 / (4. / 3 * kPi * R * R * R);
  set_h(p, [rho](const Vec3&) { return rho; });
  return p;
}

// Plummer sphere(s): `clumps` clumps of scale radius a, centres uniform in the unit
// sphere (one clump: at the origin); radii truncated at rmax (0: no truncation).
Particles plummer(int n, int clumps, double a, double rmax, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<Vec3> centre(clumps);
  for (int c = 0; c < clumps && clumps > 1; ++c) {
    do centre[c] = Vec3(2 * U(rng) - 1, 2 * U(rng) - 1, 2 * U(rng) - 1);
    while (norm2(centre[c]) >= 1.0);
  }
  Particles p = make(n);
  for (int i = 0; i < n; ++i) {
    double r;
    do {
      double u;
      do u = U(rng);
      while (u <= 0.0);
      r = a / std::sqrt(std::pow(u, -2.0 / 3.0) - 1.0);
    } while (rmax > 0 && r > rmax);
    p.pos[i] = centre[i % clumps] + random_unit(rng) * r;
    p.mass[i] = 1.0 / n;
  }
  const double mc = 1.0 / clumps;
  set_h(p, [&](const Vec3& x) {
    double rho = 0;
    for (const Vec3& c : centre) rho += 3 * mc / (4 * kPi * a * a * a) * std::pow(1 + norm2(x - c) / (a * a), -2.5);
    return rho;
  });
  return p;
}

struct ErrorStats {
  double median = 0, p99 = 0, max = 0, ipp = 0;
};

// p: Morton-sorted by `tree`; ref: p with the direct-summation accelerations.
ErrorStats tree_vs_direct(Particles p, const Octree& tree, const Particles& ref, const GravitySettings& s,
                          const Kernel& K = Kernel("cubic")) {
  Gravity grav(K, s);
  const GravityStats st = grav.compute(p, tree);
  std::vector<double> e(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) e[i] = norm(p.acc_grav[i] - ref.acc_grav[i]) / norm(ref.acc_grav[i]);
  std::sort(e.begin(), e.end());
  ErrorStats r;
  r.median = e[e.size() / 2];
  r.p99 = e[static_cast<std::size_t>(0.99 * (e.size() - 1))];
  r.max = e.back();
  r.ipp = st.interactions_per_particle;
  return r;
}

}  // namespace

// ---------------------------------------------------------------- pair force and potential

TEST(Gravity, TwoParticlesMatchCubicSplineSoftening) {
  const Kernel K("cubic");
  const double G = 1.3, m1 = 2.0;
  const Vec3 dir = Vec3(1, -2, 0.5) / norm(Vec3(1, -2, 0.5));
  // (softening, h0, h1): fixed softening, equal adaptive h, unequal adaptive h.
  struct Case { double eps, h0, h1; };
  for (const Case c : {Case{0.3, 5.0, 7.0}, Case{0, 0.7, 0.7}, Case{0, 0.5, 1.1}}) {
    GravitySettings s;
    s.G = G;
    s.softening = c.eps;
    Gravity grav(K, s);
    const double h0 = c.eps > 0 ? c.eps : c.h0, h1 = c.eps > 0 ? c.eps : c.h1;
    for (int k = 1; k <= 300; ++k) {
      const double r = 3.0 * std::max(h0, h1) * k / 300.0;
      Particles p = make(2);
      p.pos[0] = Vec3(0.1, 0.2, 0.3);
      p.pos[1] = p.pos[0] + dir * r;
      p.mass[0] = 0.5;
      p.mass[1] = m1;
      p.h[0] = c.h0;
      p.h[1] = c.h1;
      grav.compute_direct(p);
      const double F = G * m1 * 0.5 * (m4_force(r, h0) + m4_force(r, h1));
      const double P = G * m1 * 0.5 * (m4_pot(r, h0) + m4_pot(r, h1));
      const Vec3 expect = dir * F;
      EXPECT_LT(norm(p.acc_grav[0] - expect), 1e-12 * F) << "r=" << r << " eps=" << c.eps;
      EXPECT_NEAR(p.potential[0], P, 1e-12 * std::abs(P)) << "r=" << r;
      // Newton's third law, specific acceleration scaled by the masses.
      EXPECT_LT(norm(p.acc_grav[1] * p.mass[1] + p.acc_grav[0] * p.mass[0]), 1e-14 * F);
      if (r >= 2 * std::max(h0, h1)) {
        EXPECT_NEAR(norm(p.acc_grav[0]), G * m1 / (r * r), 1e-14 * G * m1 / (r * r));
        EXPECT_NEAR(p.potential[0], -G * m1 / r, 1e-14 * G * m1 / r);
      }
      // The tree code sums softened pairs exactly as direct summation does.
      Particles t = p;
      Octree tree;
      tree.build(t, Box{}, K.support());
      grav.compute(t, tree);
      for (int i = 0; i < 2; ++i) {
        const int j = t.id[i] == 1 ? 0 : 1;  // t is Morton-sorted
        EXPECT_LT(norm(t.acc_grav[i] - p.acc_grav[j]), 1e-13 * F);
        EXPECT_NEAR(t.potential[i], p.potential[j], 1e-13 * std::abs(P));
      }
      // -dphi/dr = F by central differences of the potential.
      const double d = 1e-5 * std::min(h0, h1);
      double phi[2];
      for (int sgn = 0; sgn < 2; ++sgn) {
        Particles q = p;
        q.pos[1] = q.pos[0] + dir * (r + (sgn ? d : -d));
        grav.compute_direct(q);
        phi[sgn] = q.potential[0];
      }
      const double dphidr = (phi[1] - phi[0]) / (2 * d);
      EXPECT_NEAR(dot(p.acc_grav[0], dir), dphidr, 1e-6 * F + 1e-9 * G * m1 / (h0 * h0)) << "r=" << r;
    }
  }
}

TEST(Gravity, CoincidentParticlesHaveNoForceAndFinitePotential) {
  const Kernel K("cubic");
  Gravity grav(K, GravitySettings{});
  Particles p = make(2);
  p.pos[0] = p.pos[1] = Vec3(1, 1, 1);
  p.mass[0] = p.mass[1] = 1;
  p.h[0] = p.h[1] = 0.5;
  grav.compute_direct(p);
  EXPECT_EQ(norm(p.acc_grav[0]), 0.0);
  EXPECT_NEAR(p.potential[0], -1.4 / 0.5, 1e-14);  // Phi(0) = 7/5 for M4
  Octree tree;
  tree.build(p, Box{}, K.support());
  grav.compute(p, tree);
  EXPECT_EQ(norm(p.acc_grav[0]), 0.0);
  EXPECT_NEAR(p.potential[1], -1.4 / 0.5, 1e-14);

  // A lone particle feels nothing (no self term); no particles is no work.
  Particles one = make(1);
  one.pos[0] = Vec3(0.3, 0.2, 0.1);
  one.mass[0] = 1;
  one.h[0] = 0.1;
  tree.build(one, Box{}, K.support());
  grav.compute(one, tree);
  EXPECT_EQ(norm(one.acc_grav[0]), 0.0);
  EXPECT_EQ(one.potential[0], 0.0);
  Particles none;
  tree.build(none, Box{}, K.support());
  EXPECT_EQ(grav.compute(none, tree).interactions_per_particle, 0.0);
}

// ---------------------------------------------------------------- tree against direct

// Bounds from the order of the multipole expansion, not from measured figures: with nodes
// expanded to the quadrupole about their centre of mass, the first neglected term is the
// octupole, so the relative force error falls at least as theta^3 (measured medians: order
// 3.1-4.4).  Halving theta must divide the median error by at least 2^2.5 = 5.7: a
// monopole-only tree is of order 2 (ratio 4; seen on the clustered set, measured 2.0-2.3 --
// the cells of the uniform sets have almost no quadrupole) and a centre of mass misplaced to
// the box centre leaves a dipole, order 1 (ratio 2); both fail.  Also: the error grows and the
// cost falls with theta, and at the default theta = 0.5 the 99th percentile is below 1%.
TEST(Gravity, TreeMatchesDirectSummation) {
  std::vector<std::pair<const char*, Particles>> sets;
  sets.push_back({"uniform cube", uniform_cube(5000, 11)});
  sets.push_back({"uniform sphere", uniform_sphere(5000, 12)});
  sets.push_back({"plummer clumps", plummer(5000, 6, 0.08, 0.8, 13)});
  const double thetas[6] = {0.2, 0.25, 0.4, 0.5, 0.7, 1.0};
  for (auto& [name, p] : sets) {
    Octree tree;
    tree.build(p, Box{}, 2.0);
    Particles ref = p;
    Gravity(Kernel("cubic"), GravitySettings{}).compute_direct(ref);
    ErrorStats e[2][6];
    for (int order : {2, 3}) {
      ErrorStats* eo = e[order - 2];
      for (int k = 0; k < 6; ++k) {
        GravitySettings s;
        s.relative = false;
        s.order = order;
        s.theta = thetas[k];
        eo[k] = tree_vs_direct(p, tree, ref, s);
        std::printf("  %-15s order %d theta %.2f: median %.2e  p99 %.2e  max %.2e  interactions/particle %.0f\n",
                    name, order, thetas[k], eo[k].median, eo[k].p99, eo[k].max, eo[k].ipp);
        if (k > 0) {
          EXPECT_GT(eo[k].median, eo[k - 1].median) << name << ": error must grow with theta";
          EXPECT_LT(eo[k].ipp, eo[k - 1].ipp) << name << ": cost must fall with theta";
        }
      }
      const double order_02_04 = std::log2(eo[2].median / eo[0].median);
      const double order_025_05 = std::log2(eo[3].median / eo[1].median);
      std::printf("  %-15s order %d: error order in theta: %.2f (0.2 -> 0.4), %.2f (0.25 -> 0.5)\n", name, order,
                  order_02_04, order_025_05);
      // The truncation error of an order-p expansion goes as theta^(p+1), less cleanly here
      // than for one node (MultipoleErrorFallsAtTheExpansionOrder): theta also changes the
      // lists.  Measured: 3.1-4.4 (quadrupole), 3.1-5.4 (octupole).
      EXPECT_GT(order_02_04, order == 2 ? 2.5 : 2.8) << name;
      EXPECT_GT(order_025_05, order == 2 ? 2.5 : 2.8) << name;
      EXPECT_LT(eo[3].p99, 1e-2) << name << " at theta = 0.5";
    }
    for (int k = 0; k < 6; ++k)  // same lists, one more term
      EXPECT_LT(e[1][k].median, 0.7 * e[0][k].median) << name << " theta " << thetas[k];
  }
}

// One node's field far away: a lumpy cluster of random masses acting on a distant particle
// through a single accepted node, whose moments are assembled from its children's (the
// parallel-axis shifts).  The relative error must fall as (size / R)^(p+1) for order p --
// a factor 8 (quadrupole) or 16 (octupole) per doubling of R -- and so would not, were any
// moment or shift wrong (a wrong octupole leaves the octupole run at a factor 8).
TEST(Gravity, MultipoleErrorFallsAtTheExpansionOrder) {
  const Kernel K("cubic");
  const int nc = 400;
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const Vec3 dir = Vec3(1.0, 0.7, 0.4) / norm(Vec3(1.0, 0.7, 0.4));
  for (int order : {2, 3}) {
    double err_a[3], err_p[3];
    const double Rs[3] = {8, 16, 32};
    for (int r = 0; r < 3; ++r) {
      std::mt19937_64 rr(7);  // the same cluster at every distance
      Particles p = make(nc + 1);
      for (int i = 0; i < nc; ++i) {
        p.pos[i] = Vec3(U(rr), U(rr) * 0.8, U(rr) * 0.6);
        if (i % 7 == 0) p.pos[i] = Vec3(0.9, 0.1, 0.5) + (p.pos[i] - Vec3(0.5, 0.4, 0.3)) * 0.1;  // a lump
        p.mass[i] = 0.5 + U(rr);
        p.h[i] = 1e-3;
      }
      p.pos[nc] = Vec3(0.5, 0.4, 0.3) + dir * Rs[r];
      p.mass[nc] = 1e-3;
      p.h[nc] = 1e-3;
      Octree tree;
      tree.build(p, Box{}, K.support());
      Particles ref = p;
      GravitySettings s;
      s.relative = false;
      s.theta = 1.0;
      s.order = order;
      Gravity g(K, s);
      g.compute_direct(ref);
      const GravityStats st = g.compute(p, tree);
      std::size_t t = 0;
      while (p.id[t] != static_cast<std::uint64_t>(nc + 1)) ++t;
      err_a[r] = norm(p.acc_grav[t] - ref.acc_grav[t]) / norm(ref.acc_grav[t]);
      err_p[r] = std::abs(p.potential[t] - ref.potential[t]) / std::abs(ref.potential[t]);
      EXPECT_GT(st.node_interactions, 0) << "the cluster must act as a node";
    }
    for (int r = 0; r + 1 < 3; ++r) {
      const double oa = std::log2(err_a[r] / err_a[r + 1]), op = std::log2(err_p[r] / err_p[r + 1]);
      std::printf("  order %d, R %2.0f -> %2.0f: |da|/|a| %.2e -> %.2e (order %.2f), |dphi|/|phi| %.2e -> %.2e (order %.2f)\n",
                  order, Rs[r], Rs[r + 1], err_a[r], err_a[r + 1], oa, err_p[r], err_p[r + 1], op);
      EXPECT_NEAR(oa, order + 1, 0.4) << "acceleration, order " << order;
      EXPECT_NEAR(op, order + 1, 0.4) << "potential, order " << order;
    }
  }
}

// Other tree shapes: one particle per leaf, big leaves (groups split into SIMD chunks), and
// a pile of coincident particles (one deep leaf of 100 at the same point).
TEST(Gravity, TreeHandlesLeafSizesAndCoincidentParticles) {
  const Kernel K("cubic");
  for (int leaf_size : {1, 48, 200}) {
    Particles p = plummer(3000, 3, 0.1, 0.8, 91);
    for (int i = 0; i < 100; ++i) p.pos[i] = Vec3(0.25, 0.25, 0.25);
    Octree tree(leaf_size);
    tree.build(p, Box{}, K.support());
    Particles ref = p;
    Gravity(K, GravitySettings{}).compute_direct(ref);
    const ErrorStats e = tree_vs_direct(p, tree, ref, GravitySettings{});
    std::printf("  leaf size %3d: median %.2e  p99 %.2e  max %.2e  interactions/particle %.0f\n", leaf_size, e.median,
                e.p99, e.max, e.ipp);
    EXPECT_LT(e.p99, 1e-3) << leaf_size;
    EXPECT_LT(e.max, 1e-2) << leaf_size;
  }
}

TEST(Gravity, RelativeCriterionAfterFirstCall) {
  const Kernel K("cubic");
  Particles p0 = plummer(5000, 6, 0.08, 0.8, 21);
  Octree tree;
  tree.build(p0, Box{}, K.support());
  Particles ref = p0;
  Gravity(K, GravitySettings{}).compute_direct(ref);
  // Bounds: the quadrupole's measured errors (5.7e-6, 3.2e-5, 9.5e-5) with some
  // room; the octupole (the default; measured 1.8e-6, 9.7e-6, 2.1e-5, with the same lists)
  // must stay below half the quadrupole's.
  struct Bound {
    int order;
    double median, p99, max;
  };
  for (const Bound b : {Bound{2, 1.5e-5, 8e-5, 3e-4}, Bound{3, 2.8e-6, 1.6e-5, 4.7e-5}}) {
    Particles p = p0;
    GravitySettings s;
    s.relative = true;
    s.error_tolerance = 0.002;
    s.order = b.order;
    Gravity grav(K, s);
    grav.compute(p, tree);  // no |a_old| yet: geometric fallback
    const GravityStats st = grav.compute(p, tree);
    std::vector<double> e(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) e[i] = norm(p.acc_grav[i] - ref.acc_grav[i]) / norm(ref.acc_grav[i]);
    std::sort(e.begin(), e.end());
    std::printf("  relative 0.002, order %d: median %.2e p99 %.2e max %.2e  interactions/particle %.0f\n", b.order,
                e[e.size() / 2], e[e.size() * 99 / 100], e.back(), st.interactions_per_particle);
    EXPECT_LT(e[e.size() / 2], b.median) << b.order;
    EXPECT_LT(e[e.size() * 99 / 100], b.p99) << b.order;
    EXPECT_LT(e.back(), b.max) << b.order;
    EXPECT_LT(st.interactions_per_particle, 0.5 * p.size());
  }
}

// ---------------------------------------------------------------- potential energy

TEST(Gravity, PotentialEnergyOfUniformSphere) {
  const Kernel K("cubic");
  const double R = 2.0, M = 3.0, G = 0.7;
  Particles p = uniform_sphere(20000, 31, R);
  for (double& m : p.mass) m = M / p.size();
  GravitySettings s;
  s.G = G;
  s.softening = 1e-6 * R;
  Octree tree;
  tree.build(p, Box{}, K.support());
  Gravity grav(K, s);
  grav.compute(p, tree);
  const double expect = -0.6 * G * M * M / R;
  std::printf("  uniform sphere: E_pot / (-3/5 G M^2/R) = %.5f\n", Gravity::potential_energy(p) / expect);
  EXPECT_NEAR(Gravity::potential_energy(p) / expect, 1.0, 0.01);
  // The potential at the centre of a uniform sphere is -3/2 GM/R: check the innermost particle.
  std::size_t c = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (norm2(p.pos[i]) < norm2(p.pos[c])) c = i;
  EXPECT_NEAR(p.potential[c] / (-1.5 * G * M / R), 1.0, 0.02);
}

TEST(Gravity, PotentialEnergyOfPlummerSphere) {
  const Kernel K("cubic");
  const double a = 0.5;
  Particles p = plummer(20000, 1, a, 0.0, 41);
  GravitySettings s;
  s.softening = 1e-6;
  Octree tree;
  tree.build(p, Box{}, K.support());
  Gravity grav(K, s);
  grav.compute(p, tree);
  const double expect = -3 * kPi / 32 / a;
  std::printf("  Plummer sphere: E_pot / (-3 pi/32 G M^2/a) = %.5f\n", Gravity::potential_energy(p) / expect);
  EXPECT_NEAR(Gravity::potential_energy(p) / expect, 1.0, 0.02);
}

// ---------------------------------------------------------------- conservation

TEST(Gravity, DirectSumConservesMomentumAndAngularMomentum) {
  const Kernel K("cubic");
  Particles p = plummer(1500, 3, 0.1, 0.8, 51);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(0.5, 2.0);
  for (double& m : p.mass) m *= U(rng);  // unequal masses
  Gravity grav(K, GravitySettings{});
  grav.compute_direct(p);
  Vec3 P, L;
  double sP = 0, sL = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    P += p.acc_grav[i] * p.mass[i];
    L += cross(p.pos[i], p.acc_grav[i]) * p.mass[i];
    sP += p.mass[i] * norm(p.acc_grav[i]);
    sL += p.mass[i] * norm(p.pos[i]) * norm(p.acc_grav[i]);
  }
  std::printf("  direct: |sum m a| / sum m|a| = %.2e, |sum m x x a| / sum m|x||a| = %.2e\n", norm(P) / sP, norm(L) / sL);
  EXPECT_LT(norm(P) / sP, 1e-13);
  EXPECT_LT(norm(L) / sL, 1e-13);
}

TEST(Gravity, TreeMomentumErrorIsSmall) {
  const Kernel K("cubic");
  for (double theta : {0.5, 0.7}) {
    Particles p = plummer(5000, 6, 0.08, 0.8, 61);
    Octree tree;
    tree.build(p, Box{}, K.support());
    GravitySettings s;
    s.theta = theta;
    Gravity grav(K, s);
    grav.compute(p, tree);
    Vec3 P;
    double sP = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      P += p.acc_grav[i] * p.mass[i];
      sP += p.mass[i] * norm(p.acc_grav[i]);
    }
    std::printf("  tree theta %.1f: |sum m a| / sum m|a| = %.2e\n", theta, norm(P) / sP);
    EXPECT_LT(norm(P) / sP, 1e-3);
  }
}

// ---------------------------------------------------------------- reproducibility

TEST(Gravity, BitwiseIdenticalForOneAndTwoThreads) {
  const Kernel K("cubic");
  const int saved = omp_get_max_threads();
  for (int variant = 0; variant < 4; ++variant) {
    const bool relative = variant & 1;
    Particles base = plummer(6000, 5, 0.1, 0.8, 71);  // above the serial threshold (4096)
    Octree tree;
    tree.build(base, Box{}, K.support());
    GravitySettings s;
    s.relative = relative;
    s.order = variant < 2 ? 2 : 3;
    std::vector<Particles> out;
    for (int threads : {1, 2}) {
      omp_set_num_threads(threads);
      Particles p = base;
      Gravity grav(K, s);
      grav.compute(p, tree);
      grav.compute(p, tree);  // the relative criterion uses the first call's |a|
      out.push_back(p);
      if (!relative) {
        Particles d = base;
        d.resize(1500);  // direct summation: a subset is enough
        grav.compute_direct(d);
        out.push_back(d);
      }
    }
    omp_set_num_threads(saved);
    const int per = relative ? 1 : 2;
    for (int k = 0; k < per; ++k) {
      const Particles& a = out[k];
      const Particles& b = out[k + per];
      ASSERT_EQ(a.size(), b.size());
      EXPECT_EQ(0, std::memcmp(a.acc_grav.data(), b.acc_grav.data(), a.size() * sizeof(Vec3)));
      EXPECT_EQ(0, std::memcmp(a.potential.data(), b.potential.data(), a.size() * sizeof(double)));
    }
  }
}

TEST(Gravity, BitwiseIdenticalForEverySimdPath) {
  // SSE2, AVX2 and AVX-512 inner loops (those this CPU has) give the same bits.
  const Kernel K("cubic");
  Particles base = plummer(3000, 4, 0.1, 0.8, 81);
  Octree tree;
  tree.build(base, Box{}, K.support());
  const int saved = simd::level();
  for (int order : {2, 3}) {
    GravitySettings s;
    s.order = order;
    std::vector<Particles> out;
    for (int level = 0; level <= simd::max_level(); ++level) {
      simd::set_level(level);
      ASSERT_EQ(simd::level(), level);
      Particles p = base;
      Gravity g(K, s);
      g.compute(p, tree);
      g.compute(p, tree);  // the relative criterion (the default) after the first call
      out.push_back(p);
    }
    simd::set_level(saved);
    std::printf("  order %d: SIMD levels compared: %zu\n", order, out.size());
    for (std::size_t k = 1; k < out.size(); ++k) {
      EXPECT_EQ(0, std::memcmp(out[0].acc_grav.data(), out[k].acc_grav.data(), base.size() * sizeof(Vec3))) << k;
      EXPECT_EQ(0, std::memcmp(out[0].potential.data(), out[k].potential.data(), base.size() * sizeof(double))) << k;
    }
  }
}

TEST(Gravity, BatchedWalkGivesEveryGroupTheListsOfItsOwnWalk) {
  // Groups walked 8 (or 3) at a time, one SIMD lane each, against the scalar walk of one
  // group at a time (lanes = 1): the same bits on every SIMD path, for every particle, for
  // all and for an active subset, within a work range, and with lanes of a batch on different
  // criteria (a group with a zero |a_old| uses the geometric test, its neighbours the
  // relative one).
  const Kernel K("cubic");
  Particles base = plummer(5000, 5, 0.1, 0.8, 91);
  Octree tree;
  tree.build(base, Box{}, K.support());
  std::vector<unsigned char> active(base.size());
  for (std::size_t i = 0; i < base.size(); ++i) active[i] = (i % 7 == 0) || (i > 2000 && i < 2600);
  struct LevelGuard {  // the SIMD level back to the default even when an assertion returns
    int saved = simd::level();
    ~LevelGuard() { simd::set_level(saved); }
  } guard;
  int compared = 0;
  for (int order : {2, 3}) {
    GravitySettings s;
    s.order = order;
    for (int level = 0; level <= simd::max_level(); ++level) {
      simd::set_level(level);
      for (int variant = 0; variant < 3; ++variant) {
        const unsigned char* act = variant == 1 ? active.data() : nullptr;
        WorkRange range;
        if (variant == 2) range.begin = 1000, range.end = 4000;  // (not group starts: fine here)
        std::vector<Particles> out;
        for (int lanes : {1, 3, 8}) {
          Particles p = base;
          Gravity g(K, s);
          g.set_walk_lanes(lanes);
          g.compute(p, tree);
          for (std::size_t i = 0; i < p.size(); i += 97) p.acc_grav[i] = Vec3();  // geometric groups
          g.compute(p, tree, act, range);
          out.push_back(p);
        }
        for (std::size_t k = 1; k < out.size(); ++k) {
          EXPECT_EQ(0, std::memcmp(out[0].acc_grav.data(), out[k].acc_grav.data(), base.size() * sizeof(Vec3)))
              << "order " << order << " level " << level << " variant " << variant << " batch " << k;
          EXPECT_EQ(0, std::memcmp(out[0].potential.data(), out[k].potential.data(), base.size() * sizeof(double)));
          ++compared;
        }
      }
    }
  }
  std::printf("  batched walks compared with the scalar walk: %d\n", compared);
}

// ---------------------------------------------------------------- settings and errors

TEST(Gravity, PeriodicBoxIsRejected) {
  const Kernel K("cubic");
  Particles p = uniform_cube(100, 3);
  Box box;
  box.periodic = true;
  box.hi = Vec3(1, 1, 1);
  Octree tree;
  tree.build(p, box, K.support());
  Gravity grav(K, GravitySettings{});
  EXPECT_THROW(grav.compute(p, tree), InputError);
}

TEST(Gravity, SettingsFromParams) {
  Params prm;
  GravitySettings s = GravitySettings::from_params(prm);
  EXPECT_EQ(s.G, 1.0);
  EXPECT_FALSE(s.direct);
  EXPECT_TRUE(s.relative);
  EXPECT_EQ(s.order, 3);
  EXPECT_EQ(s.error_tolerance, 0.002);
  EXPECT_EQ(s.theta, 0.5);
  EXPECT_EQ(s.softening, 0.0);
  prm.set("gravity.solver", std::string("direct"));
  prm.set("gravity.criterion", std::string("geometric"));
  prm.set("gravity.multipole_order", std::int64_t{2});
  prm.set("gravity.softening", 0.01);
  prm.set("gravity.G", 2.5);
  s = GravitySettings::from_params(prm);
  EXPECT_TRUE(s.direct);
  EXPECT_FALSE(s.relative);
  EXPECT_EQ(s.order, 2);
  EXPECT_EQ(s.softening, 0.01);
  EXPECT_EQ(s.G, 2.5);

  Params bad;
  bad.set("gravity.criterion", std::string("relative"));
  bad.set("gravity.error_tolerance", 0.0);
  EXPECT_THROW(GravitySettings::from_params(bad), InputError);
  Params bad2;
  bad2.set("gravity.theta", 0.0);
  EXPECT_THROW(GravitySettings::from_params(bad2), InputError);
}

