// SPH hydrodynamics with variable smoothing lengths (the "grad-h" formulation).
//
// Density and h are solved together, h = hfact (m/rho)^(1/3) (Springel & Hernquist 2002;
// Price & Monaghan 2007; Price 2012, JCP 231, 759, sec. 3.2), and the momentum and energy
// equations carry the Omega terms so that the discrete equations conserve momentum,
// angular momentum and energy exactly:
//   dv_i/dt = -sum_j m_j [ (P_i+q_i)/(Omega_i rho_i^2) grad_i W_ij(h_i)
//                         + (P_j+q_j)/(Omega_j rho_j^2) grad_i W_ij(h_j) ]
//   du_i/dt =  (P_i+q_i)/(Omega_i rho_i^2) sum_j m_j v_ij . grad_i W_ij(h_i)  + conduction
// Artificial viscosity in the signal-velocity form (Monaghan 1997), written per particle
// as in Phantom (Price et al. 2018, PASA 35, e031): q_i = -1/2 rho_i (alpha_i c_i + beta|w_ij|) w_ij
// for approaching pairs (w_ij = v_ij . rhat_ij < 0).  Artificial conductivity (Price 2008,
// JCP 227, 10040): du_i/dt += sum_j m_j alpha_u v_sig^u (u_i - u_j) Fbar_ij / rhobar_ij.
// With adaptive gravitational softening the extra grad-h gravity term of Price & Monaghan
// (2007, eq. 37) is added here:  -sum_j m_j/2 [zeta_i/Omega_i grad W(h_i) + zeta_j/Omega_j grad W(h_j)].
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "util/work_range.hpp"
#include "sph/eos.hpp"
#include "sph/kernel.hpp"
#include "particles/particles.hpp"
#include "tree/octree.hpp"
#include "util/params.hpp"

namespace emden {

enum class ViscositySwitch { None, MorrisMonaghan, CullenDehnen };

struct HydroSettings {
  double hfact = 1.2;
  double h_tolerance = 1e-6;
  int h_max_iterations = 30;  // most evaluations of the h-rho solve per particle (>= 1)
  ViscositySwitch viscosity_switch = ViscositySwitch::CullenDehnen;
  double alpha = 1.0, alpha_min = 0.0, alpha_max = 1.0, beta = 2.0, decay = 0.1;
  bool balsara = false;
  bool conductivity = true;
  double alpha_u = 1.0;
  bool conductivity_pressure_signal = true;
  bool gravity_grad_h = false;  // adaptive softening: compute zeta and the correction force
  double G = 1.0;

  static HydroSettings from_params(const Params& params, const Kernel& kernel);
};

struct DensityStats {
  std::int64_t iterations = 0;  // total h iterations over particles
  std::int64_t bisections = 0;  // particles that needed the bisection fallback
  int max_iterations = 0;
  double mean_neighbours = 0;
  std::int64_t solved = 0, neighbours = 0;  // particles solved and their neighbours, summed
  // Particles whose h-rho solve had not converged to h_tolerance after h_max_iterations
  // evaluations (they keep the last h tried), and the IDs of the first <= 5 of them in
  // particle order.  Hydro does not throw: the caller decides (Simulation: RunFailure).
  std::int64_t unconverged = 0;
  std::vector<std::uint64_t> unconverged_ids;
  std::vector<int> unconverged_index;  // their indices in p (passes on a distributed tree merge by them)
  // A distributed tree (Domain::distributed): the absent nodes (leaves) the walks met and the
  // groups (indices into Octree::groups()) that must be solved again once they are fetched.
  std::vector<int> absent_nodes, incomplete_groups;
};

// What a loop over a distributed tree could not complete: the absent leaves its walks met
// and its groups (indices into Octree::groups()) to compute again once they are fetched.
struct HaloNeeds {
  std::vector<int> absent_nodes, incomplete_groups;
};

namespace hydro_detail {
// What the force loop reads of a neighbour beyond the particle arrays: the quantities
// derived from them, computed once per particle so that both members of a pair use
// bit-identical values (the pairwise terms stay exactly antisymmetric).  What the arrays
// already hold (pos, vel, h, rho, cs, u, pressure, mass) is read from them.
struct ForceRecord {
  double hinv, h4inv;  // 1/h, 1/h^4
  double p_term;       // P / (Omega rho^2)
  double q_fac;        // 1 / (Omega rho^2)
  double alpha;        // viscosity coefficient (Balsara-limited if asked)
  double zeta_om;      // zeta / Omega (gravity grad-h term)
};
// The density loop's candidate lists, kept for the force loop of the same step (instead
// of a second tree walk per group).  density() walks each group with a margin -- radius
// kMargin x its largest support h, and every node within kMargin x its support radius -- and
// stores the list as ranges of particles (the walk appends whole leaves in tree order;
// ranges a few particles apart are joined: ~10 B per particle at N = 10^6).  forces() uses a
// group's list when it still holds everything a fresh symmetric walk would find: the
// group's largest support h is within the stored radius and no node's support radius has grown
// past kMargin x its value at the density walk (checked node by node); otherwise it walks
// again.  The list is then filtered
// per group (the particles within reach of the group's box) and per particle exactly as a
// fresh list: the neighbour lists, in tree order, and so the results, are bitwise the same.
struct NeighbourCache {
  static constexpr double kMargin = 1.2;
  const void* tree = nullptr;            // the tree of the density() call (nodes' address)
  std::size_t nnodes = 0;
  std::vector<int> work;                 // the groups solved (indices into Octree::groups())
  std::vector<float> node_support;       // each node's hsupport at the density walk, rounded down
  std::vector<std::vector<int>> ranges;  // per tree group: begin, end, begin, end, ...
  std::vector<double> radius;            // per tree group: the walk's radius
  bool ready = false;                    // filled by density(), not yet used by forces()
  std::int64_t used = 0, walked = 0;     // force-loop groups served from the cache / walked
  void release() {  // frees the lists; the counters stay
    NeighbourCache empty;
    empty.used = used;
    empty.walked = walked;
    *this = std::move(empty);
  }
};
// The kernel's w, w', softened potential and force polynomials (Kernel::pair_segments) as
// plain arrays, for the vectorised pair loops (sph/hydro_simd.inc).
struct KernelPolys {
  static constexpr int kMaxSeg = 4, kCoef = Poly::kMaxDegree + 1;
  int nseg = 0;
  double support = 2;  // Kernel::support()
  double hi[kMaxSeg] = {};  // segment s covers [hi[s-1], hi[s]) (the first from 0)
  int wdeg[kMaxSeg] = {}, dwdeg[kMaxSeg] = {}, pdeg[kMaxSeg] = {}, fdeg[kMaxSeg] = {};
  double w[kMaxSeg][kCoef] = {}, dw[kMaxSeg][kCoef] = {}, pot[kMaxSeg][kCoef] = {}, force[kMaxSeg][kCoef] = {};
  explicit KernelPolys(const Kernel& kernel);
};
}  // namespace hydro_detail

// Block time steps: the particles a loop updates and what it needs of their steps
// (nullptr everywhere, or no ActiveSet at all: every particle, one global step).
struct ActiveSet {
  const unsigned char* active = nullptr;  // active[i] != 0: particle i is updated
  const double* dt = nullptr;             // each particle's step that has just ended (code time)
  bool is_active(std::size_t i) const { return !active || active[i]; }
};

class Hydro {
 public:
  Hydro(const Kernel& kernel, const EquationOfState& eos, const HydroSettings& settings)
      : kernel_(kernel), eos_(eos), s_(settings), polys_(kernel) {}

