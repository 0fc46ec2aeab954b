// Turbulent cloud: a uniform sphere of mass ic.mass and radius ic.radius with a
// Gaussian random turbulent velocity field (turbulence.hpp), in open space.
//
// Particles: lattice_in_sphere (ic.lattice, ic.seed, ic.glass_steps; N = ic.particles,
// 20000 when 0), equal masses M/N, centre of mass moved to the origin.
//
// Velocities: a field with P(k) = |v_k|^2 ~ k^-ic.turb_slope (per mode; E(k) ~
// k^(2 - turb_slope)) and projection ic.turb_mode, on an ic.turb_grid^3 periodic grid
// covering the cube [-R, R]^3 (seed ic.seed), interpolated trilinearly to the
// particles; the mean (mass-weighted) velocity is removed and the velocities scaled so
// that E_kin / |E_pot| = ic.virial_ratio, with the analytic potential energy of a
// uniform sphere E_pot = -(3/5) G M^2 / R (G = gravity.G).
//
// Thermal energy: u = 1.5 ic.temperature_cs^2 for an ideal gas (the thermal energy of
// gas whose isothermal sound speed is cs, u = cs^2 / (gamma - 1) with gamma = 5/3).  The
// non-evolving EOSs (isothermal, polytropic, barotropic) set u from rho themselves and
// their sound speed is eos.cs: a value of ic.temperature_cs given for them is refused
// unless it equals eos.cs, so that it cannot silently do nothing.
#include <cmath>

#include "ics/initial_conditions.hpp"
#include "ics/lattice.hpp"
#include "ics/turbulence.hpp"

namespace emden {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

InitialConditions make_turbulent_cloud(const Params& params) {
  const double M = params.get_double("ic.mass");
  const double R = params.get_double("ic.radius");
  const double G = params.get_double("gravity.G");
  const double virial = params.get_double("ic.virial_ratio");
  const double cs = params.get_double("ic.temperature_cs");
  if (params.get_string("eos.type") != "ideal" && params.origin("ic.temperature_cs") != "default" &&
      cs != params.get_double("eos.cs"))
    params.fail("ic.temperature_cs", "has no effect with eos.type = \"" + params.get_string("eos.type") +
                                         "\": the gas's sound speed is eos.cs (remove the key or set it equal)");
  const int grid = static_cast<int>(params.get_int("ic.turb_grid"));
  const double slope = params.get_double("ic.turb_slope");
  const TurbulenceMode mode = turbulence_mode_from_name(params.get_string("ic.turb_mode"));
  const auto seed = static_cast<std::uint64_t>(params.get_int("ic.seed"));
  std::int64_t n_target = params.get_int("ic.particles");
  if (n_target == 0) n_target = 20000;
  const LatticeType type = lattice_type_from_name(params.get_string("ic.lattice"));

  std::vector<Vec3> pts = lattice_in_sphere(type, R, n_target, seed,
                                            static_cast<int>(params.get_int("ic.glass_steps")));
  if (pts.empty()) params.fail("ic.particles", "the lattice holds no particles");
  const std::size_t n = pts.size();
  const double m = M / static_cast<double>(n);

  const TurbulentField field = make_turbulent_field(grid, 2.0 * R, slope, mode, seed, Vec3{-R, -R, -R});

  InitialConditions ic;
  ic.box.periodic = false;
  Particles& p = ic.particles;
  p.resize(n);
  Vec3 com{0, 0, 0}, vmean{0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    p.vel[i] = field.sample(pts[i]);
    com += pts[i];
    vmean += p.vel[i];
  }
  com = com / static_cast<double>(n);
  vmean = vmean / static_cast<double>(n);  // equal masses

  double ekin = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    p.vel[i] -= vmean;
    ekin += 0.5 * m * norm2(p.vel[i]);
  }
  const double epot = 0.6 * G * M * M / R;  // |E_pot| of a uniform sphere
  const double target = virial * epot;
  double scale = 0.0;
  if (target > 0.0) {
    if (!(ekin > 0.0)) params.fail("ic.turb_grid", "the turbulent field vanishes at the particles");
    scale = std::sqrt(target / ekin);
  }

  const double rho = 3.0 * M / (4.0 * kPi * R * R * R);
  const double h = initial_h_guess(m, rho, hfact_from_params(params));
  const double u = 1.5 * cs * cs;
  for (std::size_t i = 0; i < n; ++i) {
    p.pos[i] = pts[i] - com;
    p.vel[i] *= scale;
    p.mass[i] = m;
    p.u[i] = u;
    p.h[i] = h;
  }
  return ic;
}

}  // namespace emden
