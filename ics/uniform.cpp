// Uniform gas at rest in the periodic cube [0, ic.box_size)^3 (tests, and the base of
// the Sedov blast).
#include <cmath>

#include "ics/initial_conditions.hpp"
#include "ics/lattice.hpp"

namespace emden {

InitialConditions make_uniform(const Params& params) {
  std::int64_t n_target = params.get_int("ic.particles");
  if (n_target == 0) n_target = 32 * 32 * 32;
  const double L = params.get_double("ic.box_size");
  const double rho = params.get_double("ic.rho");
  const LatticeType type = lattice_type_from_name(params.get_string("ic.lattice"));
  const double spacing = L / std::cbrt(static_cast<double>(n_target));

  InitialConditions ic;
  ic.box.periodic = true;
  ic.box.lo = Vec3{0, 0, 0};
  ic.box.hi = Vec3{L, L, L};
  std::vector<Vec3> pts =
      lattice_in_box(type, ic.box.lo, ic.box.hi, spacing,
                     static_cast<std::uint64_t>(params.get_int("ic.seed")),
                     static_cast<int>(params.get_int("ic.glass_steps")));

  const std::size_t n = pts.size();
  const double m = rho * L * L * L / static_cast<double>(n);
  const double u = u_from_pressure(params, params.get_double("ic.pressure"), rho);
  const double h = initial_h_guess(m, rho, hfact_from_params(params));

  Particles& p = ic.particles;
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    p.pos[i] = pts[i];
    p.vel[i] = Vec3{0, 0, 0};
    p.mass[i] = m;
    p.u[i] = u;
    p.h[i] = h;
  }
  return ic;
}

}  // namespace emden
