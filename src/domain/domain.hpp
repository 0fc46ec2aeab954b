// The particles, the region they live in and the one octree that serves both the
// neighbour search and gravity, and how the processes of an MPI run share the work.
//
// Every rank holds every particle and builds the same tree (the same Morton keys, the same
// nodes).  The expensive loops are divided: divide_work() cuts the Morton-ordered arrays
// into one contiguous piece per rank, of about equal work, at the starts of gravity target
// groups (which are octree-group boundaries too, so no work group is split); each rank
// computes its piece [begin(), end()), and exchange() then gives every rank the others'
// results.  What a particle gets never depends on the division: results are bitwise
// identical for any number of ranks.  Without MPI there is one piece, every particle.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "domain/work_range.hpp"
#include "parallel/comm.hpp"
#include "sph/particles.hpp"
#include "tree/octree.hpp"
#include "util/box.hpp"

namespace emden {

class Domain {
 public:
  Domain() : comm_(Comm::world()) {}

  Particles& particles() { return p_; }
  const Particles& particles() const { return p_; }
  const Box& box() const { return box_; }
  void set_box(const Box& box) { box_ = box; }
  Octree& tree() { return tree_; }
  const Octree& tree() const { return tree_; }
  const Comm& comm() const { return comm_; }

  // This rank's piece of the particles (all of them on one rank), after divide_work().
  std::size_t begin() const { return cuts_.empty() ? 0 : cuts_[comm_.rank()]; }
  std::size_t end() const { return cuts_.empty() ? p_.size() : cuts_[comm_.rank() + 1]; }
  // This rank's piece for the divided loops; with several ranks the loops also time their
  // groups into cost() (zeroed here for the particles they are about to compute).
  WorkRange range(const unsigned char* active);
  // Each particle's measured cost (seconds) of its last density + gravity + forces
  // evaluation, the same on every rank (sent with the forces' results); follows the
  // particles when sync() reorders them.
  std::vector<double>& cost() { return cost_; }

  // Sorts the particles along the Morton curve and rebuilds the octree over their current
  // positions (node support radii support_ratio * h).  Returns the permutation applied
  // (new index k holds old index order[k]), for arrays kept outside the particles.
  std::vector<std::size_t> sync(double support_ratio) {
    std::vector<std::size_t> order;
    tree_.build(p_, box_, support_ratio, &order);
    if (!order.empty() && cost_.size() == order.size()) {
      std::vector<double> c(order.size());
      for (std::size_t k = 0; k < order.size(); ++k) c[k] = cost_[order[k]];
      cost_.swap(c);
    }
    return order;
  }

  // Cuts the pieces for the loops that follow: the particles to compute are the active
  // ones (every particle with active = nullptr), each weighted by its last measured cost
  // (cost(); equal weights before anything was measured).
  void divide_work(const unsigned char* active);

  // Every rank gets the values the other ranks computed in their pieces (the active
  // particles of each piece, or all of them) of the given per-particle arrays.
  struct Fields {
    std::vector<std::vector<double>*> scalars;
    std::vector<std::vector<Vec3>*> vectors;
    std::vector<int*> ints;  // arrays of p.size() ints
  };
  void exchange(const unsigned char* active, const Fields& f);

  // The block step's per-particle scratch arrays (Propagator::block_step), kept between
  // steps so that they are not allocated (and page-faulted) anew each step.
  struct StepArrays {
    std::vector<unsigned char> active;
    std::vector<double> dt_own;
    std::vector<int> nb_min, wake;
  };
  StepArrays& step_arrays() { return step_; }

  // Bytes this rank received in exchanges since the start (the benchmark's figure).
  double bytes_received() const { return comm_.bytes_received(); }

 private:
  Particles p_;
  Box box_;
  Octree tree_;
  Comm comm_;
  std::vector<std::size_t> cuts_;  // size()+1 piece boundaries (empty: one piece)
  std::vector<double> cost_;
  std::vector<double> buf_, all_;
  StepArrays step_;
};

}  // namespace emden
