// Lane-Emden solutions against the analytic cases (n = 0, 1, 5) and published tables
// (Chandrasekhar 1939; Horedt 1986), their physical scaling, the radial stretch map,
// and the polytrope generator built on them.
#include <gtest/gtest.h>

#include "quadrature.hpp"
#include <gsl/gsl_errno.h>
#include <gsl/gsl_integration.h>
#include <gsl/gsl_odeiv2.h>

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "ics/lane_emden.hpp"
#include "ics/stretch_map.hpp"
#include "util/params.hpp"
#include "util/vec3.hpp"

using emden::LaneEmden;
using emden::Vec3;

namespace {

double quad(std::function<double(double)> f, double a, double b) {
  return emden_test::quad(std::move(f), a, b, 1e-13, 1e-12);
}


constexpr double kPi = 3.14159265358979323846;


// Independent reference: GSL's driver (rk8pd) from a short series start at xi = 1e-4,
// straight to xi (theta > 0 on the way).  Returns {theta, theta'}.
std::pair<double, double> reference_solution(double n, double xi) {
  struct P { double n; } par{n};
  auto rhs = [](double t, const double y[], double f[], void* p) -> int {
    const double nn = static_cast<P*>(p)->n;
    f[0] = y[1];
    f[1] = -2.0 * y[1] / t - std::pow(std::max(y[0], 0.0), nn);
    return GSL_SUCCESS;
  };
  gsl_odeiv2_system sys{rhs, nullptr, 2, &par};
  gsl_odeiv2_driver* d = gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rk8pd, 1e-6, 1e-14, 1e-14);
  const double x0 = 1e-4;
  double t = x0;
  double y[2] = {1.0 - x0 * x0 / 6.0 + n * std::pow(x0, 4) / 120.0, -x0 / 3.0 + n * std::pow(x0, 3) / 30.0};
  gsl_odeiv2_driver_apply(d, &t, xi, y);
  gsl_odeiv2_driver_free(d);
  return {y[0], y[1]};
}

// Simple cubic lattice of spacing s (a point at the origin) inside |x| < R.
std::vector<Vec3> cubic_sphere(double R, double s) {
  std::vector<Vec3> pts;
  const int m = static_cast<int>(std::ceil(R / s)) + 1;
  for (int i = -m; i <= m; ++i)
    for (int j = -m; j <= m; ++j)
      for (int k = -m; k <= m; ++k) {
        const Vec3 p{i * s, j * s, k * s};
        if (norm(p) < R) pts.push_back(p);
      }
  return pts;
}

double fraction_inside(const std::vector<Vec3>& pts, double r) {
  std::size_t c = 0;
  for (const Vec3& p : pts) c += norm(p) < r;
  return static_cast<double>(c) / static_cast<double>(pts.size());
}

}  // namespace

TEST(LaneEmden, AnalyticN0) {
  const LaneEmden le(0.0);
  EXPECT_NEAR(le.xi1(), std::sqrt(6.0), 1e-11);
  EXPECT_NEAR(le.minus_xi2_dtheta_at_xi1(), 2.0 * std::sqrt(6.0), 1e-10);  // xi1^3 / 3
  for (double xi = 0.0; xi < std::sqrt(6.0); xi += 0.05) {
    EXPECT_NEAR(le.theta(xi), 1.0 - xi * xi / 6.0, 1e-11) << xi;
    EXPECT_NEAR(le.dtheta(xi), -xi / 3.0, 1e-11) << xi;
    EXPECT_NEAR(le.mass_fraction(xi), std::pow(xi / std::sqrt(6.0), 3), 1e-11) << xi;
  }
  EXPECT_NEAR(le.rho_c(2.0, 3.0) / le.rho_mean(2.0, 3.0), 1.0, 1e-11);
  EXPECT_THROW(le.K(1.0, 1.0), std::domain_error);
  // Uniform sphere: P_c = (2 pi / 3) G rho^2 R^2, P(r) = P_c (1 - r^2/R^2).
  const double rho = le.rho_mean(1.0, 1.0);
  EXPECT_NEAR(le.central_pressure(1.0, 1.0) / (2.0 * kPi / 3.0 * rho * rho), 1.0, 1e-11);
  EXPECT_NEAR(le.pressure(0.5, 1.0, 1.0) / le.central_pressure(1.0, 1.0), 0.75, 1e-11);
}

