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
#include "util/exact_sum.hpp"
#include "util/phase_timer.hpp"

namespace emden {

// "negative internal energy in N particles ... first IDs: ..." for the particles `neg`.
std::string negative_u_report(const Particles& p, const std::vector<std::size_t>& neg);
// RunFailure with that report if any particle has u < 0 (on every rank: the report of the
// lowest rank that has one).
void throw_if_negative_u(const Particles& p, const Comm& comm);

// The particles one force computation updates and the halo it has fetched (propagator.cpp).
class ForceScope;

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
  // ---- the force pipeline, for one process and for many ranks alike
  // density -> switch -> gravity -> forces of every particle (act = nullptr, a global step
  // of length dt_prev) or of the active ones, whose steps end at integer time ti (the halo's
  // active flags).  On a distributed domain each rank computes its own particles, with the
  // halo fetched in passes as the loops' walks need it and the tree's boxes and moments
  // from the leaves' owners.
  void compute_forces(Domain& d, const ActiveSet* act, std::int64_t ti, double dt_prev, DensityStats& stats) const;
  void density_stage(Domain& d, ForceScope& scope, double dt_prev, DensityStats& stats) const;
  void switch_stage(Domain& d, const ActiveSet* act, double dt_prev, DensityStats& stats) const;
  void gravity_stage(Domain& d, ForceScope& scope) const;
  void hydro_forces_stage(Domain& d, ForceScope& scope) const;
  void check_support_fits_box(const Domain& d) const;
  void check_density(const DensityStats& stats) const;

  // ---- the block step's stages (block_step)
  void open_steps(Domain& d, BlockTimeline& tl, const BlockSettings& bs, ExactSum& lost) const;
  void refuse_collapsed_steps(const Domain& d, const BlockTimeline& tl, const BlockSettings& bs) const;
  void drift_to(Domain& d, const BlockTimeline& tl, std::int64_t ti1) const;
  void sync_tree(Domain& d, BlockTimeline& tl, const BlockSettings& bs, std::int64_t ti1, BlockStepReport& rep) const;
  void close_steps(Domain& d, const BlockTimeline& tl, const BlockSettings& bs, const std::vector<unsigned char>& which,
                   ExactSum& lost) const;
  // The limiter on the new steps, waking up the particles whose steps are too long for a
  // neighbour's new one; returns how many it woke (over every rank).
  std::size_t limit_and_wake(Domain& d, const BlockTimeline& tl, const BlockSettings& bs, std::int64_t ti1,
                             DensityStats& stats, ExactSum& lost) const;
  // One round of the limiter: step_arrays().cap from the sweep of step_arrays().source
  // (limiter_sweep; collective on a distributed domain).
  void limiter_caps(Domain& d, int levels) const;
  // The limiter over bins that are all new (every particle opening a step: a segment's
  // start): lowered until every pair of neighbours is within 2^levels; dt_allowed with them.
  void limit_new_bins(Domain& d, int levels, double tick) const;

  const Kernel& kernel_;
  const EquationOfState& eos_;
  const Hydro& hydro_;
  Gravity* gravity_;
  bool direct_;
  PhaseSeconds& phases_;
};

}  // namespace emden
