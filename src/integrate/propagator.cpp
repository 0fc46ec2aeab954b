#include "integrate/propagator.hpp"

#include <algorithm>
#include <sstream>

#include "util/errors.hpp"

namespace emden {

std::string negative_u_report(const Particles& p, const std::vector<std::size_t>& neg) {
  // A negative u means the step was too long for the expansion (pdV) rate: no floor is
  // applied (it would create energy); the run stops.  time.energy_factor limits such steps.
  std::ostringstream msg;
  msg << "negative internal energy in " << neg.size() << " particles (u = " << p.u[neg[0]]
      << " for the first); set time.energy_factor (e.g. 0.3) to limit the step by u / |du/dt|; first IDs:";
  for (std::size_t k = 0; k < std::min<std::size_t>(neg.size(), 5); ++k) msg << " " << p.id[neg[k]];
  return msg.str();
}

void Propagator::check_support_fits_box(const Domain& d) const {
  // The minimum-image convention counts each neighbour once only while the kernel
  // support is below half the box side.
  const Particles& p = d.particles();
  const Vec3 L = d.box().size();
  const double half = 0.5 * std::min({L.x, L.y, L.z});
  std::size_t worst = 0;
  for (std::size_t i = 1; i < p.size(); ++i)
    if (p.h[i] > p.h[worst]) worst = i;
  if (p.size() && kernel_.support() * p.h[worst] >= half) {
    std::ostringstream msg;
    msg << "particle " << p.id[worst] << " has kernel support " << kernel_.support() * p.h[worst]
        << " >= half the periodic box side " << half << ": use a wider box or more particles";
    throw RunFailure(msg.str());
  }
}

std::vector<std::size_t> Propagator::forces(Domain& d, double dt_prev, DensityStats& stats) const {
  Particles& p = d.particles();
  std::vector<std::size_t> order;
  {
    PhaseTimer t(phases_, "tree");
    order = d.sync(kernel_.support());
  }
  {
    PhaseTimer t(phases_, "density");
    stats = hydro_.density(p, d.tree(), dt_prev);
    if (stats.unconverged > 0) {
      // An h that did not converge within sph.h_max_iterations is not kept silently.
      std::ostringstream msg;
      msg << "the h-density solve did not converge for " << stats.unconverged << " particles (sph.h_max_iterations = "
          << hydro_.settings().h_max_iterations << ", sph.h_tolerance = " << hydro_.settings().h_tolerance
          << "); first IDs:";
      for (std::uint64_t id : stats.unconverged_ids) msg << " " << id;
      throw RunFailure(msg.str());
    }
    if (d.box().periodic) check_support_fits_box(d);
    hydro_.update_viscosity_switch(p, dt_prev);
  }
  {
    PhaseTimer t(phases_, "gravity");
    if (gravity_) {
      if (direct_) gravity_->compute_direct(p);
      else gravity_->compute(p, d.tree());
    } else {
      std::fill(p.acc_grav.begin(), p.acc_grav.end(), Vec3());
      std::fill(p.potential.begin(), p.potential.end(), 0.0);
    }
  }
  {
    PhaseTimer t(phases_, "forces");
    hydro_.forces(p, d.tree());
  }
  return order;
}

void Propagator::step(Domain& d, double dt, DensityStats& stats) const {
  Particles& p = d.particles();
  const std::size_t n = p.size();
  const bool evolve_u = eos_.evolves_u();
  const HydroSettings& hs = hydro_.settings();
  const bool mm = hs.viscosity_switch == ViscositySwitch::MorrisMonaghan;
  std::vector<Vec3> v_half(n);
  std::vector<double> u_half(n);
  {
    // Kick by dt/2 and drift by dt with the old accelerations.
    PhaseTimer t(phases_, "integrate");
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      v_half[i] = p.vel[i] + (0.5 * dt) * p.acc[i];
      u_half[i] = evolve_u ? p.u[i] + 0.5 * dt * p.dudt[i] : p.u[i];
      p.pos[i] += dt * v_half[i];
      // Predicted end-of-step values for the velocity-dependent terms.
      p.vel[i] = v_half[i] + (0.5 * dt) * p.acc[i];
      if (evolve_u) p.u[i] = u_half[i] + 0.5 * dt * p.dudt[i];
      if (mm) {
        p.alpha[i] += dt * p.dalpha_dt[i];
        p.alpha[i] = std::min(std::max(p.alpha[i], hs.alpha_min), hs.alpha_max);
      }
    }
  }
  // A predicted u below zero would give a negative pressure in the force loop.
  if (evolve_u) {
    std::vector<std::size_t> neg;
    for (std::size_t i = 0; i < n; ++i)
      if (p.u[i] < 0) neg.push_back(i);
    if (!neg.empty()) throw RunFailure(negative_u_report(p, neg));
  }
  // The sync reorders the particles: apply the same order to the half-step values.
  const std::vector<std::size_t> order = forces(d, dt, stats);
  if (!order.empty()) {
    std::vector<Vec3> v2(n);
    std::vector<double> u2(n);
    for (std::size_t k = 0; k < n; ++k) v2[k] = v_half[order[k]], u2[k] = u_half[order[k]];
    v_half.swap(v2);
    u_half.swap(u2);
  }
  {
    // Second kick by dt/2 with the new accelerations.
    PhaseTimer t(phases_, "integrate");
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      p.vel[i] = v_half[i] + (0.5 * dt) * p.acc[i];
      if (evolve_u) {
        p.u[i] = u_half[i] + 0.5 * dt * p.dudt[i];
        p.pressure[i] = eos_.pressure(p.rho[i], p.u[i]);
        p.cs[i] = eos_.sound_speed(p.rho[i], p.u[i]);
      }
    }
  }
}

}  // namespace emden
