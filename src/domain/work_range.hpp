// The particles one process computes in the divided loops (density, gravity, forces): a
// contiguous range of the Morton-ordered arrays, cut where no work group straddles it
// (Domain::divide_work).  The default range is every particle.
#pragma once

#include <cstddef>
#include <limits>

namespace emden {

struct WorkRange {
  std::size_t begin = 0, end = std::numeric_limits<std::size_t>::max();
  bool has(std::size_t i) const { return i >= begin && i < end; }
  bool whole(std::size_t n) const { return begin == 0 && end >= n; }
};

}  // namespace emden
