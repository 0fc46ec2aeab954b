// Lattices and the initial-condition generators: counts, densities, geometry, energies.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "sph/kernel.hpp"
#include "ics/lattice.hpp"
#include "util/box.hpp"
#include "util/params.hpp"

using namespace emden;

namespace {

constexpr double kPi = 3.14159265358979323846;

Box periodic_box(const Vec3& lo, const Vec3& hi) {
  Box b;
  b.periodic = true;
  b.lo = lo;
  b.hi = hi;
  return b;
}

// Smallest pair separation (minimum image in a periodic box), O(N^2): small N only.
double min_pair_distance(const std::vector<Vec3>& pts, const Box& box) {
  double dmin2 = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = i + 1; j < pts.size(); ++j)
      dmin2 = std::min(dmin2, norm2(box.separation(pts[i], pts[j])));
  return std::sqrt(dmin2);
}

bool all_inside(const std::vector<Vec3>& pts, const Vec3& lo, const Vec3& hi) {
  for (const Vec3& p : pts)
    for (int a = 0; a < 3; ++a)
      if (!(p[a] >= lo[a] && p[a] < hi[a])) return false;
  return true;
}

double total_mass(const Particles& p) {
  double m = 0.0;
  for (double x : p.mass) m += x;
  return m;
}

}  // namespace

TEST(Lattice, TypeFromName) {
  EXPECT_EQ(lattice_type_from_name("cubic"), LatticeType::Cubic);
  EXPECT_EQ(lattice_type_from_name("fcc"), LatticeType::Fcc);
  EXPECT_EQ(lattice_type_from_name("glass"), LatticeType::Glass);
  EXPECT_THROW(lattice_type_from_name("hcp"), std::invalid_argument);
  EXPECT_EQ(lattice_points_per_cell(LatticeType::Fcc), 4);
  EXPECT_EQ(lattice_points_per_cell(LatticeType::Cubic), 1);
}

TEST(Lattice, CubicCountsAndDensity) {
  const Vec3 lo{0, -1, 0.5}, hi{1, 1, 1};
  const auto pts = lattice_in_box(LatticeType::Cubic, lo, hi, 0.1);
  EXPECT_EQ(pts.size(), 10u * 20u * 5u);
  EXPECT_TRUE(all_inside(pts, lo, hi));
  // Spacing adjusted per axis so the box is tiled exactly.
  const auto adj = lattice_in_box(LatticeType::Cubic, Vec3{0, 0, 0}, Vec3{1, 1, 1}, 0.096);
  EXPECT_EQ(adj.size(), 10u * 10u * 10u);  // 1/0.096 = 10.4 -> 10 per axis
  const double dmin = min_pair_distance(adj, periodic_box(Vec3{0, 0, 0}, Vec3{1, 1, 1}));
  EXPECT_NEAR(dmin, 0.1, 1e-12);
}

TEST(Lattice, FccCountsAndDensity) {
  // 500 points: 5^3 cells of 4, number density 1/spacing^3.
  const double s = 1.0 / std::cbrt(500.0);
  const auto pts = lattice_in_box(LatticeType::Fcc, Vec3{0, 0, 0}, Vec3{1, 1, 1}, s);
  EXPECT_EQ(pts.size(), 500u);
  EXPECT_TRUE(all_inside(pts, Vec3{0, 0, 0}, Vec3{1, 1, 1}));
  // A spacing that does not fit: density within the rounding of the cell count.
  const Vec3 lo{-1, -1, -0.5}, hi{1, 1, 0.5};
  const double s2 = 0.07;
  const auto p2 = lattice_in_box(LatticeType::Fcc, lo, hi, s2);
  const double expected = 4.0 / (s2 * s2 * s2);
  EXPECT_EQ(p2.size() % 4, 0u);
  EXPECT_NEAR(static_cast<double>(p2.size()) / expected, 1.0, 0.1);
  EXPECT_TRUE(all_inside(p2, lo, hi));
}