TEST(LaneEmden, AnalyticN1) {
  const LaneEmden le(1.0);
  EXPECT_NEAR(le.xi1(), kPi, 1e-11);
  EXPECT_NEAR(le.minus_xi2_dtheta_at_xi1(), kPi, 1e-10);
  for (double xi = 0.0; xi < kPi; xi += 0.01) {
    const double th = xi == 0.0 ? 1.0 : std::sin(xi) / xi;
    const double dth = xi == 0.0 ? 0.0 : (xi * std::cos(xi) - std::sin(xi)) / (xi * xi);
    EXPECT_NEAR(le.theta(xi), th, 1e-10) << xi;
    EXPECT_NEAR(le.dtheta(xi), dth, 1e-10) << xi;
  }
  EXPECT_NEAR(le.rho_c(1.0, 1.0) / le.rho_mean(1.0, 1.0), kPi * kPi / 3.0, 1e-9);
  // n = 1: R = pi a with a^2 = K / (2 pi G), so K = 2 G R^2 / pi independent of M.
  EXPECT_NEAR(le.K(3.0, 2.0, 0.5), 2.0 * 0.5 * 4.0 / kPi, 1e-10);
}

TEST(LaneEmden, AnalyticN5OnFiniteRange) {
  EXPECT_THROW(LaneEmden(5.0), std::invalid_argument);
  const LaneEmden le(5.0, 10.0);
  EXPECT_FALSE(le.has_surface());
  EXPECT_THROW(le.xi1(), std::logic_error);
  for (double xi = 0.0; xi <= 10.0; xi += 0.02) {
    const double s = 1.0 + xi * xi / 3.0;
    EXPECT_NEAR(le.theta(xi), 1.0 / std::sqrt(s), 1e-10) << xi;
    EXPECT_NEAR(le.dtheta(xi), -xi / 3.0 / (s * std::sqrt(s)), 1e-10) << xi;
  }
  EXPECT_NEAR(le.theta(10.0), 1.0 / std::sqrt(1.0 + 100.0 / 3.0), 1e-12);
}

// Published values (six significant digits): xi1, -xi1^2 theta'(xi1), rho_c / rho_mean.
TEST(LaneEmden, PublishedTableValues) {
  struct Row { double n, xi1, mu1, ratio; };
  const Row rows[] = {
      {0.5, 2.75270, 3.78865, 1.83514},
      {1.5, 3.65375, 2.71406, 5.99071},
      {3.0, 6.89685, 2.01824, 54.1825},
      {2.0, 4.35287, 2.41105, 11.4025},
      {2.5, 5.35528, 2.18720, 23.4065},
      {3.5, 9.53581, 1.89056, 152.884},
      {4.0, 14.9715, 1.79723, 622.408},
      {4.5, 31.8365, 1.73780, 6189.47},
  };
  // Within one unit of the sixth significant digit (the tables' last digit is not
  // always correctly rounded: n = 1.5 gives rho_c/rho_mean = 5.9907045, listed 5.99071).
  const auto six_digits = [](double v) { return std::pow(10.0, std::floor(std::log10(v)) - 5); };
  for (const Row& r : rows) {
    const LaneEmden le(r.n);
    EXPECT_NEAR(le.xi1(), r.xi1, six_digits(r.xi1)) << "n = " << r.n;
    EXPECT_NEAR(le.minus_xi2_dtheta_at_xi1(), r.mu1, six_digits(r.mu1)) << "n = " << r.n;
    EXPECT_NEAR(le.rho_c(1.0, 1.0) / le.rho_mean(1.0, 1.0), r.ratio, six_digits(r.ratio)) << "n = " << r.n;
    // rho_c / rho_mean = xi1^3 / (3 mu1), independently of the scaling code.
    EXPECT_NEAR(le.rho_c(1.0, 1.0) / le.rho_mean(1.0, 1.0),
                std::pow(le.xi1(), 3) / (3.0 * le.minus_xi2_dtheta_at_xi1()), 1e-9);
  }
}

