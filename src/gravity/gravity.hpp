// Self-gravity with kernel-consistent softening (Price & Monaghan 2007, MNRAS 374, 1347).
//
// Pair interaction between particles i and j with softening lengths h_i and h_j (the
// kernel's h: the softening is zero beyond support h):
//   phi_ij = -G m_j * 1/2 [Phi(r/h_i)/h_i + Phi(r/h_j)/h_j]             (Kernel::pot)
//   a_ij   = -G m_j * 1/2 [F(r/h_i)/h_i^2 + F(r/h_j)/h_j^2] (x_i - x_j)/r  (Kernel::force = M/q^2)
// symmetric in i and j, so the direct sum conserves momentum and angular momentum to
// round-off; beyond both supports it is Newtonian, -G m_j / r.  With a fixed softening
// (gravity.softening > 0) both h's are that length; with 0 they are the smoothing lengths.
// The grad-h (zeta) correction belongs to the SPH force loop, not here.
//
// Self term convention: the potential holds no self-interaction -- phi_i sums over j != i
// only, so E_pot = 1/2 sum_i m_i phi_i carries no softened self energy.
//
// Tree solver: Barnes-Hut on the shared octree, one walk per target group (up to 64
// particles of consecutive small nodes; they share one interaction list), multipoles up
// to the traceless quadrupole (gravity.multipole_order = 2) or octupole (3) about the centre
// of mass.  gravity.cpp documents the opening
// criteria, the cost and the reproducibility guarantees.
#pragma once

#include <algorithm>
#include <cstddef>
#include <functional>
#include <vector>

#include "util/work_range.hpp"
#include "sph/kernel.hpp"
#include "particles/particles.hpp"
#include "tree/octree.hpp"
#include "util/params.hpp"

namespace emden {

namespace gravity_detail {
// Interaction lists of one group walk: particle ranges and node indices (into the tree's
// contiguous, Morton-ordered arrays), reused between calls so the walk does not allocate
// once they have reached their working size.
struct alignas(64) Lists {  // one per thread: own cache lines (no false sharing)
  std::vector<int> newton;  // [begin, end) particle ranges beyond every softening radius
  std::vector<int> soft_leaves;  // leaves that may hold softened pairs
  std::vector<int> nodes;   // nodes accepted as multipoles
  // Per subblock of 8 targets: the soft leaves split into Newtonian and possibly softened
  // particle ranges.
  std::vector<int> sub_newton, sub_soft;
  std::vector<int> absent;  // nodes the walk needs whose particles this rank does not hold
  void clear() {
    newton.clear();
    soft_leaves.clear();
    nodes.clear();
    absent.clear();
  }
};
// A target group: a contiguous particle range (one node, or consecutive sibling nodes)
// whose particles share one tree walk.
struct Group {
  int begin, end;
  Vec3 bmin, bmax;  // bounding box of its particles
  double rsoft;     // max softening radius support * eps over its particles
};
// What the tree walk reads of a node, packed together (the walk is memory bound).
struct WalkNode {
  double bmin[3], bmax[3];  // bounding box
  double com[3];            // centre of mass
  double l2;                // (node size)^2 for the opening criteria
  double rsoft;             // max softening radius support * eps over the node's particles
  double gml2;              // G M l^2 for the relative criterion
  int next, begin, count;   // as TreeNode
  int flags;                // kLeaf | kMassless
  static constexpr int kLeaf = 1, kMassless = 2;
};
// The kernel's softened force and potential as plain coefficient arrays (from
// Kernel::gravity_segments), for the SIMD copies of Kernel::force_pot.
// What a parent needs of an octupole node besides its moments to shift them: the trace
// vector T_a = O_abb of its raw octupole and s2 = sum m d^2.
struct Shift {
  double t[3], s2;
};
struct SoftKernel {
  static constexpr int kMaxSeg = 4;
  int nseg = 0;
  double support = 2;  // Kernel::support()
  double hi[kMaxSeg], mass_const[kMaxSeg];
  int fdeg[kMaxSeg], pdeg[kMaxSeg];
  double fc[kMaxSeg][Poly::kMaxDegree + 1], pc[kMaxSeg][Poly::kMaxDegree + 1];
};
// The kernel's softened force and potential polynomials laid out for the pair loops
// (std::logic_error for a kernel with no or too many gravity segments).
SoftKernel soft_kernel_of(const Kernel& kernel);
}  // namespace gravity_detail

struct GravitySettings {
  double G = 1;
  bool direct = false;           // gravity.solver = "direct": O(N^2) summation
  // (the defaults are the parameters' defaults, param_schema.cpp)
  double theta = 0.5;            // geometric opening angle (also the relative criterion's fallback)
  bool relative = true;          // gravity.criterion = "relative" (GADGET-2 style), else geometric
  double error_tolerance = 0.002;
  int order = 3;                 // gravity.multipole_order: 2 quadrupole, 3 octupole nodes
  double softening = 0;          // > 0: fixed softening length eps used as the kernel's h
                                 // for every particle; 0: adaptive, eps_i = h_i
  // Reads gravity.*; params.fail() on contradictory settings (relative criterion with
  // error_tolerance 0; tree with theta 0).
  static GravitySettings from_params(const Params& params);
};

struct GravityStats {
  double interactions_per_particle = 0;  // (node + particle interactions) / N
  double node_interactions = 0;          // particle-multipole evaluations, summed over targets
  double particle_interactions = 0;      // particle-particle evaluations, summed over targets
};

class Gravity {
 public:
  Gravity(const Kernel& kernel, const GravitySettings& s);

