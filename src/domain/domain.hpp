// The particles, the region they live in and the one octree that serves both the
// neighbour search and gravity, and, on several MPI ranks, how the particles are spread over
// them ("Distributed state" below; docs/mpi.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "util/work_range.hpp"
#include "parallel/comm.hpp"
#include "particles/particles.hpp"
#include "tree/octree.hpp"
#include "util/box.hpp"

namespace emden {

class Domain {
 public:
  Domain() : comm_(Comm::world()) {}
  explicit Domain(const Comm& comm) : comm_(comm) {}  // (tests: Comm() is one process)

  Particles& particles() { return p_; }
  const Particles& particles() const { return p_; }
  const Box& box() const { return box_; }
  void set_box(const Box& box) { box_ = box; }
  Octree& tree() { return tree_; }
  const Octree& tree() const { return tree_; }
  const Comm& comm() const { return comm_; }

  // This rank's own particles for the loops; with several ranks the loops also time their
  // groups into cost() (zeroed here for the particles they are about to compute).
  WorkRange range(const unsigned char* active);
  // Each own particle's measured cost (seconds) of its last density + gravity + forces
  // evaluation: distribute() cuts the pieces by it; it migrates with the particles.
  std::vector<double>& cost() { return cost_; }

  // Sorts the particles along the Morton curve and rebuilds the octree over their current
  // positions (node support radii support_ratio * h).  Returns the permutation applied
  // (new index k holds old index order[k]), for arrays kept outside the particles.
  // On K > 1 ranks: distribute() (particles move between ranks; no permutation returned).
  std::vector<std::size_t> sync(double support_ratio) {
    if (comm_.size() > 1) {
      distribute(support_ratio);
      return {};
    }
    std::vector<std::size_t> order;
    tree_.build(p_, box_, support_ratio, &order);
    if (!order.empty() && cost_.size() == order.size()) {
      std::vector<double> c(order.size());
      for (std::size_t k = 0; k < order.size(); ++k) c[k] = cost_[order[k]];
      cost_.swap(c);
    }
    return order;
  }

  // The block step's per-particle scratch arrays (Propagator::block_step), kept between
  // steps so that they are not allocated (and page-faulted) anew each step.
  struct StepArrays {
    std::vector<unsigned char> active;
    std::vector<double> dt_own;
    std::vector<int> cap;                         // the limiter's bound on each held particle's bin
    std::vector<unsigned char> source, woken;     // the limiter's sources; the particles it woke
  };
  StepArrays& step_arrays() { return step_; }

  // Bytes this rank received in exchanges since the start (the benchmark's figure).
  double bytes_received() const { return comm_.bytes_received(); }