TEST(LaneEmden, TableMatchesDirectIntegration) {
  for (double n : {0.5, 1.5, 3.0, 4.5}) {
    const LaneEmden le(n);
    for (double f = 0.003; f < 0.995; f += 0.0517) {
      const double xi = f * le.xi1();
      const auto [th, dth] = reference_solution(n, xi);
      EXPECT_NEAR(le.theta(xi), th, 1e-10) << "n = " << n << " xi = " << xi;
      EXPECT_NEAR(le.dtheta(xi), dth, 1e-10) << "n = " << n << " xi = " << xi;
    }
    // theta changes sign at xi1: just inside it is positive, at/after it zero.
    EXPECT_GT(le.theta(le.xi1() * (1 - 1e-6)), 0.0);
    EXPECT_EQ(le.theta(le.xi1()), 0.0);
    EXPECT_EQ(le.mass_fraction(le.xi1()), 1.0);
    EXPECT_NEAR(le.dtheta(le.xi1()), -le.minus_xi2_dtheta_at_xi1() / (le.xi1() * le.xi1()), 1e-12);
  }
}

TEST(LaneEmden, PhysicalScalingMassAndHydrostaticEquilibrium) {
  const double M = 2.5, R = 0.7, G = 1.3;
  for (double n : {1.0, 1.5, 3.0}) {
    const LaneEmden le(n);
    // Mass: integral of 4 pi r^2 rho.
    const double m_int = quad([&](double r) { return 4 * kPi * r * r * le.density(r, M, R); }, 0, R);
    EXPECT_NEAR(m_int / M, 1.0, 1e-8) << n;
    const double m_half = quad([&](double r) { return 4 * kPi * r * r * le.density(r, M, R); }, 0, 0.5 * R);
    EXPECT_NEAR(le.enclosed_mass(0.5 * R, M, R) / m_half, 1.0, 1e-8) << n;
    EXPECT_DOUBLE_EQ(le.enclosed_mass(R, M, R), M);
    EXPECT_DOUBLE_EQ(le.enclosed_mass(2 * R, M, R), M);
    EXPECT_EQ(le.density(R, M, R), 0.0);
    // P = K rho^(1+1/n) and dP/dr = -G m(r) rho / r^2.
    for (double x : {0.1, 0.3, 0.5, 0.7, 0.9}) {
      const double r = x * R, dr = 1e-5 * R;
      const double rho = le.density(r, M, R);
      EXPECT_NEAR(le.pressure(r, M, R, G) / (le.K(M, R, G) * std::pow(rho, 1 + 1 / n)), 1.0, 1e-12);
      const double dpdr = (le.pressure(r + dr, M, R, G) - le.pressure(r - dr, M, R, G)) / (2 * dr);
      EXPECT_NEAR(dpdr / (-G * le.enclosed_mass(r, M, R) * rho / (r * r)), 1.0, 1e-6) << n << " " << x;
    }
  }
  // K = N_n G M^(1-1/n) R^(3/n-1) with N_1.5 = 0.42422, N_3 = 0.36394 (Chandrasekhar).
  EXPECT_NEAR(LaneEmden(1.5).K(M, R, G) / (G * std::pow(M, 1 - 1 / 1.5) * std::pow(R, 3 / 1.5 - 1)),
              0.42422, 1e-5);
  EXPECT_NEAR(LaneEmden(3.0).K(M, R, G) / (G * std::pow(M, 1 - 1 / 3.0)), 0.36394, 1e-5);
}

TEST(LaneEmden, RadiusEnclosingInvertsEnclosedMass) {
  const LaneEmden le(1.5);
  const double R = 3.0;
  EXPECT_EQ(le.radius_enclosing(0.0, R), 0.0);
  EXPECT_EQ(le.radius_enclosing(1.0, R), R);
  for (double f : {1e-6, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999999}) {
    const double r = le.radius_enclosing(f, R);
    EXPECT_NEAR(le.enclosed_mass(r, 1.0, R), f, 1e-12 + 1e-10 * f) << f;
  }
}

TEST(LaneEmden, RejectsBadIndexAndCopies) {
  EXPECT_THROW(LaneEmden(-0.1), std::invalid_argument);
  EXPECT_THROW(LaneEmden(5.0), std::invalid_argument);
  EXPECT_THROW(LaneEmden(1.5, 10.0), std::domain_error);  // theta reaches 0 at 3.65
  const LaneEmden a(2.5);
  LaneEmden b(a), c(0.0);
  c = a;
  EXPECT_EQ(b.xi1(), a.xi1());
  EXPECT_EQ(c.theta(1.234), a.theta(1.234));
  const LaneEmden big(4.99);  // large xi1, still tabulated
  EXPECT_GT(big.xi1(), 100.0);
  EXPECT_NEAR(big.mass_fraction(0.5 * big.xi1()), big.minus_xi2_dtheta(0.5 * big.xi1()) /
                                                       big.minus_xi2_dtheta_at_xi1(), 1e-14);
}