TEST(Lattice, FccNearestNeighbourAndCoordination) {
  const double a = 0.25;  // 4 cells of side 0.25 in the unit cube
  const double s = a / std::cbrt(4.0);
  const auto pts = lattice_in_box(LatticeType::Fcc, Vec3{0, 0, 0}, Vec3{1, 1, 1}, s);
  ASSERT_EQ(pts.size(), 256u);
  const Box box = periodic_box(Vec3{0, 0, 0}, Vec3{1, 1, 1});
  const double nn = a / std::sqrt(2.0);
  EXPECT_NEAR(min_pair_distance(pts, box), nn, 1e-12);
  // Every point has exactly 12 nearest neighbours, periodically.
  for (std::size_t i = 0; i < pts.size(); i += 37) {
    int count = 0;
    for (std::size_t j = 0; j < pts.size(); ++j)
      if (j != i && norm(box.separation(pts[i], pts[j])) < nn * 1.01) ++count;
    EXPECT_EQ(count, 12);
  }
}

TEST(Lattice, PeriodicTilingHasNoCloseImages) {
  // A box that is not a whole number of cells: the adjusted lattice still tiles it.
  const Vec3 lo{0, 0, 0}, hi{1.0, 0.7, 0.45};
  const Box box = periodic_box(lo, hi);
  for (LatticeType t : {LatticeType::Cubic, LatticeType::Fcc}) {
    const double s = 0.09;
    const auto pts = lattice_in_box(t, lo, hi, s);
    const double a = lattice_cell_size(t, s);
    const double nn = t == LatticeType::Fcc ? a / std::sqrt(2.0) : a;
    const double dmin = min_pair_distance(pts, box);
    EXPECT_GT(dmin, 0.9 * nn);
    // Nearest distance across the boundary equals the one inside (up to adjustment).
    EXPECT_LT(dmin, 1.1 * nn);
  }
}

TEST(Lattice, GlassDeterministicAndSeparated) {
  const Vec3 lo{0, 0, 0}, hi{1, 1, 1};
  const double s = 0.125;
  const auto g1 = lattice_in_box(LatticeType::Glass, lo, hi, s, 7, 60);
  const auto g2 = lattice_in_box(LatticeType::Glass, lo, hi, s, 7, 60);
  const auto g3 = lattice_in_box(LatticeType::Glass, lo, hi, s, 8, 10);
  ASSERT_EQ(g1.size(), 512u);
  ASSERT_EQ(g2.size(), g1.size());
  bool same = true, differs = false;
  for (std::size_t i = 0; i < g1.size(); ++i) {
    same = same && g1[i] == g2[i];
    differs = differs || !(g1[i] == g3[i]);
  }
  EXPECT_TRUE(same);
  EXPECT_TRUE(differs);
  EXPECT_TRUE(all_inside(g1, lo, hi));
  EXPECT_GT(min_pair_distance(g1, periodic_box(lo, hi)), 0.5 * s);
  // Not a lattice any more: points moved off the cubic sites.
  const auto cubic = lattice_in_box(LatticeType::Cubic, lo, hi, s);
  double moved = 0.0;
  for (std::size_t i = 0; i < g1.size(); ++i)
    moved += norm(periodic_box(lo, hi).separation(g1[i], cubic[i]));
  EXPECT_GT(moved / g1.size(), 0.05 * s);
}

TEST(Lattice, GlassIndependentOfThreadCount) {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto g1 = lattice_in_box(LatticeType::Glass, Vec3{0, 0, 0}, Vec3{1, 0.5, 0.5}, 0.1, 5, 10);
  omp_set_num_threads(std::max(2, threads));
  const auto g2 = lattice_in_box(LatticeType::Glass, Vec3{0, 0, 0}, Vec3{1, 0.5, 0.5}, 0.1, 5, 10);
  omp_set_num_threads(threads);
  ASSERT_EQ(g1.size(), g2.size());
  for (std::size_t i = 0; i < g1.size(); ++i) ASSERT_EQ(g1[i], g2[i]);
}

