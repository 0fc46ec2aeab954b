// Sedov-Taylor blast: uniform periodic gas (make_uniform) with ic.blast_energy added as
// internal energy to the particles nearest the centre of the box, weighted by the run's kernel.
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "sph/kernel.hpp"

namespace emden {

InitialConditions make_sedov(const Params& params) {
  InitialConditions ic = make_uniform(params);
  Particles& p = ic.particles;
  const std::size_t n = p.size();
  const double E = params.get_double("ic.blast_energy");
  const std::size_t k_req =
      std::min<std::size_t>(n, static_cast<std::size_t>(params.get_int("ic.blast_neighbours")));

  // Distances to the centre, nearest first (ties by index: deterministic).
  const Vec3 centre = (ic.box.lo + ic.box.hi) * 0.5;
  std::vector<std::pair<double, std::size_t>> d(n);
  for (std::size_t i = 0; i < n; ++i) d[i] = {norm(ic.box.separation(p.pos[i], centre)), i};
  std::sort(d.begin(), d.end());

  // The k nearest, extended to close the last shell of equal distance (lattices come in
  // symmetric shells; cutting one would make the blast anisotropic).
  std::size_t k = std::max<std::size_t>(1, k_req);
  const double tol = 1e-9 * (d[k - 1].first + d[n - 1].first);
  while (k < n && d[k].first - d[k - 1].first <= tol) ++k;

  // Kernel support halfway between the last heated particle and the next one, so every
  // heated particle has a positive weight and the next has none.
  // The run's own kernel (sph.kernel), so the deposit has the shape the SPH sums use.
  const Kernel kernel(params.get_string("sph.kernel"));
  const double r_last = d[k - 1].first;
  double r_support = k < n ? 0.5 * (r_last + d[k].first) : 1.01 * r_last;
  if (!(r_support > 0.0)) r_support = 1.0;  // a single particle at the centre
  const double h = r_support / kernel.support();

  double wsum = 0.0;
  std::vector<double> w(k);
  for (std::size_t q = 0; q < k; ++q) {
    w[q] = kernel.w(d[q].first / h);
    wsum += w[q];
  }
  // du_i = E w_i / (m_i sum w): sum_i m_i du_i = E.
  for (std::size_t q = 0; q < k; ++q) {
    const std::size_t i = d[q].second;
    p.u[i] += E * w[q] / (wsum * p.mass[i]);
  }
  return ic;
}

}  // namespace emden
