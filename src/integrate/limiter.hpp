// The time-step limiter of block steps, applied to the new steps (Saitoh & Makino 2009,
// ApJ 697, L99; as SWIFT's timestep_limiter, Schaller et al. 2024, sec. 6.3): neighbours
// (r < zeta max(h_i, h_j)) keep their steps within 2^levels of each other.
//
// One sweep walks the neighbours of every `source` particle i (one that has just been given
// a new bin) and lowers, by atomic minimum (the result is independent of the order of the
// pairs and of the thread count),
//   cap[j] to bin[i] + levels   (j may not step longer than 2^levels times i: scatter)
//   cap[i] to bin[j] + levels   (nor i longer than 2^levels times any neighbour: gather)
// The caller applies the caps: a particle with a new step has its new bin lowered (and is a
// source of the next sweep, until nothing changes); a particle in the middle of its step
// whose bin exceeds its cap is woken up (Propagator::block_step).
#pragma once

#include <vector>

#include "domain/work_range.hpp"
#include "sph/particles.hpp"
#include "tree/octree.hpp"

namespace emden {

// Returns the absent leaves (a distributed tree) that the walks met, sorted, once each:
// the caller fetches them and sweeps again (the minima are idempotent).  Only the groups
// of `range` are walked.  bin: every held particle's bin; cap: every held particle's.
std::vector<int> limiter_sweep(const Particles& p, const Octree& tree, double zeta, const unsigned char* source,
                               const int* bin, int levels, int* cap, const WorkRange& range);

}  // namespace emden
