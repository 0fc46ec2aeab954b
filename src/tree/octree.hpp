// One octree per step serves both the SPH neighbour search and the Barnes-Hut gravity walk.
//
// Build: particles are sorted along a Morton (Z-order) curve -- which also gives the
// particle arrays their cache locality -- and the tree is cut from the sorted keys, so
// every node owns a contiguous particle range.  Nodes are stored depth first with a
// "next" (skip) index, so walks need no stack: opening a node goes to index+1,
// skipping it goes to next.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "particles/particles.hpp"
#include "util/box.hpp"
#include "util/vec3.hpp"

namespace emden {

struct TreeNode {
  Vec3 center;          // geometric centre of the cubic cell
  double half = 0.0;    // half side of the cubic cell
  Vec3 bmin, bmax;      // tight bounding box of the node's particles
  double hsupport = 0;  // max support radius (support h) over the node's particles
  int begin = 0;        // first particle
  int count = 0;        // number of particles
  int next = 0;         // index of the node after this subtree (depth-first order)
  bool leaf = true;
};

// Up to kLanes groups' candidate searches done together (Octree::candidates_batch): each
// lane's group box [gmin, gmax] and radius, as candidates() takes them.
struct alignas(64) CandidateBatch {
  static constexpr int kLanes = 8;
  double gmin[3][kLanes], gmax[3][kLanes];
  double radius[kLanes];
  unsigned live = 0;  // lanes holding a group
  // symmetric searches: a node is taken within support_scale x its support radius (the
  // density loop searches with a margin, so that its lists serve the force loop too)
  double support_scale = 1.0;
  // (set by candidates_batch from the tree's box)
  bool periodic = false;
  double L[3] = {0, 0, 0};
};

class Octree {
 public:
  // leaf_size: most particles in a leaf; group_size: most particles in a "group", the unit
  // of work of the neighbour loops (one candidate walk serves the whole group).  At most the
  // gravity walk's target group (64 particles), so that the gravity groups' starts, where
  // Domain divides the work between ranks, never cut an octree group.  (Measured on the
  // collapsing Evrard sphere, N = 1e5: 64 makes density and forces ~25% faster than 16, as
  // the vectorised distance test is cheaper than a candidate walk; results are bitwise the
  // same for any group size, the neighbour lists being filtered in tree order.)
  explicit Octree(int leaf_size = 12, int group_size = 64) : leaf_size_(leaf_size), group_size_(group_size) {}

  // Sorts `p` in place along the Morton curve (all arrays permuted together) and builds the
  // tree, then refits it (bounding boxes and support radii kernel_support * h).
  // Periodic boxes use the box as root cell; open boundaries the particles' bounding cube.
  // If `order` is given it receives the permutation applied (new k = old order[k]), or is
  // left empty when the particles were already in order.
  void build(Particles& p, const Box& box, double kernel_support,
             std::vector<std::size_t>* order = nullptr);

  // ---- pieces of build() for a tree whose particles are spread over MPI ranks (Domain):
  // The root cell of build(): the periodic box's, or the cube around [lo, hi].
  static void root_cell(const Box& box, const Vec3& lo, const Vec3& hi, Vec3& center, double& half);
  // Morton key of x in the root cell (as build()).
  static std::uint64_t morton_key(const Vec3& x, const Vec3& center, double half);
  // The stable order of keys (new k = old order[k]), as build() sorts.
  static void stable_key_order(const std::vector<std::uint64_t>& keys, std::vector<std::size_t>& order);
  // The nodes, leaves and groups over sorted keys (every particle of the run, in order),
  // with particle indices into that global order; no bounding boxes or supports yet.
  void cut_from_keys(const std::vector<std::uint64_t>& sorted_keys, const Box& box, const Vec3& center,
                     double half);
  // Bounding boxes and supports of the leaves li in [l0, l1) (indices into leaves()) from
  // the particles, and of the internal nodes from their children (refit() = both over
  // every leaf).
  void refit_leaves(const Particles& p, double kernel_support, int l0, int l1);
  void refit_internal();
  // A node's particles as this process holds them: begin[k] the index of node k's first
  // particle in p (its particles contiguous there), or kAbsent where this process does not
  // hold them all.  Walks meet absent leaves as markers -1 - node (candidates_batch) or in
  // `absent` (candidates).  global_begin() keeps the indices into the global order.
  static constexpr int kAbsent = -1;
  void set_local_view(const std::vector<int>& begin);
  void set_node_box(int node, const Vec3& bmin, const Vec3& bmax, double hsupport) {
    nodes_[node].bmin = bmin;
    nodes_[node].bmax = bmax;
    nodes_[node].hsupport = hsupport;
  }
  const std::vector<int>& global_begin() const { return global_begin_; }
  bool partial() const { return partial_; }  // some node is absent

