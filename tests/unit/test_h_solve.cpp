// The h-rho solve alone (sph/h_solve.hpp): a known root from a uniform density and from a
// particle on a uniform lattice, a bracket that forces bisection, and the cases that must
// not converge.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "sph/h_solve.hpp"
#include "sph/kernel.hpp"

using namespace emden;

// A constant density rho0: rho_h(h) = m (hfact/h)^3 = rho0 at h = hfact (m/rho0)^(1/3);
// Omega = 1.
TEST(HSolve, ConstantDensityGivesTheExactH) {
  const double m = 0.001, rho0 = 2.0, hfact = 1.2;
  const double h_exact = hfact * std::cbrt(m / rho0);
  const HSolveParams ps{hfact, 1e-10, 30};
  for (const double h0 : {0.01 * h_exact, 0.7 * h_exact, h_exact, 1.3 * h_exact, 100.0 * h_exact}) {
    int calls = 0;
    double last_h = 0;
    const HSolution s = solve_h([&](double h) { ++calls, last_h = h; return RhoAtH{rho0, 0.0}; }, m, h0, ps);
    EXPECT_TRUE(s.converged) << h0;
    EXPECT_NEAR(s.h, h_exact, 1e-9 * h_exact) << h0;
    EXPECT_EQ(s.rho, rho0);
    EXPECT_EQ(s.omega, 1.0);
    EXPECT_EQ(s.evaluations, calls);
    EXPECT_EQ(s.h, last_h);  // the sums returned are those at the returned h
    EXPECT_FALSE(s.bisected);
    // (from 100x too large: 18.  Not yet bracketed, the downward step takes Newton's when it
    // goes further than the fixed point's, here to 0.1 h_exact, and the climb back, bracketed,
    // is Newton's alone at ~4/3 per step; from 100x too small: 5.)
    EXPECT_LE(s.evaluations, h0 > h_exact ? 20 : 8) << h0 << " " << s.evaluations;
  }
}

// A particle of a cubic lattice (spacing dx, density rho0 = m / dx^3): the kernel sum over
// the lattice is rho0 to within a few 1e-3 at h ~ 1.2 dx, so h = hfact dx (1 + O(1e-3)),
// rho_sum(h) = m (hfact/h)^3 to the tolerance and Omega ~ 1.
TEST(HSolve, UniformLatticeGivesHfactTimesTheSpacing) {
  const Kernel K("cubic");
  const double dx = 0.1, m = 1e-3, hfact = 1.2;  // rho0 = 1
  auto lattice_sums = [&](double h) {
    const double hinv = 1.0 / h, hi3 = hinv * hinv * hinv, hi4 = hi3 * hinv;
    const int n = static_cast<int>(std::ceil(K.support() * h / dx)) + 1;
    RhoAtH s{0.0, 0.0};
    for (int a = -n; a <= n; ++a)
      for (int b = -n; b <= n; ++b)
        for (int c = -n; c <= n; ++c) {
          const double q = std::sqrt(double(a * a + b * b + c * c)) * dx * hinv;
          double w, dw;
          K.w_dw(q, w, dw);
          s.rho += m * w * hi3;
          s.drho_dh -= m * (3.0 * w + q * dw) * hi4;
        }
    return s;
  };
  const HSolution s = solve_h(lattice_sums, m, 0.5 * dx, HSolveParams{hfact, 1e-8, 30});
  ASSERT_TRUE(s.converged);
  EXPECT_NEAR(s.h / (hfact * dx), 1.0, 5e-3);
  EXPECT_NEAR(s.rho, 1.0, 1e-2);
  EXPECT_NEAR(s.rho / (m * std::pow(hfact / s.h, 3)), 1.0, 1e-7);
  EXPECT_NEAR(s.omega, 1.0, 5e-2);
  const RhoAtH at = lattice_sums(s.h);
  EXPECT_EQ(s.rho, at.rho);
  EXPECT_EQ(s.omega, 1.0 + s.h / (3.0 * at.rho) * at.drho_dh);
}

// Sums whose derivative sends Newton out of the bracket (df < 0): with the root bracketed
// from the start the solve bisects, halving the bracket until it is tolerance h wide.
TEST(HSolve, ABracketedRootWithAFalseDerivativeBisects) {
  const double m = 1.0, rho0 = 1.0, hfact = 1.0;  // root at h = 1
  auto sums = [&](double) { return RhoAtH{rho0, -1e6}; };
  const double tol = 1e-6;
  const HSolution s = solve_h(sums, m, 0.6, HSolveParams{hfact, tol, 60}, 0.5, 2.0);
  EXPECT_TRUE(s.converged);
  EXPECT_TRUE(s.bisected);
  EXPECT_NEAR(s.h, 1.0, 2 * tol);
  // each evaluation halves [lo, hi] from 1.5 wide to below tol: ~log2(1.5/tol) of them
  EXPECT_GE(s.evaluations, 19);
  EXPECT_LE(s.evaluations, 23);
  // too few evaluations for that: not converged, stopped at the limit with the last h tried
  int calls = 0;
  const HSolution t = solve_h([&](double h) { ++calls; return sums(h); }, m, 0.6, HSolveParams{hfact, tol, 5}, 0.5, 2.0);
  EXPECT_FALSE(t.converged);
  EXPECT_EQ(t.evaluations, 5);
  EXPECT_EQ(calls, 5);
  EXPECT_GT(std::abs(t.h - 1.0), tol);
}

// No root: a particle alone (rho_sum = its own m w(0)/h^3 falls as fast as m (hfact/h)^3 and
// stays below it for hfact^3 > w(0)), or no neighbour at all (rho = 0): h grows, at most 4x
// per evaluation, and the solve stops unconverged after max_evals.
TEST(HSolve, NoRootDoesNotConverge) {
  const Kernel K("cubic");
  const double m = 1.0, hfact = 1.2;
  int calls = 0;
  const HSolution alone = solve_h(
      [&](double h) {
        ++calls;
        const double hi3 = 1.0 / (h * h * h);
        return RhoAtH{m * K.w(0.0) * hi3, -3.0 * m * K.w(0.0) * hi3 / h};
      },
      m, 1.0, HSolveParams{hfact, 1e-6, 30});
  EXPECT_FALSE(alone.converged);
  EXPECT_EQ(alone.evaluations, 30);
  EXPECT_EQ(calls, 30);
  EXPECT_GT(alone.h, 1.0);

  const HSolution empty = solve_h([](double) { return RhoAtH{0.0, 0.0}; }, m, 1.0, HSolveParams{hfact, 1e-6, 10});
  EXPECT_FALSE(empty.converged);
  EXPECT_EQ(empty.evaluations, 10);
  EXPECT_EQ(empty.h, std::pow(4.0, 9));  // 4x per step from 1, the last h evaluated
}
