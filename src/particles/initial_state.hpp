// The state a run starts from: the particles at the start time, the region they live in and
// an optional relaxation stage, as the generators (ics/) and the initial-condition reader
// (io/ic_reader.hpp) make it.
#pragma once

#include <cstddef>
#include <string>

#include "particles/particles.hpp"
#include "util/box.hpp"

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

}  // namespace emden