  // ---- Distributed state (src/domain/distributed.cpp, on K > 1 ranks; docs/mpi.md):
  // each rank holds only its own piece of the Morton-ordered particles, p[0, own()), and,
  // while forces are computed, halo copies of other ranks' leaves after them, p[own(), ...),
  // whole leaves in the order they were fetched (a walk meets them in the tree's order
  // whatever their place in p: a loop's lists, and so its sums, are those of one process;
  // held particles never move during a step, so lists kept between loops stay valid).
  // Every rank builds the same global tree
  // from the all-gathered Morton keys; a node's `begin` is an index into p where this rank
  // holds all of its particles, Octree::kAbsent elsewhere.  The owners compute their leaves'
  // boxes (and gravity moments) and all-gather them, so every node is bitwise the same on
  // every rank and the same as one process's.
  //
  // Sorts every rank's particles along the global Morton curve, cuts the curve into K
  // pieces of equal measured work per unit time (cost() / 2^time_bin: a particle's cost
  // once per step; equal weights before anything was measured) at
  // gravity-group starts, moves each particle (every field of the registry, and `extra`
  // per-particle arrays) to its piece's rank, and builds the tree.  The particles must be
  // in the previous global order on entry (any contiguous slices, in rank order: ties of
  // equal keys keep that order, as build() keeps them).
  void distribute(double support_ratio, const std::vector<std::vector<double>*>& extra = {});
  // distribute() with the keys in p.tree_key and the root cell given (a restart: the tree
  // the run had, bitwise; the particles in that tree's order, any slices in rank order).
  void distribute_from_keys(double support_ratio, const Vec3& root_center, double root_half);
  // K > 1: keeps this rank's share of the particles (every rank holds the same N, in order:
  // initial conditions, a restart file read whole), rows [N r / K, N (r + 1) / K).
  void keep_slice();
  // Every particle, in the global order, on every rank (the files' writers); the own
  // particles only are held between steps.
  Particles gather_all() const;
  bool distributed() const { return distributed_; }
  std::size_t own() const { return distributed_ ? own_ : p_.size(); }
  std::size_t global_count() const { return distributed_ ? n_global_ : (sliced_total_ ? sliced_total_ : p_.size()); }
  // The particles are already this rank's slice (rows N r / K ...) of `total`, in order
  // (a restart file read in slices): keep_slice() leaves them.
  void adopt_slice(std::size_t total) { sliced_total_ = comm_.size() > 1 ? total : 0; }
  std::size_t global_first() const { return distributed_ ? piece_[comm_.rank()] : 0; }
  const std::vector<std::size_t>& pieces() const { return piece_; }
  // Bounding boxes and supports again (positions or h changed): own leaves here, the
  // others' all-gathered, the rest from the children.
  void refit_distributed(double support_ratio);
  // Per-leaf values (per doubles for each leaf of tree().leaves(), in order) of which this
  // rank computed its own leaves' [own_leaf_begin(), own_leaf_end()): every leaf's, from
  // their owners, on every rank (collective; counted as `kind` traffic).
  void allgather_leaf_values(std::vector<double>& per_leaf, int per, Comm::Traffic kind) const;
  // Halo: the particles of the given nodes (absent here: every leaf below them) fetched
  // from their owners, the registry's `fields` set, the rest default; the tree's view
  // updated.  Collective: every rank calls it (with its own list).
  void fetch_halo(const std::vector<int>& nodes, FieldSet fields);
  // The owners send the current values of `fields` of every halo particle.
  void update_halo(FieldSet fields);
  // min-reduces cap[halo particle] into the owners' cap[] (block steps' limiter).
  void reduce_halo_min(std::vector<int>& cap);
  // Back to the own particles only.
  void drop_halo();
  // Load balance between rebuilds: add_work() adds this rank's measured compute seconds of
  // a step; when the largest rank's work since the pieces were cut exceeds the mean by more
  // than kImbalance (after at least kBalanceSteps steps), the pieces are cut again by
  // cost over the same tree (distribute_from_keys: the results do not change) and the
  // particles migrate.  Collective; returns whether it re-balanced.
  static constexpr double kImbalance = 0.10;
  static constexpr int kBalanceSteps = 4;
  void add_work(double seconds) { work_since_balance_ += seconds; }
  bool rebalance_if_needed(double support_ratio);
  std::int64_t rebalances() const { return rebalances_; }
  // The particles held here (own and halo), as indices into p, in the global order.
  std::vector<int> local_in_global_order() const;
  std::size_t halo_size() const { return p_.size() - own(); }
  // Each own leaf's node, in order (the leaves whose boxes this rank computes).
  int own_leaf_begin() const { return leaf0_; }
  int own_leaf_end() const { return leaf1_; }
  // The first leaf (index into tree().leaves()) of each rank's piece, K + 1 entries.
  const std::vector<int>& leaf_pieces() const { return leaf_piece_; }

 private:
  Particles p_;
  Box box_;
  Octree tree_;
  Comm comm_;
  std::vector<double> cost_;
  StepArrays step_;
  // distributed state
  void update_view();
  int owner_of_leaf(int leaf_index) const;
  void distribute_impl(double support_ratio, const std::vector<std::vector<double>*>& extra, const Vec3* root_center,
                       double root_half);
  bool distributed_ = false;
  std::size_t n_global_ = 0, own_ = 0, sliced_total_ = 0;
  double work_since_balance_ = 0.0;
  int steps_since_balance_ = 0;
  std::int64_t rebalances_ = 0;
  std::vector<std::size_t> piece_;  // K + 1: the global index of each rank's first particle
  std::vector<int> leaf_piece_;     // K + 1: the first leaf of each rank's piece
  int leaf0_ = 0, leaf1_ = 0;       // this rank's leaves
  // halo: per owner rank, the leaves (indices into tree().leaves()) held here, in the order
  // they were fetched; where each held leaf's particles start in p (-1: not held)
  std::vector<std::vector<int>> halo_from_;
  std::vector<long long> leaf_at_;
  std::vector<std::vector<int>> exported_;  // per rank: the leaves of mine it holds, in its order
};

}  // namespace emden
