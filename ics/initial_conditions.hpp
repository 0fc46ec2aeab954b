// Initial conditions: the particle state at t = 0 and the domain it lives in.
#pragma once

#include <string>

#include "particles/initial_state.hpp"
#include "particles/particles.hpp"
#include "util/box.hpp"
#include "util/params.hpp"

namespace emden {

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
