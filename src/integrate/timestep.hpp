// Time-step criteria of one particle (pure function of its state), shared by the global
// step (the minimum over particles) and the block steps (each particle its own):
//   Courant      dt = C h / v_sig,max                       (Monaghan 1997)
//   force        dt = f sqrt(h / |a|); with a fixed softening eps the gravitational part
//                uses eps instead of h (Power et al. 2003; GADGET-4)
//   energy       dt = f_u u / |du/dt| where u falls (optional)
#pragma once

#include <algorithm>
#include <cmath>

#include "particles/particles.hpp"

namespace emden {

struct TimestepCriteria {
  double courant = 0.3, force_factor = 0.25, energy_factor = 0.0;
  double eps_fixed = 0.0;  // gravity.softening when gravity is on (0: adaptive or no gravity)
  bool evolve_u = true;    // the EOS integrates u (the energy criterion applies)
  double dt_max = 0.0;     // > 0: no step longer than this

  // The particle's largest stable step, without dt_max.
  double particle(const Particles& p, std::size_t i) const {
    const double h = p.h[i];
    double dti = courant * h / std::max(p.vsig_max[i], 1e-300);
    if (eps_fixed > 0) {
      const double ah = norm(p.acc[i] - p.acc_grav[i]), ag = norm(p.acc_grav[i]);
      if (ah > 0) dti = std::min(dti, force_factor * std::sqrt(h / ah));
      if (ag > 0) dti = std::min(dti, force_factor * std::sqrt(eps_fixed / ag));
    } else {
      const double a = norm(p.acc[i]);
      if (a > 0) dti = std::min(dti, force_factor * std::sqrt(h / a));
    }
    if (evolve_u && energy_factor > 0 && p.dudt[i] < 0 && p.u[i] > 0)
      dti = std::min(dti, energy_factor * p.u[i] / -p.dudt[i]);
    return dti;
  }
  double capped(double dt) const { return dt_max > 0 ? std::min(dt, dt_max) : dt; }
};

}  // namespace emden
