// Evrard (1988, MNRAS 235, 911) collapse: a cold gas sphere of mass M and radius R
// with rho = M / (2 pi R^2 r), at rest, u = u0 G M / R.
#include <algorithm>
#include <cmath>

#include "ics/initial_conditions.hpp"
#include "ics/lattice.hpp"

namespace emden {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

InitialConditions make_evrard(const Params& params) {
  const double M = params.get_double("ic.mass");
  const double R = params.get_double("ic.radius");
  std::int64_t n_target = params.get_int("ic.particles");
  if (n_target == 0) n_target = 10000;
  const LatticeType type = lattice_type_from_name(params.get_string("ic.lattice"));

  // A uniform sphere stretched radially: the enclosed fraction (r/R)^2 of the Evrard
  // profile equals the uniform fraction (r_old/R)^3, so r = R (r_old/R)^(3/2).
  std::vector<Vec3> pts = lattice_in_sphere(type, R, n_target,
                                            static_cast<std::uint64_t>(params.get_int("ic.seed")),
                                            static_cast<int>(params.get_int("ic.glass_steps")));
  const std::size_t n = pts.size();
  Vec3 com{0, 0, 0};
  for (Vec3& x : pts) {
    x *= std::sqrt(norm(x) / R);
    com += x;
  }
  com = com / static_cast<double>(n);

  const double m = M / static_cast<double>(n);
  const double u = params.get_double("ic.u0") * params.get_double("gravity.G") * M / R;
  const double hfact = hfact_from_params(params);
  // rho diverges at the centre but the particles do not: do not guess h below its value
  // at r = R n^(-2/3), well inside the innermost particle (at about R n^(-1/2)).
  const double r_floor = R * std::pow(static_cast<double>(n), -2.0 / 3.0);

  InitialConditions ic;
  ic.box.periodic = false;
  Particles& p = ic.particles;
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    p.pos[i] = pts[i] - com;
    p.vel[i] = Vec3{0, 0, 0};
    p.mass[i] = m;
    p.u[i] = u;
    const double r = std::max(norm(p.pos[i]), r_floor);
    p.h[i] = initial_h_guess(m, M / (2.0 * kPi * R * R * r), hfact);
  }
  return ic;
}

}  // namespace emden