TEST(Lattice, GlassIsUniformOnLargeScales) {
  const Vec3 lo{0, 0, 0}, hi{1, 1, 1};
  const auto g = lattice_in_box(LatticeType::Glass, lo, hi, 0.1, 3, 30);
  // Counts in 5^3 cells of 8 expected: Poisson noise would be sqrt(8) = 2.8; a glass
  // is much quieter.
  int cnt[125] = {0};
  for (const Vec3& p : g)
    cnt[static_cast<int>(p.x * 5) * 25 + static_cast<int>(p.y * 5) * 5 + static_cast<int>(p.z * 5)]++;
  double var = 0.0;
  for (int c : cnt) var += (c - 8.0) * (c - 8.0);
  EXPECT_LT(std::sqrt(var / 125), 1.5);
  EXPECT_GT(min_pair_distance(g, periodic_box(lo, hi)), 0.7 * 0.1);
}

TEST(Lattice, SphereHasNoDegenerateShells) {
  // The enclosed count follows the volume closely at every radius.
  const auto pts = lattice_in_sphere(LatticeType::Fcc, 1.0, 10000);
  std::vector<double> r;
  for (const Vec3& p : pts) r.push_back(norm(p));
  std::sort(r.begin(), r.end());
  const double n = static_cast<double>(pts.size());
  for (double x = 0.2; x < 0.96; x += 0.05) {
    const double count = std::lower_bound(r.begin(), r.end(), x) - r.begin();
    EXPECT_NEAR(count / (n * x * x * x), 1.0, 0.03) << "r = " << x;
  }
}

TEST(Lattice, SphereCountsAndCentre) {
  for (LatticeType t : {LatticeType::Cubic, LatticeType::Fcc, LatticeType::Glass}) {
    const std::int64_t n = t == LatticeType::Glass ? 1000 : 5000;
    const double R = 2.5;
    const auto pts = lattice_in_sphere(t, R, n, 11, 20);
    EXPECT_NEAR(static_cast<double>(pts.size()) / n, 1.0, 0.03);
    Vec3 com{0, 0, 0};
    for (const Vec3& p : pts) {
      EXPECT_LT(norm(p), R);
      com += p;
    }
    com = com / static_cast<double>(pts.size());
    EXPECT_LT(norm(com), 0.02 * R);
  }
}

TEST(Ics, InitialHGuess) {
  EXPECT_DOUBLE_EQ(initial_h_guess(8.0, 1.0, 1.2), 2.4);
  Params p;
  EXPECT_DOUBLE_EQ(hfact_from_params(p), 1.2);  // cubic default
  p.set("sph.kernel", std::string("wendland_c2"));
  EXPECT_DOUBLE_EQ(hfact_from_params(p), 1.3);
  p.set("sph.hfact", 1.7);
  EXPECT_DOUBLE_EQ(hfact_from_params(p), 1.7);
}

TEST(Ics, SodDefaultsCubic) {
  Params prm;
  prm.set("ic.lattice", std::string("cubic"));
  const InitialConditions ic = make_sod(prm);
  const Particles& p = ic.particles;
  std::size_t nl = 0, nr = 0;
  for (std::size_t i = 0; i < p.size(); ++i) (p.pos[i].x < 0 ? nl : nr)++;
  EXPECT_EQ(nl, 128u * 12u * 12u);  // 18432
  EXPECT_EQ(nr, 64u * 6u * 6u);     // 2304: spacing 2 x left
  const double W = 12.0 / 128.0;
  EXPECT_TRUE(ic.box.periodic);
  EXPECT_DOUBLE_EQ(ic.box.lo.x, -1.0);
  EXPECT_DOUBLE_EQ(ic.box.hi.x, 1.0);
  EXPECT_NEAR(ic.box.hi.y - ic.box.lo.y, W, 1e-15);
  EXPECT_NEAR(total_mass(p), (1.0 + 0.125) * 1.0 * W * W, 1e-12);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const bool left = p.pos[i].x < 0;
    ASSERT_EQ(p.mass[i], p.mass[0]);
    ASSERT_DOUBLE_EQ(p.u[i], left ? 2.5 : 2.0);  // p / ((gamma - 1) rho), gamma = 1.4
    ASSERT_EQ(p.vel[i], Vec3(0, 0, 0));
    ASSERT_GT(p.h[i], 0.0);
  }
  EXPECT_TRUE(all_inside(p.pos, ic.box.lo, ic.box.hi));
}