  // Solves h and rho for every particle from the current h as first guess; fills rho, h,
  // omega, divv, curlv, ddivv_dt (from the previous divv over dt_prev), nneigh, zeta,
  // pressure and cs.  The tree must be built on p; it is refit with the new h.
  // With an ActiveSet only its active particles are solved: their h is taken as already
  // predicted (no continuity-equation guess here) and d(div v)/dt uses each one's own step.
  // With `range` (MPI: this rank's piece) only the tree groups that start in it are solved,
  // and unless it is every particle the tree is not refit (the caller refits once the
  // ranks have exchanged their h).
  DensityStats density(Particles& p, Octree& tree, double dt_prev, const ActiveSet* act = nullptr,
                       WorkRange range = {}) const;

  // Total acceleration into acc = hydro + acc_grav (computed before, or zero) + the grad-h
  // gravity term, which is also added to acc_grav; du/dt into dudt, the maximum signal speed
  // over neighbours into vsig_max.
  // With an ActiveSet only the active particles' values are written; the others serve as
  // neighbours with their predicted values.
  // With `range`, only the tree groups that start in it (the records of every particle are
  // still made: all serve as neighbours).
  // On a distributed tree, groups whose lists meet an absent leaf are skipped (nothing of
  // theirs written) and returned.
  HaloNeeds forces(Particles& p, const Octree& tree, const ActiveSet* act = nullptr, WorkRange range = {}) const;

  // Time-dependent viscosity switch after density(): Cullen & Dehnen (2010) sets alpha
  // directly; Morris & Monaghan (1997) fills dalpha_dt for the integrator.
  // With an ActiveSet: its active particles, each with its own step.
  void update_viscosity_switch(Particles& p, double dt, const ActiveSet* act = nullptr) const;

  // Frees the buffers kept between calls (before writing files and tree rebuilds: lower
  // peak memory; the next forces() allocates them again).
  void release_buffers() const {
    records_.clear();
    records_.shrink_to_fit();
    cache_.release();
  }

  // The neighbour cache between density() and forces() (hydro_detail::NeighbourCache): on
  // by default; off, forces() always walks the tree (tests and benchmarks compare the two).
  void set_neighbour_cache(bool on) const { cache_on_ = on; }
  // Force-loop groups served from the cache and walked again, since construction.
  std::int64_t cache_used() const { return cache_.used; }
  std::int64_t cache_walked() const { return cache_.walked; }

  const HydroSettings& settings() const { return s_; }
  const Kernel& kernel() const { return kernel_; }
  const EquationOfState& eos() const { return eos_; }

 private:
  const Kernel& kernel_;
  const EquationOfState& eos_;
  HydroSettings s_;
  hydro_detail::KernelPolys polys_;  // the kernel's polynomials for the vectorised pair loops
  // Per-particle records of the force loop, kept between calls (block steps call it often).
  mutable std::vector<hydro_detail::ForceRecord> records_;
  mutable hydro_detail::NeighbourCache cache_;
  mutable bool cache_on_ = true;
};

}  // namespace emden