// ---------------------------------------------------------------- stretch map

TEST(LaneEmdenStretchMap, PolytropeN15EnclosedMass) {
  const double R = 2.0;
  const double s = R * std::cbrt(4.0 * kPi / 3.0 / 2e4);
  const std::vector<Vec3> uniform = cubic_sphere(R, s);
  ASSERT_GT(uniform.size(), 18000u);
  ASSERT_LT(uniform.size(), 22000u);
  const LaneEmden le(1.5);
  std::vector<Vec3> pts = uniform;
  const auto target = [&](double r) { return le.enclosed_mass(r, 1.0, R); };
  emden::stretch_to_mass_profile(pts, R, target);
  // Each point exactly: target(r') = (r/R)^3, same direction.
  for (std::size_t i = 0; i < pts.size(); i += 7) {
    const double r0 = norm(uniform[i]), r1 = norm(pts[i]);
    EXPECT_NEAR(target(r1), std::pow(r0 / R, 3), 1e-12);
    if (r0 > 0) {
      EXPECT_NEAR(dot(uniform[i], pts[i]) / (r0 * r1), 1.0, 1e-14);
    }
    EXPECT_LT(r1, R);
  }
  // Enclosed mass fraction of the particles at several radii.
  for (double x : {0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9}) {
    const double want = target(x * R);
    EXPECT_NEAR(fraction_inside(pts, x * R) / want, 1.0, 0.02) << x;
  }
}

TEST(LaneEmdenStretchMap, EvrardProfileAnalytic) {
  const double R = 1.0;
  const double s = R * std::cbrt(4.0 * kPi / 3.0 / 2e4);
  const std::vector<Vec3> uniform = cubic_sphere(R, s);
  std::vector<Vec3> pts = uniform;
  emden::stretch_to_mass_profile(pts, R, [](double r) { return r * r; });
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double r0 = norm(uniform[i]);
    ASSERT_NEAR(norm(pts[i]), std::pow(r0, 1.5), 1e-13);  // (r'/R)^2 = (r/R)^3
  }
  for (double x : {0.2, 0.4, 0.6, 0.8, 0.95})
    EXPECT_NEAR(fraction_inside(pts, x) / (x * x), 1.0, 0.02) << x;
  EXPECT_NEAR(emden::stretched_radius(0.5, 1.0, [](double r) { return r * r; }), std::pow(0.5, 1.5), 1e-14);
  std::vector<Vec3> outside{{1.5, 0, 0}};
  EXPECT_THROW(emden::stretch_to_mass_profile(outside, 1.0, [](double r) { return r; }),
               std::invalid_argument);
}

// ---------------------------------------------------------------- polytrope generator

namespace {
emden::Params polytrope_params(double n, std::int64_t particles) {
  emden::Params prm;
  prm.set("ic.generator", std::string("polytrope"));
  prm.set("ic.polytrope_index", n);
  prm.set("ic.particles", particles);
  prm.set("ic.mass", 2.0);
  prm.set("ic.radius", 1.5);
  prm.set("gravity.G", 0.8);
  prm.set("eos.gamma", 5.0 / 3.0);
  return prm;
}
}  // namespace

TEST(LaneEmdenPolytrope, MassProfileEnergyAndCentre) {
  const double M = 2.0, R = 1.5, G = 0.8, gamma = 5.0 / 3.0;
  for (double n : {1.5, 3.0}) {
    emden::Params prm = polytrope_params(n, 8000);
    prm.set("ic.energy_factor", 0.5);
    const emden::InitialConditions ic = emden::make_polytrope(prm);
    const emden::Particles& p = ic.particles;
    const std::size_t N = p.size();
    ASSERT_GT(N, 7000u);
    ASSERT_LT(N, 9000u);
    EXPECT_FALSE(ic.box.periodic);
    double mtot = 0, uth = 0;
    Vec3 com{0, 0, 0}, mom{0, 0, 0};
    for (std::size_t i = 0; i < N; ++i) {
      mtot += p.mass[i];
      uth += p.mass[i] * p.u[i];
      com += p.mass[i] * p.pos[i];
      mom += p.mass[i] * p.vel[i];
      EXPECT_GT(p.h[i], 0.0);
      EXPECT_LT(p.h[i], R);
      EXPECT_LT(norm(p.pos[i]), R * 1.01);
    }
    EXPECT_NEAR(mtot, M, 1e-12);
    EXPECT_LT(norm(com) / M, 1e-12 * R);
    EXPECT_LT(norm(mom), 1e-14);
    // Virial theorem of a polytrope: integral of P dV = G M^2 / ((5 - n) R), so the
    // thermal energy is energy_factor / (gamma - 1) times that.
    const double want = 0.5 * G * M * M / ((5.0 - n) * R) / (gamma - 1.0);
    EXPECT_NEAR(uth / want, 1.0, 0.02) << "n = " << n;
    const LaneEmden le(n);
    for (double x : {0.2, 0.35, 0.5, 0.7}) {
      std::size_t c = 0;
      for (const Vec3& q : p.pos) c += norm(q) < x * R;
      EXPECT_NEAR(c * (M / N) / le.enclosed_mass(x * R, M, R), 1.0, 0.03) << n << " " << x;
    }
  }
}