TEST(Ics, SodDefaultsFcc) {
  Params prm;  // ic.lattice = "fcc"
  const InitialConditions ic = make_sod(prm);
  const Particles& p = ic.particles;
  std::size_t nl = 0, nr = 0;
  for (std::size_t i = 0; i < p.size(); ++i) (p.pos[i].x < 0 ? nl : nr)++;
  // 12 spacings = 7.56 fcc cells -> 8 cells across (width 8 a); 80 cells along x on the
  // left, 40 x 4 x 4 cells on the right: exactly 1/8 of the particles at equal mass.
  EXPECT_EQ(nl, 4u * 80u * 8u * 8u);  // 20480
  EXPECT_EQ(nr, 4u * 40u * 4u * 4u);  // 2560
  const Vec3 L = ic.box.size();
  const double vl = 1.0 * L.y * L.z, vr = vl;
  EXPECT_NEAR(total_mass(p) / (1.0 * vl + 0.125 * vr), 1.0, 0.01);
  const double a = L.y / 8;
  EXPECT_NEAR(a, std::cbrt(4.0) / 128.0, 1e-15);
  for (std::size_t i = 0; i < p.size(); ++i) ASSERT_EQ(p.mass[i], p.mass[0]);
  EXPECT_TRUE(all_inside(p.pos, ic.box.lo, ic.box.hi));
  // No two particles closer than the left lattice's nearest distance (less the small
  // stretch along x), across the interfaces and the periodic boundary included: check
  // the particles near x = 0 and x = +-1.
  std::vector<Vec3> edge;
  for (const Vec3& x : p.pos)
    if (std::abs(x.x) < 0.03 || std::abs(x.x) > 0.97) edge.push_back(x);
  EXPECT_GT(min_pair_distance(edge, ic.box), 0.95 * a / std::sqrt(2.0));
}

TEST(Ics, SodParticlesAndDensityRatio) {
  Params prm;
  prm.set("ic.particles", std::int64_t(5000));
  prm.set("ic.rho_right", 0.3);
  prm.set("ic.v_left", 0.5);
  for (const char* lat : {"cubic", "fcc"}) {
    prm.set("ic.lattice", std::string(lat));
    const InitialConditions ic = make_sod(prm);
    const Particles& p = ic.particles;
    EXPECT_NEAR(static_cast<double>(p.size()) / 5000.0, 1.0, 0.05) << lat;
    const Vec3 L = ic.box.size();
    double ml = 0.0, mr = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      (p.pos[i].x < 0 ? ml : mr) += p.mass[i];
      ASSERT_EQ(p.mass[i], p.mass[0]);
      ASSERT_EQ(p.vel[i].x, p.pos[i].x < 0 ? 0.5 : 0.0);
    }
    const double v = 0.5 * L.x * L.y * L.z;
    EXPECT_NEAR(ml / v, 1.0, 1e-12) << lat;
    EXPECT_NEAR(mr / v, 0.3, 0.3 * 0.02) << lat;
  }
}

TEST(Ics, SodNonIntegerSpacingRatio) {
  // rho_right = 0.3: (1/0.3)^(1/3) = 1.494 right spacings per left one.  The width is
  // rounded to fit both lattices; the right density stays within 1 % at equal masses.
  for (const char* lat : {"cubic", "fcc"}) {
    Params prm;
    prm.set("ic.lattice", std::string(lat));
    prm.set("ic.rho_right", 0.3);
    prm.set("ic.p_right", 0.2);
    const InitialConditions ic = make_sod(prm);
    const Particles& p = ic.particles;
    const Vec3 L = ic.box.size();
    EXPECT_NEAR(L.y / (12.0 / 128.0), 1.0, 0.2) << lat;
    double ml = 0.0, mr = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      (p.pos[i].x < 0 ? ml : mr) += p.mass[i];
      ASSERT_DOUBLE_EQ(p.u[i], p.pos[i].x < 0 ? 1.0 / 0.4 : 0.2 / (0.4 * 0.3));
    }
    const double v = 0.5 * L.x * L.y * L.z;
    EXPECT_NEAR(ml / v, 1.0, 1e-12) << lat;
    EXPECT_NEAR(mr / v / 0.3, 1.0, 0.01) << lat;
  }
}

