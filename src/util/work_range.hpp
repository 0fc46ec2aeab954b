// The particles one process computes in the divided loops (density, gravity, forces): a
// contiguous range of the Morton-ordered arrays, cut where no work group straddles it
// (Domain::distribute).  The default range is every particle.
#pragma once

#include <omp.h>

#include <cstddef>
#include <limits>

namespace emden {

struct WorkRange {
  std::size_t begin = 0, end = std::numeric_limits<std::size_t>::max();
  // If set: each loop adds the wall seconds it spent on a particle here (its group's time
  // shared by the group's computed particles), the measured cost distribute balances.
  double* cost = nullptr;
  // If set: only the tree groups g (indices into Octree::groups()) with only_groups[g] != 0
  // (a loop's second pass over the groups its first could not complete on a distributed tree).
  const unsigned char* only_groups = nullptr;
  bool has(std::size_t i) const { return i >= begin && i < end; }
  bool whole(std::size_t n) const { return begin == 0 && end >= n; }
};

// Times one work group of a loop into WorkRange::cost (nothing without a cost array): the
// seconds from construction to destruction, shared by the computed (active) particles of
// [begin, end).  Timing only steers the division of work, never a result.
class GroupClock {
 public:
  GroupClock(const WorkRange& r, const unsigned char* active, int begin, int end)
      : cost_(r.cost), active_(active), begin_(begin), end_(end), t0_(cost_ ? omp_get_wtime() : 0.0) {}
  ~GroupClock() {
    if (!cost_) return;
    int n = 0;
    for (int i = begin_; i < end_; ++i) n += !active_ || active_[i];
    if (n == 0) return;
    const double share = (omp_get_wtime() - t0_) / n;
    for (int i = begin_; i < end_; ++i)
      if (!active_ || active_[i]) cost_[i] += share;
  }
  GroupClock(const GroupClock&) = delete;
  GroupClock& operator=(const GroupClock&) = delete;

 private:
  double* cost_;
  const unsigned char* active_;
  int begin_, end_;
  double t0_;
};

}  // namespace emden
