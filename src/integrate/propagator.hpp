// One kick-drift-kick leapfrog step over a domain (e.g. Springel 2005, MNRAS 364, eq. 21),
// as a sequence of propagator stages (as SPH-EXA's propagators):
//   kick(dt/2) + drift(dt) with the old accelerations  ->  sync (tree, Morton order)
//   -> density and h (with Omega, div v, curl v)  ->  viscosity switch  ->  gravity
//   -> hydro forces  ->  kick(dt/2) with the new accelerations.
// Velocity-dependent forces (viscosity, conductivity) see velocities and energies
// predicted to the end of the step.  The propagator holds no particle state between steps;
// the run's clocks and outputs stay in Simulation.
#pragma once

#include <string>
#include <vector>

#include "domain/domain.hpp"
#include "integrate/block_steps.hpp"
#include "gravity/gravity.hpp"
#include "sph/eos.hpp"
#include "sph/hydro.hpp"
#include "util/phase_timer.hpp"

namespace emden {

// "negative internal energy in N particles ... first IDs: ..." for the particles `neg`.
std::string negative_u_report(const Particles& p, const std::vector<std::size_t>& neg);
// RunFailure with that report if any particle has u < 0 (on every rank: the report of the
// lowest rank that has one).
void throw_if_negative_u(const Particles& p, const Comm& comm);

class Propagator {
 public:
  // gravity may be null (no self-gravity); direct selects O(N^2) summation.
  Propagator(const Kernel& kernel, const EquationOfState& eos, const Hydro& hydro, Gravity* gravity, bool direct,
             PhaseSeconds& phases)
      : kernel_(kernel), eos_(eos), hydro_(hydro), gravity_(gravity), direct_(direct), phases_(phases) {}

  // sync -> density -> switch -> gravity -> forces at the current positions.  Returns the
  // reordering sync applied.  Throws RunFailure (without step and time: the caller adds
  // them) if the h solve did not converge or a kernel support exceeds half a periodic box.
  std::vector<std::size_t> forces(Domain& d, double dt_prev, DensityStats& stats) const;

  // One KDK step of size dt.
  void step(Domain& d, double dt, DensityStats& stats) const;

  // Block time steps: one step from the current synchronisation point to the next.
  // Opens the steps of the particles whose step ended at tl.ti (bins from dt_allowed, kick
  // by half their step), drifts every particle to the next tick at which some step ends
  // (positions; velocities, u, h, rho and pressure predicted), computes density, gravity
  // and forces of the particles whose step ends there and closes their steps (second half
  // kick, new dt_allowed and bin), then applies the limiter to the new bins, waking up (and
  // computing at once) the neighbours whose steps are too long.  Throws RunFailure as forces().
  BlockStepReport block_step(Domain& d, BlockTimeline& tl, const BlockSettings& bs, DensityStats& stats) const;

 private:
  void check_support_fits_box(const Domain& d) const;
  // density -> switch -> gravity -> forces for every particle (act = nullptr, global
  // step dt_prev) or the active ones, each loop divided between the ranks (Domain) and
  // followed by the exchange of its results.
  void divided_forces(Domain& d, const ActiveSet* act, double dt_prev, DensityStats& stats) const;
  void check_density(const DensityStats& stats) const;
  // divided_forces on a distributed domain (Domain::distributed): each rank its own
  // particles, with the halo fetched as the loops' walks need it (in passes), the tree's
  // boxes and moments from the leaves' owners.  ti: the integer time the active particles'
  // steps end at (the halo's active flags).
  void distributed_forces(Domain& d, ActiveSet* act, std::int64_t ti, double dt_prev, DensityStats& stats) const;
  // One round of the limiter: step_arrays().cap from the sweep of step_arrays().source
  // (limiter_sweep; collective on a distributed domain).
  void limiter_caps(Domain& d, int levels) const;
  // The limiter over bins that are all new (every particle opening a step: a segment's
  // start): lowered until every pair of neighbours is within 2^levels; dt_allowed with them.
  void limit_new_bins(Domain& d, int levels, double tick) const;
  mutable std::int64_t ti_ = 0;  // (block_step: its sync point, for distributed_forces)

  const Kernel& kernel_;
  const EquationOfState& eos_;
  const Hydro& hydro_;
  Gravity* gravity_;
  bool direct_;
  PhaseSeconds& phases_;
};

}  // namespace emden