TEST(Ics, SodGlass) {
  Params prm;
  prm.set("ic.lattice", std::string("glass"));
  prm.set("ic.particles", std::int64_t(2000));
  prm.set("ic.cross_section", std::int64_t(6));
  prm.set("ic.glass_steps", std::int64_t(20));
  const InitialConditions ic = make_sod(prm);
  EXPECT_NEAR(static_cast<double>(ic.particles.size()) / 2000.0, 1.0, 0.05);
  EXPECT_TRUE(all_inside(ic.particles.pos, ic.box.lo, ic.box.hi));
}

TEST(Ics, UniformBox) {
  Params prm;
  prm.set("ic.particles", std::int64_t(4096));
  prm.set("ic.box_size", 2.0);
  prm.set("ic.rho", 3.0);
  prm.set("ic.pressure", 0.4);
  prm.set("ic.lattice", std::string("cubic"));
  const InitialConditions ic = make_uniform(prm);
  const Particles& p = ic.particles;
  ASSERT_EQ(p.size(), 4096u);
  EXPECT_TRUE(ic.box.periodic);
  EXPECT_NEAR(total_mass(p), 3.0 * 8.0, 1e-12);
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_EQ(p.vel[i], Vec3(0, 0, 0));
    ASSERT_DOUBLE_EQ(p.u[i], 0.4 / (0.4 * 3.0));
    ASSERT_NEAR(p.h[i], 1.2 * 2.0 / 16.0, 1e-14);
  }
  EXPECT_TRUE(all_inside(p.pos, ic.box.lo, ic.box.hi));
}

TEST(Ics, SedovBlastEnergyExact) {
  for (const char* lat : {"cubic", "fcc"}) {
    Params prm;
    prm.set("ic.lattice", std::string(lat));
    prm.set("ic.particles", std::int64_t(4000));
    prm.set("ic.blast_energy", 2.5);
    prm.set("ic.pressure", 1e-5);
    const InitialConditions ic = make_sedov(prm);
    const Particles& p = ic.particles;
    const double u0 = *std::min_element(p.u.begin(), p.u.end());
    EXPECT_NEAR(u0, 1e-5 / 0.4, 1e-18);
    double e = 0.0;
    int heated = 0;
    Vec3 centroid{0, 0, 0};
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double du = p.u[i] - u0;
      ASSERT_GE(du, 0.0);
      e += p.mass[i] * du;
      if (du > 0) {
        ++heated;
        centroid += p.pos[i] * (p.mass[i] * du);
      }
    }
    EXPECT_NEAR(e / 2.5, 1.0, 1e-12) << lat;
    EXPECT_GE(heated, 50) << lat;
    EXPECT_LE(heated, 80) << lat;
    // Whole shells heated: the energy-weighted centre is the box centre.
    centroid = centroid / e;
    EXPECT_NEAR(centroid.x, 0.5, 1e-12);
    EXPECT_NEAR(centroid.y, 0.5, 1e-12);
    EXPECT_NEAR(centroid.z, 0.5, 1e-12);
  }
}

// The blast energy is spread with the run's kernel (sph.kernel): du_i m_i / E = w(r_i/h) / sum w
// with the support radius halfway between the last heated particle and the next one.
TEST(Ics, SedovDepositUsesTheRunsKernel) {
  for (const char* kname : {"cubic", "quintic", "wendland_c4"}) {
    Params prm;
    prm.set("ic.lattice", std::string("fcc"));
    prm.set("ic.particles", std::int64_t(4000));
    prm.set("ic.pressure", 1e-5);
    prm.set("sph.kernel", std::string(kname));
    const InitialConditions ic = make_sedov(prm);
    const Particles& p = ic.particles;
    const double u0 = *std::min_element(p.u.begin(), p.u.end());
    const Vec3 c(0.5, 0.5, 0.5);
    double r_last = 0, r_next = 1e300;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double r = norm(ic.box.separation(p.pos[i], c));
      if (p.u[i] > u0) r_last = std::max(r_last, r); else r_next = std::min(r_next, r);
    }
    const Kernel K(kname);
    const double h = 0.5 * (r_last + r_next) / K.support();
    double wsum = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.u[i] > u0) wsum += K.w(norm(ic.box.separation(p.pos[i], c)) / h);
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (!(p.u[i] > u0)) continue;
      const double w = K.w(norm(ic.box.separation(p.pos[i], c)) / h);
      EXPECT_NEAR((p.u[i] - u0) * p.mass[i] / 1.0, w / wsum, 1e-10 * w / wsum) << kname << " " << i;
    }
  }
}

