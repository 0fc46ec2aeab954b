// The smoothing length of one particle: h and rho solved together (the grad-h formulation,
// Springel & Hernquist 2002; Price & Monaghan 2007, MNRAS 374, 1347; Price 2012, J. Comput.
// Phys. 231, 759, sec. 3.2):
//   rho_sum(h) = sum_j m_j W(|x_i - x_j|, h) = rho_h(h) = m (hfact / h)^3,
//   Omega = 1 + h / (3 rho) drho_sum/dh.
// A pure function of the density sums at trial h (Hydro::density gives them from the
// particle's neighbour list), unit tested alone (tests/unit/test_h_solve.cpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace emden {

// The density sums at one trial h.
struct RhoAtH {
  double rho, drho_dh;
};

struct HSolveParams {
  double hfact;      // h = hfact (m / rho)^(1/3)
  double tolerance;  // relative: |h_new - h| < tolerance h, or the bracket that narrow
  int max_evals;     // most evaluations of the sums (>= 1)
};

struct HSolution {
  double h;                  // the last h evaluated (within the tolerance of the root if converged)
  double rho, drho_dh;       // the sums at h
  double omega;              // 1 + h / (3 rho) drho/dh
  int evaluations;           // of rho_at
  bool converged;
  bool bisected;             // a step after the first bisected the bracket
};

// Newton-Raphson on f(h) = rho_sum(h) - m (hfact/h)^3 from h0, safeguarded by a bracket
// [lo, hi] (the root's, if known: 0 and infinity otherwise) that every evaluation tightens:
// f < 0 means h is too small.  When Newton leaves the bracket the step bisects.  Not
// bracketed yet (the first steps from a poor guess), the step is also the fixed-point step
// h = hfact (m/rho(h))^(1/3) within a factor 4, whichever goes further (from h 100x too small
// Newton alone grows h by only 4/3 per step).  At most max_evals evaluations; the caller
// decides what an unconverged particle means.  rho_at(h) returns RhoAtH; the last call is
// at the returned h.
template <class RhoAt>
HSolution solve_h(RhoAt&& rho_at, double mass, double h0, const HSolveParams& ps, double lo = 0.0,
                  double hi = std::numeric_limits<double>::infinity()) {
  double h = h0;
  bool bisected = false, done = false;
  int it = 0;
  RhoAtH s;
  for (;; ++it) {
    s = rho_at(h);
    const double rho_h = mass * std::pow(ps.hfact / h, 3);
    const double f = s.rho - rho_h;
    const double df = s.drho_dh + 3.0 * rho_h / h;
    if (f < 0) lo = std::max(lo, h); else hi = std::min(hi, h);
    // Newton's step if it stays in the bracket; not bracketed yet, also the fixed-point
    // step; bracketed and Newton outside it, bisection.
    const bool bracketed = std::isfinite(hi) && lo > 0;
    const double h_fp = s.rho > 0 ? ps.hfact * std::cbrt(mass / s.rho) : 4.0 * h;
    double h_new = df > 0 ? h - f / df : -1.0;
    const bool newton_in = h_new > lo && h_new < hi;
    if (!bracketed) {
      const double fp = f < 0 ? std::min(4.0 * h, std::max(1.26 * h, h_fp))
                              : std::max(0.25 * h, std::min(0.79 * h, h_fp));
      if (!newton_in) h_new = fp;
      else h_new = f < 0 ? std::max(h_new, std::min(4.0 * h, h_fp)) : std::min(h_new, std::max(0.25 * h, h_fp));
    } else if (!newton_in) {
      bisected = bisected || it >= 1;
      h_new = 0.5 * (lo + hi);
    }
    done = std::abs(h_new - h) < ps.tolerance * h || (std::isfinite(hi) && hi - lo < ps.tolerance * h);
    if (done || it + 1 >= ps.max_evals) break;
    h = h_new;
  }
  HSolution r;
  r.h = h;
  r.rho = s.rho;
  r.drho_dh = s.drho_dh;
  r.omega = 1.0 + h / (3.0 * s.rho) * s.drho_dh;
  r.evaluations = it + 1;
  r.converged = done;
  r.bisected = bisected;
  return r;
}

}  // namespace emden
