// The particles one process updates, the region they live in and the one octree that
// serves both the neighbour search and gravity.
//
// Today a domain holds every particle.  With MPI it will hold one rank's contiguous piece
// of the Morton curve plus halo copies of its neighbours' particles: the loops already
// update only [begin(), end()), and sync() is where the exchange will go.
#pragma once

#include <cstddef>
#include <vector>

#include "sph/particles.hpp"
#include "tree/octree.hpp"
#include "util/box.hpp"

namespace emden {

class Domain {
 public:
  Particles& particles() { return p_; }
  const Particles& particles() const { return p_; }
  const Box& box() const { return box_; }
  void set_box(const Box& box) { box_ = box; }
  Octree& tree() { return tree_; }
  const Octree& tree() const { return tree_; }

  // The particles this domain updates (all of them without MPI).
  std::size_t begin() const { return 0; }
  std::size_t end() const { return p_.size(); }

  // Sorts the particles along the Morton curve and rebuilds the octree over their current
  // positions (node support radii support_ratio * h).  Returns the permutation applied
  // (new index k holds old index order[k]), for arrays kept outside the particles.
  std::vector<std::size_t> sync(double support_ratio) {
    std::vector<std::size_t> order;
    tree_.build(p_, box_, support_ratio, &order);
    return order;
  }

 private:
  Particles p_;
  Box box_;
  Octree tree_;
};

}  // namespace emden