TEST(Ics, EvrardMassProfile) {
  Params prm;
  prm.set("ic.particles", std::int64_t(10000));
  prm.set("ic.mass", 2.0);
  prm.set("ic.radius", 1.5);
  const InitialConditions ic = make_evrard(prm);
  const Particles& p = ic.particles;
  const double M = 2.0, R = 1.5;
  EXPECT_NEAR(static_cast<double>(p.size()) / 10000.0, 1.0, 0.03);
  EXPECT_NEAR(total_mass(p), M, 1e-12);
  EXPECT_FALSE(ic.box.periodic);
  Vec3 com{0, 0, 0};
  std::vector<double> r(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    com += p.pos[i] * p.mass[i];
    r[i] = norm(p.pos[i]);
    ASSERT_EQ(p.vel[i], Vec3(0, 0, 0));
    ASSERT_DOUBLE_EQ(p.u[i], 0.05 * M / R);
    ASSERT_GT(p.h[i], 0.0);
  }
  EXPECT_LT(norm(com), 1e-12);
  for (double x : {0.25, 0.5, 0.75}) {
    double m_in = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (r[i] < x * R) m_in += p.mass[i];
    EXPECT_NEAR(m_in / (M * x * x), 1.0, 0.02) << "r/R = " << x;
  }
  // h guess follows rho = M / (2 pi R^2 r): h ~ r^(1/3).
  const double m = p.mass[0];
  for (std::size_t i = 0; i < p.size(); i += 997)
    if (r[i] > 0.1 * R) {
      EXPECT_NEAR(p.h[i], 1.2 * std::cbrt(m * 2.0 * kPi * R * R * r[i] / M), 1e-12);
    }
}

TEST(Ics, DispatchSetsIdsAlphaAndH) {
  Params prm;
  prm.set("ic.generator", std::string("uniform"));
  prm.set("ic.particles", std::int64_t(512));
  prm.set("ic.lattice", std::string("cubic"));
  prm.set("viscosity.alpha", 0.7);
  const InitialConditions ic = make_initial_conditions(prm);
  const Particles& p = ic.particles;
  ASSERT_EQ(p.size(), 512u);
  EXPECT_EQ(p.rho.size(), 512u);
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_EQ(p.alpha[i], 0.7);
    ASSERT_EQ(p.id[i], i + 1);
    ASSERT_GT(p.h[i], 0.0);
  }
  prm.set("ic.generator", std::string("evrard"));
  prm.set("ic.particles", std::int64_t(300));
  EXPECT_EQ(make_initial_conditions(prm).particles.size(),
            make_evrard(prm).particles.size());
}

// The generators leave IDs and alpha to the dispatcher, so every one of them must come out
// of it with IDs 1..N and alpha = viscosity.alpha.
TEST(Ics, EveryGeneratorGetsIdsAndAlphaFromTheDispatcher) {
  for (const char* gen : {"sod", "sedov", "uniform", "evrard", "polytrope", "turbulent_cloud"}) {
    Params prm;
    prm.set("ic.generator", std::string(gen));
    prm.set("ic.particles", std::int64_t(600));
    prm.set("viscosity.alpha", 0.35);
    const InitialConditions ic = make_initial_conditions(prm);
    const Particles& p = ic.particles;
    ASSERT_GT(p.size(), 100u) << gen;
    for (std::size_t i = 0; i < p.size(); ++i) {
      ASSERT_EQ(p.id[i], i + 1) << gen;
      ASSERT_EQ(p.alpha[i], 0.35) << gen;
    }
  }
}

TEST(Ics, FileGeneratorNeedsAFile) {
  Params prm;
  prm.set("ic.generator", std::string("file"));
  EXPECT_THROW(make_initial_conditions(prm), InputError);
  try {
    make_initial_conditions(prm);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ic.file"), std::string::npos);
  }
}