TEST(LaneEmdenPolytrope, ULeavesTheGivenEosInHydrostaticEquilibrium) {
  // eos.gamma = 1.4 differs from 1 + 1/n = 5/3: (gamma - 1) rho u is still the
  // Lane-Emden pressure, the same as for gamma = 5/3, particle by particle.
  const double M = 2.0, R = 1.5, G = 0.8;
  emden::Params prm = polytrope_params(1.5, 3000);
  const emden::InitialConditions a = emden::make_polytrope(prm);
  prm.set("eos.gamma", 1.4);
  const emden::InitialConditions b = emden::make_polytrope(prm);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  const LaneEmden le(1.5);
  double worst = 0;
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    ASSERT_EQ(a.particles.pos[i], b.particles.pos[i]);
    EXPECT_NEAR(0.4 * b.particles.u[i] / (2.0 / 3.0 * a.particles.u[i]), 1.0, 1e-14);
    // P = (gamma - 1) rho_LE u against the Lane-Emden pressure at the particle's
    // radius (the centre-of-mass shift, ~1e-3 R, is the only difference).
    const double r = norm(b.particles.pos[i]);
    if (r > 0.6 * R) continue;
    const double P = 0.4 * le.density(r, M, R) * b.particles.u[i];
    worst = std::max(worst, std::fabs(P / le.pressure(r, M, R, G) - 1.0));
  }
  EXPECT_LT(worst, 0.02);
  std::printf("polytrope n = 1.5: max |P/P_LE - 1| inside 0.6 R = %.3g\n", worst);
}

TEST(LaneEmdenPolytrope, RotationInfallAndRelaxationHook) {
  emden::Params prm = polytrope_params(1.5, 3000);
  prm.set("ic.omega", 0.3);
  emden::InitialConditions ic = emden::make_polytrope(prm);
  double lz = 0, iz = 0;
  for (std::size_t i = 0; i < ic.particles.size(); ++i) {
    const Vec3& x = ic.particles.pos[i];
    const Vec3& v = ic.particles.vel[i];
    EXPECT_NEAR(v.z, 0.0, 1e-15);
    lz += ic.particles.mass[i] * cross(x, v).z;
    iz += ic.particles.mass[i] * (x.x * x.x + x.y * x.y);
  }
  EXPECT_NEAR(lz / iz, 0.3, 1e-3);  // rigid rotation (less the tiny momentum correction)

  prm.set("ic.omega", 0.0);
  prm.set("ic.velocity_scale", -0.2);
  ic = emden::make_polytrope(prm);
  for (std::size_t i = 0; i < ic.particles.size(); i += 11) {
    const Vec3& x = ic.particles.pos[i];
    const Vec3& v = ic.particles.vel[i];
    EXPECT_NEAR(norm(cross(x, v)), 0.0, 1e-14);
    EXPECT_NEAR(dot(x, v), -0.2 * norm2(x) / 1.5, 1e-12);
  }

  // With a relaxation stage the star comes at rest with the equilibrium u; the velocities,
  // energy factor and the entropy to hold are handed to the Simulation.
  prm.set("ic.relax_time", 1.0);
  const emden::InitialConditions rx = emden::make_polytrope(prm);
  EXPECT_EQ(rx.relax.time, 1.0);
  EXPECT_NEAR(rx.relax.Gamma, 1.0 + 1.0 / 1.5, 1e-15);
  EXPECT_GT(rx.relax.K, 0.0);
  for (const Vec3& v : rx.particles.vel) EXPECT_EQ(norm2(v), 0.0);
}
