// The time-step limiter of block steps, applied to the new steps (Saitoh & Makino 2009,
// ApJ 697, L99; as SWIFT's timestep_limiter, Schaller et al. 2024, sec. 6.3): neighbours
// (r < support max(h_i, h_j)) keep their steps within 2^levels of each other.
//
// One sweep walks the neighbours j of every `source` particle i (one that has just been
// given a new bin) and lowers cap[j] to bin[i] + levels by atomic minimum (the result is
// independent of the order of the pairs and of the thread count).  The caller applies the
// caps: a particle with a new step has its new bin lowered (and is a source of the next
// sweep, until nothing changes); a particle in the middle of its step whose bin exceeds
// its cap is woken up, its new step within the cap (Propagator::block_step).  Every pair
// with a new step is covered: two new steps are each other's sources, and a step in
// progress across the synchronisation point is longer than any step that starts there.
#pragma once

#include <vector>

#include "util/work_range.hpp"
#include "particles/particles.hpp"
#include "tree/octree.hpp"

namespace emden {

// Returns the absent leaves (a distributed tree) that the walks met, sorted, once each:
// the caller fetches them and sweeps again (the minima are idempotent).  Only the groups
// of `range` are walked.  bin: every held particle's bin; cap: every held particle's cap.
std::vector<int> limiter_sweep(const Particles& p, const Octree& tree, double support, const unsigned char* source,
                               const int* bin, int levels, int* cap, const WorkRange& range);

}  // namespace emden
