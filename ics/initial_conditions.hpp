// Initial conditions: the particle state at t = 0 and the domain it lives in.
#pragma once

#include <string>

#include "sph/particles.hpp"
#include "util/box.hpp"
#include "util/params.hpp"

namespace emden {

// Optional damped relaxation before t = 0 (the polytrope's ic.relax_time): the star runs
// for `time` with velocities damped as v *= exp(-damping dt) and the pressure held on
// P = K rho^Gamma (fixed entropy), then gets its velocities (rigid rotation omega about z
// plus velocity_scale * r / radius) and u *= energy_factor, and the clock starts at 0.
struct Relaxation {
  double time = 0.0;      // 0: no relaxation
  double damping = 0.0;   // 1/code time
  double K = 0.0, Gamma = 0.0;
  double energy_factor = 1.0, omega = 0.0, velocity_scale = 0.0, radius = 1.0;
};

struct InitialConditions {
  Particles particles;  // pos, vel, mass, u, id (1..N), h (a first guess), alpha set
  Box box;              // periodic box or open boundaries
  double time = 0.0;    // start time (a file may carry its own)
  Relaxation relax;     // optional relaxation stage before t = 0
  // MPI (an IC file read in slices): the particles are rows [first, first + size) of total,
  // this rank's share in rank order; total = 0: every particle.
  std::size_t total = 0, first = 0;
  // A file: the first non-finite value of a dataset the run does not read (Density,
  // Acceleration, ...), "" if none; make_initial_conditions refuses the file for it.
  std::string unread_defect;
};

// Dispatches on ic.generator: "file" reads ic.file, otherwise the named generator.
// Throws InputError for bad values (via Params::fail, naming file/line/key).
InitialConditions make_initial_conditions(const Params& params);

// The generators (ics/*.cpp), each reading its own ic.* keys.
InitialConditions make_sod(const Params& params);
InitialConditions make_sedov(const Params& params);
InitialConditions make_uniform(const Params& params);
InitialConditions make_evrard(const Params& params);
InitialConditions make_polytrope(const Params& params);
InitialConditions make_turbulent_cloud(const Params& params);

// Kernel-agnostic first guess of h from the local mean spacing: h = hfact (m/rho)^(1/3).
double initial_h_guess(double mass, double density, double hfact);

// sph.hfact, or the default of sph.kernel when sph.hfact = 0.
double hfact_from_params(const Params& params);

// Specific internal energy of gas at this pressure and density: P / ((gamma - 1) rho)
// with eos.gamma.  For gamma = 1 (only meaningful when eos.type is not "ideal", which
// then fails) the equation of state ignores u and 1.5 P / rho is returned.
double u_from_pressure(const Params& params, double pressure, double density);

}  // namespace emden
