// Polytrope: a Lane-Emden star of index n = ic.polytrope_index, mass ic.mass and radius
// ic.radius (G = gravity.G), optionally rotating and/or homologously contracting or
// expanding, in open space.
//
// Particles: a uniform sphere from lattice_in_sphere (ic.lattice, ic.seed,
// ic.glass_steps; N = ic.particles, 20000 when 0) stretched radially onto the
// Lane-Emden mass profile m(r)/M (stretch_map.hpp), equal masses M/N.
//
// Thermal state.  The star's own adiabatic index is 1 + 1/n: its pressure is
// P(r) = K_LE rho^(1+1/n) = P_c theta^(n+1), rho(r) = rho_c theta^n (lane_emden.hpp).
// Whatever eos.gamma is, each particle gets the u that makes the given equation of
// state reproduce exactly that pressure at the Lane-Emden density of its radius,
//   u = P / ((eos.gamma - 1) rho)   (u_from_pressure; P/rho = P_c theta / rho_c),
// so the star starts in hydrostatic equilibrium with the code's EOS even when
// eos.gamma != 1 + 1/n (it then responds to perturbations with eos.gamma, not 1+1/n).
// u is then multiplied by ic.energy_factor (< 1: a star out of equilibrium that
// collapses).  With eos.type = "polytropic" the EOS ignores u and uses eos.K, which
// should then equal K_LE = LaneEmden::K(M, R, G) for equilibrium.
//
// Velocities: rigid rotation ic.omega about the z axis plus a homologous radial
// velocity ic.velocity_scale * r / R; then the centre of mass is moved to the origin
// and the net momentum removed.
//
// ic.relax_time > 0: the star is returned at rest with the equilibrium u, and
// Simulation::start relaxes it (damped, entropy fixed on P = K_LE rho^(1+1/n)) before
// applying the velocities and ic.energy_factor (see Relaxation in initial_conditions.hpp).
#include <algorithm>
#include <cmath>

#include "ics/initial_conditions.hpp"
#include "ics/lane_emden.hpp"
#include "ics/lattice.hpp"
#include "ics/stretch_map.hpp"

namespace emden {

InitialConditions make_polytrope(const Params& params) {
  const double n_index = params.get_double("ic.polytrope_index");
  const double M = params.get_double("ic.mass");
  const double R = params.get_double("ic.radius");
  const double G = params.get_double("gravity.G");
  const double energy_factor = params.get_double("ic.energy_factor");
  const double omega = params.get_double("ic.omega");
  const double vscale = params.get_double("ic.velocity_scale");
  std::int64_t n_target = params.get_int("ic.particles");
  if (n_target == 0) n_target = 20000;
  const LatticeType type = lattice_type_from_name(params.get_string("ic.lattice"));

  const double relax_time = params.get_double("ic.relax_time");
  if (relax_time > 0.0 && n_index == 0.0)
    params.fail("ic.relax_time", "relaxation holds P = K rho^(1+1/n) fixed: not defined for n = 0");
  if (!(n_index >= 0.0 && n_index < 5.0))
    params.fail("ic.polytrope_index", "the Lane-Emden index must satisfy 0 <= n < 5");

  const LaneEmden le(n_index);
  const double xi1 = le.xi1();
  const double rho_c = le.rho_c(M, R);
  const double p_c = le.central_pressure(M, R, G);

  std::vector<Vec3> pts = lattice_in_sphere(type, R, n_target,
                                            static_cast<std::uint64_t>(params.get_int("ic.seed")),
                                            static_cast<int>(params.get_int("ic.glass_steps")));
  if (pts.empty()) params.fail("ic.particles", "the lattice holds no particles");
  stretch_to_mass_profile(pts, R, [&](double r) { return le.mass_fraction(r / R * xi1); });
  const std::size_t n = pts.size();
  const double m = M / static_cast<double>(n);

  // h guess from the Lane-Emden density, which vanishes at the surface: do not use a
  // density below that at the radius enclosing 1 - N^(-1/3) of the mass, about where
  // the outermost lattice layer lands.
  const double hfact = hfact_from_params(params);
  const double r_outer = le.radius_enclosing(1.0 - std::cbrt(1.0 / static_cast<double>(n)), R);
  const double rho_floor = le.density(r_outer, M, R);

  InitialConditions ic;
  ic.box.periodic = false;
  Particles& p = ic.particles;
  p.resize(n);
  Vec3 com{0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const double r = norm(pts[i]);
    const double theta = le.theta(r / R * xi1);
    const double rho = le.density(r, M, R);
    p.pos[i] = pts[i];
    p.mass[i] = m;
    // P / rho = P_c theta^(n+1) / (rho_c theta^n) = P_c theta / rho_c (no 0/0 at the surface).
    p.u[i] = (relax_time > 0.0 ? 1.0 : energy_factor) * u_from_pressure(params, p_c * theta, rho_c);
    p.h[i] = initial_h_guess(m, std::max(rho, rho_floor), hfact);
    com += pts[i];
  }
  // The Lane-Emden profile was laid out around the lattice centre; moving the whole
  // star keeps each particle's u and h consistent with its place in it.
  com = com / static_cast<double>(n);
  if (relax_time > 0.0) {
    for (std::size_t i = 0; i < n; ++i) p.pos[i] -= com;
    Relaxation& rx = ic.relax;
    rx.time = relax_time;
    // ic.relax_damping is per dynamical time sqrt(R^3 / G M).
    rx.damping = params.get_double("ic.relax_damping") / std::sqrt(R * R * R / (G * M));
    rx.Gamma = 1.0 + 1.0 / n_index;
    rx.K = p_c / std::pow(rho_c, rx.Gamma);
    rx.energy_factor = energy_factor;
    rx.omega = omega;
    rx.velocity_scale = vscale;
    rx.radius = R;
    return ic;
  }
  Vec3 vmean{0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    p.pos[i] -= com;
    const Vec3& x = p.pos[i];
    p.vel[i] = omega * Vec3{-x.y, x.x, 0.0} + (vscale / R) * x;
    vmean += p.vel[i];
  }
  vmean = vmean / static_cast<double>(n);  // equal masses
  for (Vec3& v : p.vel) v -= vmean;
  return ic;
}

}  // namespace emden