  // The same tree again from the keys of the last build(), stored in p.tree_key (the
  // particles must still be in that build's order), and that build's root cell: a restart
  // continues with the tree the run had, so that refits give bitwise the same nodes.
  void rebuild_from_keys(Particles& p, const Box& box, double kernel_support, const Vec3& root_center,
                         double root_half);
  const Vec3& root_center() const { return root_center_; }
  double root_half() const { return root_half_; }
  bool empty() const { return nodes_.empty(); }

  // Recompute bounding boxes and support radii bottom-up after h or positions changed
  // (positions may only move slightly: the node membership is kept).
  void refit(const Particles& p, double kernel_support);

  const std::vector<TreeNode>& nodes() const { return nodes_; }
  const std::vector<int>& leaves() const { return leaves_; }  // leaf node indices, in order
  // The largest nodes with at most group_size particles (leaves or internal), in order;
  // together they cover every particle once.
  const std::vector<int>& groups() const { return groups_; }
  const Box& box() const { return box_; }

  // Squared distance from a point to a node's bounding box (minimum image if periodic).
  double dist2_to_node(const Vec3& x, const TreeNode& n) const;
  // Squared distance between two bounding boxes (minimum image if periodic).
  double dist2_box_box(const Vec3& amin, const Vec3& amax, const TreeNode& n) const;

  // Appends to `out` every particle index j in nodes whose box lies within `radius` of the
  // group box [gmin, gmax].  With `symmetric`, a node is also taken when the group lies
  // within support_scale x the node's own support radius (so j's with support h_j > radius are
  // found too).
  void candidates(const Vec3& gmin, const Vec3& gmax, double radius, bool symmetric,
                  std::vector<int>& out, double support_scale = 1.0, std::vector<int>* absent = nullptr) const;

  // candidates() for each live lane of `b`, into out[lane] (appended), in one walk; the
  // same lists, in the same order (octree_simd.inc).  `b` is taken by value: the box's
  // periodicity is filled in here.
  void candidates_batch(CandidateBatch b, bool symmetric, std::vector<int>* out) const;

  // Brute force reference for tests: all j with |x_i - x_j| < radius (minimum image).
  static std::vector<int> brute_force_neighbours(const Particles& p, const Box& box,
                                                 const Vec3& x, double radius);

 private:
  // Nodes, leaves and groups from the sorted keys in p.tree_key, then refit.
  void cut(const Particles& p, const Vec3& center, double half, double kernel_support);
  void structure(const std::vector<std::uint64_t>& keys, const Vec3& center, double half);
  std::size_t count_nodes(const std::vector<std::uint64_t>& keys, int begin, int end, int level) const;
  int build_node(const std::vector<std::uint64_t>& keys, int begin, int end, int level,
                 const Vec3& center, double half);
  // Gap between intervals [lo_a, hi_a] and [lo_b, hi_b] along `axis` (periodic images too).
  double axis_gap(double lo_a, double hi_a, double lo_b, double hi_b, int axis) const {
    const double g = std::max(0.0, std::max(lo_b - hi_a, lo_a - hi_b));
    if (!box_.periodic || g == 0.0) return g;
    const double L = box_.hi[axis] - box_.lo[axis];
    const double g_plus = std::max(0.0, std::max(lo_b - hi_a - L, lo_a + L - hi_b));
    const double g_minus = std::max(0.0, std::max(lo_b - hi_a + L, lo_a - L - hi_b));
    return std::min(g, std::min(g_plus, g_minus));
  }

  int leaf_size_, group_size_;
  Box box_;
  Vec3 root_center_;
  double root_half_ = 0.0;
  std::vector<TreeNode> nodes_;
  std::vector<int> leaves_;
  std::vector<int> groups_;
  std::vector<int> global_begin_;  // set_local_view: each node's begin in the global order
  bool partial_ = false;
};

}  // namespace emden