  // Computes p.acc_grav and p.potential (specific, G included) for every particle.
  // The tree must have been built on p (same order) and refit; the node multipoles (mass,
  // centre of mass, traceless quadrupole and octupole about it, max softening radius) are computed here
  // each call.  With settings.direct it calls compute_direct and ignores the tree.
  // Throws InputError for periodic boxes (not supported).
  // With `active` (block steps) only the particles with active[i] != 0 are computed (every
  // particle still acts as a source, at its current position).
  // With `range` (MPI: this rank's piece) only the groups that start in it are computed.
  GravityStats compute(Particles& p, const Octree& tree, const unsigned char* active = nullptr,
                       WorkRange range = {});

  // A tree spread over MPI ranks (Domain::distributed): compute() in three parts.
  // prepare_distributed() computes the moments: this rank's leaves [l0, l1) (indices into
  // tree.leaves()) from its particles, the others' from `exchange`, which gets `per` doubles
  // per leaf, this rank's filled in, and must fill in every other leaf's (all-gathered from
  // their owners); the internal nodes from their children, bitwise as compute() does them.
  // absent_nodes() walks this rank's groups and returns the nodes (sorted) whose particles
  // the walks need and this rank does not hold; once Domain has fetched them (pos, mass, h),
  // evaluate_distributed() computes (std::logic_error if a walk still meets an absent node).
  using LeafExchange = std::function<void(std::vector<double>& per_leaf, int per)>;
  void prepare_distributed(const Particles& p, const Octree& tree, int l0, int l1, const LeafExchange& exchange);
  std::vector<int> absent_nodes(Particles& p, const Octree& tree, const unsigned char* active, WorkRange range);
  GravityStats evaluate_distributed(Particles& p, const Octree& tree, const unsigned char* active, WorkRange range);

  // O(N^2) direct summation with the same softening.
  // `sources`: the particles that attract, in the order summed (default: all, in order;
  // a distributed run passes every particle held, in the global order).
  void compute_direct(Particles& p, const unsigned char* active = nullptr, WorkRange range = {},
                      const std::vector<int>* sources = nullptr) const;

  // The first particle of every target group compute() would make on this tree, in order:
  // the places where the work may be divided between ranks (no octree group of
  // Octree::groups() straddles them either, so the SPH loops divide there as well).
  static std::vector<int> group_starts(const Octree& tree);

  // E_pot = 1/2 sum_i m_i potential_i (no self energy, see above).
  static double potential_energy(const Particles& p);

  const GravitySettings& settings() const { return s_; }

  // Node size used by the opening criteria (see gravity.cpp).  Internal choice, exposed
  // only so benchmarks can compare the two measures.
  enum class NodeSize { CellSide, ComCorner };
  void set_node_size(NodeSize n) { node_size_ = n; }
  // Groups walked together (1..8; gravity.cpp: walk_batch).  Internal, for the tests that
  // check that every batch gives each group the lists of the scalar walk (1: that walk).
  void set_walk_lanes(int lanes) { walk_lanes_ = std::max(1, std::min(8, lanes)); }

 private:
  void compute_moments(const Particles& p, const Octree& tree, const double* eps, int l0, int l1,
                       const LeafExchange* exchange);
  const double* set_softening(const Particles& p);  // eps_ / epsinv_ for p; returns eps
  void refresh_view(const Octree& tree);             // the walk nodes' begin from the tree's view
  GravityStats walk_and_apply(Particles& p, const Octree& tree, const unsigned char* active, WorkRange range,
                              std::vector<int>* absent_out);
  void make_groups(const Octree& tree);
  double eps_of(const Particles& p, std::size_t i) const { return s_.softening > 0 ? s_.softening : p.h[i]; }

  Kernel kernel_;
  GravitySettings s_;
  double support_;  // kernel_.support()
  NodeSize node_size_ = NodeSize::ComCorner;
  int walk_lanes_ = 8;
  int mom_stride_;                // doubles per node in moments_ (gravity.cpp: layout)
  std::vector<double> moments_;   // per tree node: com, mass, quadrupole (and octupole)
  std::vector<gravity_detail::WalkNode> walk_;
  std::vector<gravity_detail::Shift> shift_;  // per node (octupole order)
  std::vector<double> eps_;     // fixed softening: per particle softening length (else p.h is)
  std::vector<double> epsinv_;  // 1 / softening length, per particle
  gravity_detail::SoftKernel soft_kernel_;
  std::vector<gravity_detail::Group> groups_;  // target groups of the current call

  std::vector<gravity_detail::Lists> lists_;  // one per batch lane and thread, reused between calls
  std::vector<int> work_groups_;              // the groups computed in the current call
};

}  // namespace emden
