// Self-gravity: softened direct summation and a Barnes-Hut tree walk with quadrupole or
// (the default) octupole nodes.
//
// Multipoles (gravity.multipole_order): mass, traceless quadrupole and, at order 3, the
// traceless octupole about each node's centre of mass; the field of 1/|r - s| expanded to
// that order (gravity_simd.inc: multipole_block).  The octupole cuts the
// error of the same interaction lists 2.5-6x for ~35% more time per call; with the relative
// criterion it is what lets the lists shrink without any error growing (README,
// Performance: "Octupole nodes and the relative criterion").
//
// Target groups.  The tree is walked once per target group: a contiguous particle range
// of at most kGroup = 64 particles -- a node, or consecutive small sibling nodes merged
// (octree leaves alone hold ~3 particles) -- whose particles share the interaction lists.
// B is the group's bounding box and s_B = support max eps_i its largest softening radius.
// Eight consecutive groups are walked together, one SIMD lane each (walk_batch): each gets
// exactly the lists, in the same order, of its own walk, for ~10% less gravity time on the
// collapsed Evrard sphere (the node tests are shared; the walk is bound by the chain of
// dependent node loads, each next node depending on the last test).
//
// Opening criteria, for each node N met by the walk:
//   * N is opened (never used as a multipole) when its bounding box overlaps B or lies
//     closer to B than max(s_B, s_N), s_N = support max eps_j over N.  So every softened pair
//     (r < support max(eps_i, eps_j)) is summed particle by particle exactly as in direct
//     summation, and multipoles are only used where every pair is Newtonian.
//   * Otherwise, with d = distance from the nearest point of B to N's centre of mass and
//     l = N's size = 2 max |corner - com| over the corners of N's bounding box (the
//     diameter of a COM-centred sphere that holds all of N), N is accepted when
//       geometric:  l / d < theta
//       relative:   G M l^2 / d^4 <= error_tolerance * min_{i in B} |a_i,old|
//                   (the default; GADGET-2 style, |a_old| = the previous call's |acc_grav|;
//                   a group with some |a_old| = 0, e.g. on the first call, uses the
//                   geometric test).
//     COM-corner size or cell side 2*half?  Measured at equal interactions per particle
//     (theta swept 0.3-1.0 for both): on uniform and Evrard spheres the COM-corner size
//     gives lower p99 and max errors at both ends of the range (uniform N = 3e4, ~1500
//     interactions: p99 / max 1.8e-3 / 1.4e-2 against 2.7e-3 / 1.8e-2; ~4300: 1.9e-4 /
//     7.8e-4 against 2.7e-4 / 1.6e-3) and is on par in between; on 10 Plummer clumps the
//     two are on par (cell side ~20% lower p99 mid-range).  The COM-corner size is used:
//     it bounds the particles' distance from the expansion centre, so theta keeps its
//     meaning when a COM sits near a cell edge.  (bench_emden gravity-accuracy --all.)
//   * An accepted node of at most kMinMultipole particles, and an unaccepted leaf outside
//     the softening range, is summed particle by particle with the Newtonian formula.
//
// Cost: the lists are applied with one SIMD lane per target (SSE2 / AVX2 / AVX-512 copies
// chosen at run time, gravity_simd.inc).  The possibly-softened leaves of a group are split
// again per subblock of 8 targets (fixed, whatever the vector width): leaves Newtonian for
// the whole subblock go to the plain Newtonian loop, the others to the softened loop, which
// sums the far pairs in its lanes and queues the pairs inside a softening radius; the queue
// is evaluated with SIMD over pairs (gravity_iact.hpp's soft_pair, one definition for the
// lanes and for direct summation's doubles) and accumulated in queue order.
//
// Reproducibility: each particle's sum is accumulated by one thread, lane by lane, in the
// fixed order of its group's lists (Newtonian particles; per subblock, its Newtonian leaves,
// then the far and, separately, the softened pairs of its possibly softened leaves;
// multipoles), with the same IEEE operations in every SIMD copy, so results are bitwise
// identical for any thread count, schedule and vector width.
#include "gravity/gravity.hpp"

#include <omp.h>

#include "util/simd_level.hpp"

#include <algorithm>
#include <cstddef>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace emden {

namespace {

constexpr int kGroup = 64;         // target group size: particles sharing one walk (at most)
constexpr int kChunk = 32;         // targets processed together (bigger groups: in chunks)
// One node's moments, doubles at moments_[node * stride]: com[3], mass, traceless quadrupole
// q[6] (xx, xy, xz, yy, yz, zz) -- the stride at multipole order 2 -- then at order 3 the
// traceless octupole (10, kOct order).
constexpr int kMass = 3, kQuad = 4, kOct3 = 10;
constexpr int kStrideQuad = 10, kStrideOct = 20;
constexpr int kMinMultipole = 3;   // accepted nodes this small are summed particle by particle

// The softened pair of gravity_iact.hpp for V = double (the vector copies: gravity_simd.inc).
#include "gravity/gravity_iact.hpp"

// Softened pair: a_i += m_j * f * (x_j - x_i), phi_i -= m_j * ph (G not included), for
// softening lengths hi, hj (hinvi = 1/hi, hinvj = 1/hj); gravity_iact::soft_pair for r2 > 0.
// Coincident distinct particles (r2 = 0): no force, the finite softened potential.
inline void softened_pair(const Kernel& K, const gravity_detail::SoftKernel& sk, double r2, double hi,
                          double hinvi, double hj, double hinvj, double& f, double& ph) {
  if (r2 == 0.0) {
    ph = 0.5 * (K.pot(0.0) / hi + K.pot(0.0) / hj);
    f = 0.0;
    return;
  }
  gravity_iact::soft_pair(sk, r2, hi, hinvi, hj, hinvj, f, ph);
}

// Appends [begin, end) to a list of particle ranges (merged with the last one if contiguous).
inline void push_range(std::vector<int>& v, int begin, int end) {
  if (!v.empty() && v.back() == begin) {  // contiguous with the previous range: extend it
    v.back() = end;
  } else {
    v.push_back(begin);
    v.push_back(end);
  }
}

// A node taken as particles whose particles this rank does not hold as one range (a
// distributed tree, Octree::kAbsent): its leaves' ranges in tree order, the same particles
// in the same order, where they are all held; else the node is absent (Domain fetches it).
inline void push_absent(const gravity_detail::WalkNode* walk, int node, gravity_detail::Lists& L) {
  const gravity_detail::WalkNode& nd = walk[node];
  if (!(nd.flags & gravity_detail::WalkNode::kLeaf)) {
    bool held = true;
    for (int k = node + 1; k < nd.next && held; ++k)
      if ((walk[k].flags & gravity_detail::WalkNode::kLeaf) && walk[k].begin < 0) held = false;
    if (held) {
      for (int k = node + 1; k < nd.next; ++k)
        if (walk[k].flags & gravity_detail::WalkNode::kLeaf) push_range(L.newton, walk[k].begin, walk[k].begin + walk[k].count);
      return;
    }
  }
  L.absent.push_back(node);
}

// Up to kLanes target groups walked together, one SIMD lane each (walk_batch in
// gravity_simd.inc): each group's bounding box, softening radius and criterion.
struct alignas(64) WalkBatch {
  static constexpr int kLanes = 8;
  double gmin[3][kLanes], gmax[3][kLanes];
  double grs[kLanes];        // support max eps over the group's targets
  double rel_bound[kLanes];  // error_tolerance * min |a_old| (relative criterion)
  double use_rel[kLanes];    // 1: relative criterion, 0: geometric
  unsigned live = 0;         // lanes holding a group
};

// Squared distance between the boxes [amin, amax] and [bmin, bmax] (0 if they overlap).
inline double box_box_d2(const Vec3& amin, const Vec3& amax, const double bmin[3], const double bmax[3]) {
  // (two-argument max: std::max({...}) over an initializer list costs the walk ~15% more)
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double g = std::max(0.0, std::max(bmin[k] - amax[k], amin[k] - bmax[k]));
    d2 += g * g;
  }
  return d2;
}

// Squared distance from point c to the box [amin, amax].
inline double point_box_d2(const double c[3], const Vec3& amin, const Vec3& amax) {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double g = std::max(0.0, std::max(amin[k] - c[k], c[k] - amax[k]));
    d2 += g * g;
  }
  return d2;
}

// The scalar walk of one group (lane `l` of B): the criteria of this file's header, node by
// node.  walk_batch gives every lane exactly these lists; this is the reference the tests
// compare it with (Gravity::set_walk_lanes(1)).
void walk_one_group(const gravity_detail::WalkNode* walk, int nnodes, const WalkBatch& B, int l, double theta2,
                    gravity_detail::Lists& L) {
  const Vec3 gmin(B.gmin[0][l], B.gmin[1][l], B.gmin[2][l]), gmax(B.gmax[0][l], B.gmax[1][l], B.gmax[2][l]);
  const double grs = B.grs[l], rel_bound = B.rel_bound[l];
  const bool use_rel = B.use_rel[l] != 0.0;
  int i = 0;
  while (i < nnodes) {
    const gravity_detail::WalkNode& nd = walk[i];
    const bool leaf = nd.flags & gravity_detail::WalkNode::kLeaf;
    if (nd.flags & gravity_detail::WalkNode::kMassless) {  // contributes nothing
      i = nd.next;
      continue;
    }
    const double db2 = box_box_d2(gmin, gmax, nd.bmin, nd.bmax);
    const double rs = std::max(grs, nd.rsoft);
    if (db2 > 0 && db2 >= rs * rs) {  // every pair is Newtonian
      const double d2 = point_box_d2(nd.com, gmin, gmax);
      const bool accept = use_rel ? nd.gml2 <= rel_bound * d2 * d2 : nd.l2 < theta2 * d2;
      if (accept && nd.count > kMinMultipole) {
        L.nodes.push_back(i);
        i = nd.next;
      } else if (accept || leaf) {
        if (nd.begin < 0) push_absent(walk, i, L);  // (Octree::kAbsent: not held here as one range)
        else push_range(L.newton, nd.begin, nd.begin + nd.count);
        i = nd.next;
      } else {
        ++i;
      }
    } else if (leaf) {
      if (nd.begin < 0) L.absent.push_back(i);
      else L.soft_leaves.push_back(i);
      i = nd.next;
    } else {
      ++i;
    }
  }
}

// Softened pairs waiting for their kernel evaluation (SIMD over pairs, see soft_block): in
// the order they were met, which is each target's list order; entries n .. n+7 are padding.
struct alignas(64) SoftPairs {
  static constexpr int kCap = 256;
  double dx[kCap + 8], dy[kCap + 8], dz[kCap + 8], r2[kCap + 8];
  double hi[kCap + 8], hinvi[kCap + 8], hj[kCap + 8], hinvj[kCap + 8];
  double f[kCap + 8], ph[kCap + 8];
  int t[kCap + 8], j[kCap + 8];
  int n = 0;
};

struct alignas(64) Targets {
  // Entries n .. n+7 are padding (copies of the last target) for partial SIMD blocks.
  double x[kChunk + 8], y[kChunk + 8], z[kChunk + 8], h[kChunk + 8], hinv[kChunk + 8];
  double ax[kChunk + 8], ay[kChunk + 8], az[kChunk + 8], pot[kChunk + 8];
  double sax[kChunk + 8], say[kChunk + 8], saz[kChunk + 8], spot[kChunk + 8];  // softened pairs
  int idx[kChunk + 8];
  int n = 0;
  SoftPairs sp;
};

using gravity_detail::SoftKernel;
using gravity_detail::Shift;

// What the softened pairs need besides the targets.
struct SoftContext {
  const double* pos;   // x, y, z of every particle
  const double* mass;
  const double* eps;   // softening lengths
  const double* epsinv; // 1 / eps
  double support;      // kernel support in units of h
  const Kernel* kernel;
  const SoftKernel* sk;
};

// One softened pair (inside a softening radius, or coincident) of target t and particle
// j: queued in T.sp for the SIMD kernel evaluation (the target itself is skipped).
inline void soft_pair_push(const SoftContext& c, Targets& T, int t, int j) {
  if (j == T.idx[t]) return;  // no self interaction
  SoftPairs& S = T.sp;
  const int k = S.n++;
  const double dx = c.pos[3 * j] - T.x[t], dy = c.pos[3 * j + 1] - T.y[t], dz = c.pos[3 * j + 2] - T.z[t];
  S.dx[k] = dx;
  S.dy[k] = dy;
  S.dz[k] = dz;
  S.r2[k] = dx * dx + dy * dy + dz * dz;
  S.hi[k] = T.h[t];
  S.hinvi[k] = T.hinv[t];
  S.hj[k] = c.eps[j];
  S.hinvj[k] = c.epsinv[j];
  S.t[k] = t;
  S.j[k] = j;
}

// The possibly softened leaves of one group (its list's soft_leaves) as arrays, padded to
// whole vectors, for the per-subblock test of which of them are Newtonian for all of the
// subblock's targets (classify_leaves in gravity_simd.inc).
struct SoftLeaves {
  std::vector<double> lo[3], hi[3], rsoft;
  std::vector<int> begin, end;
  std::vector<unsigned char> newton;  // classify_leaves' answer per leaf
  int n = 0;
  void fill(const gravity_detail::WalkNode* walk, const std::vector<int>& leaves) {
    n = static_cast<int>(leaves.size());
    const std::size_t cap = static_cast<std::size_t>(n) + 8;
    for (int a = 0; a < 3; ++a) lo[a].resize(cap), hi[a].resize(cap);
    rsoft.resize(cap);
    begin.resize(cap);
    end.resize(cap);
    newton.resize(cap);
    for (int k = 0; k < n; ++k) {
      const gravity_detail::WalkNode& nd = walk[leaves[k]];
      for (int a = 0; a < 3; ++a) lo[a][k] = nd.bmin[a], hi[a][k] = nd.bmax[a];
      rsoft[k] = nd.rsoft;
      begin[k] = nd.begin;
      end[k] = nd.begin + nd.count;
    }
    for (std::size_t k = n; k < cap; ++k) {  // padding: defined values, never read back
      for (int a = 0; a < 3; ++a) lo[a][k] = hi[a][k] = 0.0;
      rsoft[k] = 0.0;
    }
  }
};

// Accumulates the queued pairs (S.f, S.ph evaluated) into the targets' softened sums, in
// queue order, and empties the queue.  Coincident pairs (r2 = 0) take softened_pair's
// branch for them (no force, the softened potential at q = 0).
// Called from every SIMD copy, never inlined into them, so this scalar arithmetic is the
// same code whichever copy runs.
__attribute__((noinline)) void soft_pairs_accumulate(const SoftContext& c, Targets& T) {
  SoftPairs& S = T.sp;
  for (int k = 0; k < S.n; ++k) {
    const int t = S.t[k], j = S.j[k];
    double f = S.f[k], ph = S.ph[k];
    if (S.r2[k] == 0.0) softened_pair(*c.kernel, *c.sk, 0.0, S.hi[k], S.hinvi[k], S.hj[k], S.hinvj[k], f, ph);
    const double mf = c.mass[j] * f;
    T.sax[t] += mf * S.dx[k];
    T.say[t] += mf * S.dy[k];
    T.saz[t] += mf * S.dz[k];
    T.spot[t] += c.mass[j] * ph;
  }
  S.n = 0;
}

}  // namespace

// ---- SIMD application loops, one copy per instruction set.  Identical results need
// identical operations in every copy: no fused multiply-add contraction by the compiler
// (GCC contracts by default even in ISO C++ mode once FMA is available, as it is with
// AVX-512); where a loop fuses (the octupole nodes), it says so with vfma, one correctly
// rounded operation in every copy.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
#endif
namespace gravity_simd_base {
#define EMDEN_SIMD_MAX 2
#include "gravity/gravity_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace gravity_simd_base
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#endif

#if EMDEN_MULTI_ISA
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#pragma GCC optimize("fp-contract=off")
namespace gravity_simd_avx2 {
#define EMDEN_SIMD_MAX 4
#include "gravity/gravity_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace gravity_simd_avx2
#pragma GCC pop_options
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#pragma GCC optimize("fp-contract=off")
namespace gravity_simd_avx512 {
#define EMDEN_SIMD_MAX 8
#include "gravity/gravity_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace gravity_simd_avx512
#pragma GCC pop_options
#endif

namespace {

struct SimdOps {
  void (*newton)(const double*, const double*, const int*, int, Targets&, int, int);
  void (*soft)(const SoftContext&, const int*, int, Targets&, int, int);
  void (*multipoles)(const double*, int, const int*, int, Targets&);
  void (*octupoles)(const double*, int, const int*, int, Targets&);
  void (*walk)(const gravity_detail::WalkNode*, int, const WalkBatch&, double, gravity_detail::Lists*);
  void (*classify)(SoftLeaves&, const Vec3&, const Vec3&, double);
};

SimdOps simd_ops() {
#if EMDEN_MULTI_ISA
  const int level = simd::level();
  if (level >= 2) return {gravity_simd_avx512::newton, gravity_simd_avx512::soft, gravity_simd_avx512::multipoles,
          gravity_simd_avx512::octupoles, gravity_simd_avx512::walk_batch, gravity_simd_avx512::classify_leaves};
  if (level == 1) return {gravity_simd_avx2::newton, gravity_simd_avx2::soft, gravity_simd_avx2::multipoles,
          gravity_simd_avx2::octupoles, gravity_simd_avx2::walk_batch, gravity_simd_avx2::classify_leaves};
#endif
  return {gravity_simd_base::newton, gravity_simd_base::soft, gravity_simd_base::multipoles,
          gravity_simd_base::octupoles, gravity_simd_base::walk_batch, gravity_simd_base::classify_leaves};
}

}  // namespace

GravitySettings GravitySettings::from_params(const Params& params) {
  GravitySettings s;
  s.direct = params.get_string("gravity.solver") == "direct";
  s.theta = params.get_double("gravity.theta");
  s.relative = params.get_string("gravity.criterion") == "relative";
  s.error_tolerance = params.get_double("gravity.error_tolerance");
  s.softening = params.get_double("gravity.softening");
  s.G = params.get_double("gravity.G");
  s.order = static_cast<int>(params.get_int("gravity.multipole_order"));

  if (!s.direct && s.relative && !(s.error_tolerance > 0))
    params.fail("gravity.error_tolerance", "must be > 0 with gravity.criterion = \"relative\"");
  if (!s.direct && !(s.theta > 0))  // (the relative criterion uses theta on its first call)
    params.fail("gravity.theta", "= 0 opens every node; use gravity.solver = \"direct\" for exact summation");
  return s;
}

Gravity::Gravity(const Kernel& kernel, const GravitySettings& s)
    : kernel_(kernel), s_(s), support_(kernel.support()), mom_stride_(s.order >= 3 ? kStrideOct : kStrideQuad) {
  if (!(s_.softening >= 0)) throw std::invalid_argument("Gravity: softening must be >= 0");
  if (s_.order != 2 && s_.order != 3) throw std::invalid_argument("Gravity: multipole order must be 2 or 3");
  soft_kernel_ = gravity_detail::soft_kernel_of(kernel);
}

gravity_detail::SoftKernel gravity_detail::soft_kernel_of(const Kernel& kernel) {
  SoftKernel sk;
  const std::vector<Kernel::GravitySegment> segs = kernel.gravity_segments();
  if (segs.empty() || segs.size() > SoftKernel::kMaxSeg) throw std::logic_error("Gravity: unexpected kernel segments");
  sk.nseg = static_cast<int>(segs.size());
  sk.support = kernel.support();
  for (int k = 0; k < sk.nseg; ++k) {
    sk.hi[k] = segs[k].hi;
    sk.mass_const[k] = segs[k].mass_const;
    sk.fdeg[k] = segs[k].force_poly.degree;
    sk.pdeg[k] = segs[k].pot_poly.degree;
    for (int d = 0; d <= Poly::kMaxDegree; ++d) {
      sk.fc[k][d] = segs[k].force_poly.c[d];
      sk.pc[k][d] = segs[k].pot_poly.c[d];
    }
  }
  return sk;
}

// Index of the symmetric 3-tensor component (a <= b <= c) in the 10-entry layout
// xxx, xxy, xxz, xyy, xyz, xzz, yyy, yyz, yzz, zzz; and of the 2-tensor (a <= b) in
// xx, xy, xz, yy, yz, zz.
namespace {
constexpr int kOct[10][3] = {{0, 0, 0}, {0, 0, 1}, {0, 0, 2}, {0, 1, 1}, {0, 1, 2},
                             {0, 2, 2}, {1, 1, 1}, {1, 1, 2}, {1, 2, 2}, {2, 2, 2}};
inline int sym2(int a, int b) {
  static constexpr int k[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};
  return k[a][b];
}
// T_a delta_bc + T_b delta_ac + T_c delta_ab: five times what separates a raw symmetric
// 3-tensor with trace vector T from its traceless part.
inline double trace_part(const double t[3], int a, int b, int c) {
  return (b == c ? t[a] : 0.0) + (a == c ? t[b] : 0.0) + (a == b ? t[c] : 0.0);
}
}  // namespace

void Gravity::compute_moments(const Particles& p, const Octree& tree, const double* eps, int l0, int l1,
                              const LeafExchange* exchange) {
  const std::vector<TreeNode>& nodes = tree.nodes();
  const std::vector<int>& leaves = tree.leaves();
  const int S = mom_stride_;
  const bool octupole = s_.order >= 3;
  moments_.resize(nodes.size() * S);
  walk_.resize(nodes.size());
  // Order 3: what the parent needs besides a node's moments to shift them: the trace vector
  // T_a = O_abb of the raw octupole and s2 = sum m d^2, per node.
  shift_.resize(octupole ? nodes.size() : 0);
  // One node's moments from its particles (a leaf) or its children (done before it).
  auto one_node = [&](std::size_t ii) {
    const TreeNode& n = nodes[ii];
    double* M = moments_.data() + ii * S;
    double m = 0, cx = 0, cy = 0, cz = 0, rs = 0;
    double q[6] = {0, 0, 0, 0, 0, 0};
    if (n.leaf) {
      for (int j = n.begin; j < n.begin + n.count; ++j) {
        const double mj = p.mass[j];
        m += mj;
        cx += mj * p.pos[j].x;
        cy += mj * p.pos[j].y;
        cz += mj * p.pos[j].z;
        rs = std::max(rs, support_ * eps[j]);
      }
    } else {
      for (int c = static_cast<int>(ii) + 1; c < n.next; c = nodes[c].next) {
        const double* C = moments_.data() + static_cast<std::size_t>(c) * S;
        m += C[kMass];
        cx += C[kMass] * C[0];
        cy += C[kMass] * C[1];
        cz += C[kMass] * C[2];
        rs = std::max(rs, walk_[c].rsoft);
      }
    }
    if (m > 0) {
      cx /= m;
      cy /= m;
      cz /= m;
    } else {  // massless node: any point will do, it is skipped by the walk
      cx = 0.5 * (n.bmin.x + n.bmax.x);
      cy = 0.5 * (n.bmin.y + n.bmax.y);
      cz = 0.5 * (n.bmin.z + n.bmax.z);
    }
    // Traceless quadrupole Q_ab = sum m (3 d_a d_b - d^2 delta_ab) about the COM: from the
    // particles in a leaf, by the parallel-axis theorem from the children otherwise.
    auto add = [&q](double w, double dx, double dy, double dz) {
      const double d2 = dx * dx + dy * dy + dz * dz;
      q[0] += w * (3 * dx * dx - d2);
      q[1] += w * (3 * dx * dy);
      q[2] += w * (3 * dx * dz);
      q[3] += w * (3 * dy * dy - d2);
      q[4] += w * (3 * dy * dz);
      q[5] += w * (3 * dz * dz - d2);
    };
    if (n.leaf) {
      for (int j = n.begin; j < n.begin + n.count; ++j)
        add(p.mass[j], p.pos[j].x - cx, p.pos[j].y - cy, p.pos[j].z - cz);
    } else {
      for (int c = static_cast<int>(ii) + 1; c < n.next; c = nodes[c].next) {
        const double* C = moments_.data() + static_cast<std::size_t>(c) * S;
        for (int k = 0; k < 6; ++k) q[k] += C[kQuad + k];
        add(C[kMass], C[0] - cx, C[1] - cy, C[2] - cz);
      }
    }
    M[0] = cx;
    M[1] = cy;
    M[2] = cz;
    M[kMass] = m;
    for (int k = 0; k < 6; ++k) M[kQuad + k] = q[k];
    walk_[ii].rsoft = rs;
    if (octupole) {
      // Raw third moments O_abc = sum m d_a d_b d_c about the COM and s2 = sum m d^2: from
      // the particles in a leaf; otherwise shifted from each child's (raw second moments
      // S_ab = (Q_ab + s2 delta_ab) / 3, raw O from its traceless part and trace vector):
      //   O_abc = sum_c [O'_abc + S'_ab D_c + S'_ac D_b + S'_bc D_a + m' D_a D_b D_c],
      //   s2 = sum_c [s2' + m' D^2],  D = child COM - COM (the children's first moments
      //   about their own COMs vanish).
      double o[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, s2 = 0;
      if (n.leaf) {
        for (int j = n.begin; j < n.begin + n.count; ++j) {
          const double d[3] = {p.pos[j].x - cx, p.pos[j].y - cy, p.pos[j].z - cz};
          const double mj = p.mass[j];
          for (int k = 0; k < 10; ++k) o[k] += mj * d[kOct[k][0]] * d[kOct[k][1]] * d[kOct[k][2]];
          s2 += mj * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        }
      } else {
        for (int c = static_cast<int>(ii) + 1; c < n.next; c = nodes[c].next) {
          const double* C = moments_.data() + static_cast<std::size_t>(c) * S;
          const Shift& sh = shift_[c];
          const double mc = C[kMass], s2c = sh.s2;
          const double D[3] = {C[0] - cx, C[1] - cy, C[2] - cz};
          double sc[6];
          for (int k = 0; k < 6; ++k) sc[k] = C[kQuad + k] / 3.0;
          sc[0] += s2c / 3.0;
          sc[3] += s2c / 3.0;
          sc[5] += s2c / 3.0;
          const double* tc = sh.t;
          for (int k = 0; k < 10; ++k) {
            const int a = kOct[k][0], b = kOct[k][1], e = kOct[k][2];
            const double raw = C[kOct3 + k] + 0.2 * trace_part(tc, a, b, e);
            o[k] += raw + sc[sym2(a, b)] * D[e] + sc[sym2(a, e)] * D[b] + sc[sym2(b, e)] * D[a] + mc * D[a] * D[b] * D[e];
          }
          s2 += s2c + mc * (D[0] * D[0] + D[1] * D[1] + D[2] * D[2]);
        }
      }
      // Trace vector T_a = O_abb and the traceless octupole O_abc - (T_a d_bc + T_b d_ac + T_c d_ab) / 5,
      // which is all the field needs (the third derivatives of 1/r are traceless).
      const double t[3] = {o[0] + o[3] + o[5], o[1] + o[6] + o[8], o[2] + o[7] + o[9]};
      for (int k = 0; k < 10; ++k) {
        const int a = kOct[k][0], b = kOct[k][1], e = kOct[k][2];
        M[kOct3 + k] = o[k] - 0.2 * trace_part(t, a, b, e);
      }
      shift_[ii] = Shift{{t[0], t[1], t[2]}, s2};
    }
  };
  // What the walk reads of a node, from its moments.
  auto walk_node = [&](std::size_t ii) {
    const TreeNode& n = nodes[ii];
    const double* M = moments_.data() + ii * S;
    const double m = M[kMass];
    double l2 = 0;
    if (node_size_ == NodeSize::CellSide) {
      l2 = 4 * n.half * n.half;
    } else {
      for (int k = 0; k < 3; ++k) {
        const double e = std::max(std::abs(M[k] - n.bmin[k]), std::abs(n.bmax[k] - M[k]));
        l2 += e * e;
      }
      l2 *= 4;
    }
    gravity_detail::WalkNode& w = walk_[ii];
    for (int k = 0; k < 3; ++k) {
      w.bmin[k] = n.bmin[k];
      w.bmax[k] = n.bmax[k];
      w.com[k] = M[k];
    }
    w.l2 = l2;
    w.gml2 = s_.G * m * l2;
    w.next = n.next;
    w.begin = n.begin;
    w.count = n.count;
    w.flags = (n.leaf ? gravity_detail::WalkNode::kLeaf : 0) | (m > 0 ? 0 : gravity_detail::WalkNode::kMassless);
  };
  const int nn = static_cast<int>(nodes.size());
  // ---- the leaves [l0, l1) from their particles (each independent)
#pragma omp parallel for schedule(static) if (l1 - l0 >= 4096)
  for (int li = l0; li < l1; ++li) one_node(static_cast<std::size_t>(leaves[li]));
  // ---- the other leaves from the ranks that hold them
  if (exchange) {
    const int per = S + 1 + (octupole ? 4 : 0);
    std::vector<double> buf(leaves.size() * per);
    for (int li = l0; li < l1; ++li) {
      const std::size_t ii = static_cast<std::size_t>(leaves[li]);
      double* d = buf.data() + static_cast<std::size_t>(li) * per;
      std::copy(moments_.data() + ii * S, moments_.data() + (ii + 1) * S, d);
      d[S] = walk_[ii].rsoft;
      if (octupole) d[S + 1] = shift_[ii].t[0], d[S + 2] = shift_[ii].t[1], d[S + 3] = shift_[ii].t[2], d[S + 4] = shift_[ii].s2;
    }
    (*exchange)(buf, per);
    for (std::size_t li = 0; li < leaves.size(); ++li) {
      const std::size_t ii = static_cast<std::size_t>(leaves[li]);
      const double* d = buf.data() + li * per;
      std::copy(d, d + S, moments_.data() + ii * S);
      walk_[ii].rsoft = d[S];
      if (octupole) shift_[ii] = Shift{{d[S + 1], d[S + 2], d[S + 3]}, d[S + 4]};
    }
  }
  // ---- internal nodes from their children: subtrees of at most `cut` particles are
  // independent (in parallel), then the nodes above them; every node does the same
  // arithmetic in either sweep, so the moments do not depend on the threads.
  const int cut = std::max(4096, nodes.empty() ? 0 : nodes[0].count / 64);
  std::vector<int> roots;  // subtree roots, in pre-order (ascending index)
  for (int i = 0; i < nn;) {
    if (nodes[i].count <= cut) {
      roots.push_back(i);
      i = nodes[i].next;
    } else {
      ++i;
    }
  }
  const int nroots = static_cast<int>(roots.size());
#pragma omp parallel for schedule(dynamic) if (nroots > 1)
  for (int k = 0; k < nroots; ++k)
    for (int ii = nodes[roots[k]].next; ii-- > roots[k];)
      if (!nodes[ii].leaf) one_node(static_cast<std::size_t>(ii));
  for (int ii = nn; ii-- > 0;)
    if (nodes[ii].count > cut && !nodes[ii].leaf) one_node(static_cast<std::size_t>(ii));
#pragma omp parallel for schedule(static) if (nn >= 16384)
  for (int ii = 0; ii < nn; ++ii) walk_node(static_cast<std::size_t>(ii));
}

void Gravity::refresh_view(const Octree& tree) {
  const std::vector<TreeNode>& nodes = tree.nodes();
  for (std::size_t k = 0; k < nodes.size() && k < walk_.size(); ++k) walk_[k].begin = nodes[k].begin;
}

// Target groups: a node with at most kGroup particles is a group; the children of a bigger
// node that are small enough are merged, consecutive siblings at a time, into groups of at
// most kGroup particles (their ranges are contiguous, and they lie inside the parent's
// cell).  Octree leaves alone hold ~3 particles on average and octree levels differ by a
// factor 8 in count, so merging keeps groups near kGroup whatever N is.
namespace {
// (walk may be null: then rsoft is left 0, for group_starts)
void group_children(const std::vector<TreeNode>& nodes, const std::vector<gravity_detail::WalkNode>* walk, int i,
                    std::vector<gravity_detail::Group>& groups) {
  bool open = false;  // the last group may still take the next sibling
  const TreeNode& nd = nodes[i];
  for (int c = i + 1; c < nd.next; c = nodes[c].next) {
    const TreeNode& ch = nodes[c];
    if (ch.count > kGroup && !ch.leaf) {
      group_children(nodes, walk, c, groups);
      open = false;
      continue;
    }
    if (open && (groups.back().end - groups.back().begin) + ch.count <= kGroup) {
      gravity_detail::Group& g = groups.back();
      g.end += ch.count;
      for (int k = 0; k < 3; ++k) {
        g.bmin[k] = std::min(g.bmin[k], ch.bmin[k]);
        g.bmax[k] = std::max(g.bmax[k], ch.bmax[k]);
      }
      if (walk) g.rsoft = std::max(g.rsoft, (*walk)[c].rsoft);
    } else {
      groups.push_back({ch.begin, ch.begin + ch.count, ch.bmin, ch.bmax, walk ? (*walk)[c].rsoft : 0.0});
      open = true;
    }
  }
}
}  // namespace

namespace {
// Every target group of the tree, in order (rsoft from walk, or 0 without it).
void all_groups(const std::vector<TreeNode>& nodes, const std::vector<gravity_detail::WalkNode>* walk,
                std::vector<gravity_detail::Group>& groups) {
  groups.clear();
  if (nodes.empty()) return;
  if (nodes[0].leaf || nodes[0].count <= kGroup)
    groups.push_back({nodes[0].begin, nodes[0].begin + nodes[0].count, nodes[0].bmin, nodes[0].bmax,
                      walk ? (*walk)[0].rsoft : 0.0});
  else
    group_children(nodes, walk, 0, groups);
}
}  // namespace

void Gravity::make_groups(const Octree& tree) { all_groups(tree.nodes(), &walk_, groups_); }

std::vector<int> Gravity::group_starts(const Octree& tree) {
  std::vector<gravity_detail::Group> groups;
  all_groups(tree.nodes(), nullptr, groups);
  std::vector<int> starts;
  starts.reserve(groups.size());
  for (const auto& g : groups) starts.push_back(g.begin);
  return starts;
}

GravityStats Gravity::compute(Particles& p, const Octree& tree, const unsigned char* active, WorkRange range) {
  GravityStats st;
  const std::size_t n = p.size();
  if (s_.direct) {
    compute_direct(p, active, range);
    st.particle_interactions = static_cast<double>(n) * (n > 0 ? n - 1 : 0);
    st.interactions_per_particle = n > 0 ? st.particle_interactions / n : 0;
    return st;
  }
  if (tree.box().periodic) throw InputError("gravity with periodic boundaries is not supported yet");
  p.acc_grav.resize(n);
  p.potential.resize(n);
  if (n == 0) return st;
  const std::vector<TreeNode>& nodes = tree.nodes();
  if (nodes.empty() || nodes[0].count != static_cast<int>(n))
    throw std::logic_error("Gravity::compute: the tree was not built on these particles");
  compute_moments(p, tree, set_softening(p), 0, static_cast<int>(tree.leaves().size()), nullptr);
  return walk_and_apply(p, tree, active, range, nullptr);
}

const double* Gravity::set_softening(const Particles& p) {
  // Softening lengths: the smoothing lengths themselves (adaptive), or a copy of the fixed
  // one; and their inverses.  (Memory: 8 bytes per particle each, so no more arrays here.)
  const std::size_t n = p.size();
  if (s_.softening > 0) eps_.assign(n, s_.softening);
  else eps_.clear();
  const double* eps = s_.softening > 0 ? eps_.data() : p.h.data();
  epsinv_.resize(n);
  for (std::size_t i = 0; i < n; ++i) epsinv_[i] = 1.0 / eps[i];
  return eps;
}

void Gravity::prepare_distributed(const Particles& p, const Octree& tree, int l0, int l1, const LeafExchange& exchange) {
  if (tree.box().periodic) throw InputError("gravity with periodic boundaries is not supported yet");
  compute_moments(p, tree, set_softening(p), l0, l1, &exchange);
}

std::vector<int> Gravity::absent_nodes(Particles& p, const Octree& tree, const unsigned char* active, WorkRange range) {
  std::vector<int> absent;
  walk_and_apply(p, tree, active, range, &absent);
  return absent;
}

GravityStats Gravity::evaluate_distributed(Particles& p, const Octree& tree, const unsigned char* active,
                                           WorkRange range) {
  set_softening(p);
  refresh_view(tree);
  return walk_and_apply(p, tree, active, range, nullptr);
}

GravityStats Gravity::walk_and_apply(Particles& p, const Octree& tree, const unsigned char* active, WorkRange range,
                                     std::vector<int>* absent_out) {
  GravityStats st;
  const std::size_t n = p.size();
  p.acc_grav.resize(n);
  p.potential.resize(n);
  const std::vector<TreeNode>& nodes = tree.nodes();
  const double* eps = s_.softening > 0 ? eps_.data() : p.h.data();
  const int nnodes = static_cast<int>(nodes.size());
  // Target groups (contiguous particle ranges sharing one walk), in tree order.
  make_groups(tree);
  const int ngroups = static_cast<int>(groups_.size());
  const gravity_detail::Group* groups = groups_.data();
  const int nthreads = omp_get_max_threads();
  if (static_cast<int>(lists_.size()) < WalkBatch::kLanes * nthreads) lists_.resize(WalkBatch::kLanes * nthreads);
  const double theta2 = s_.theta * s_.theta;
  const double G = s_.G;
  const double tol = s_.error_tolerance;
  const bool relative = s_.relative;
  const bool octupole = s_.order >= 3;
  const gravity_detail::WalkNode* walk = walk_.data();
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");
  const double* mom_d = moments_.data();
  const double* pos = reinterpret_cast<const double*>(p.pos.data());
  const double* mass = p.mass.data();
  const SimdOps ops = simd_ops();
  const SoftContext sc{pos, mass, eps, epsinv_.data(), support_, &kernel_,
                       &soft_kernel_};
  long long n_node = 0, n_part = 0;
  bool incomplete = false;

  // The groups with work here (in this rank's range; with block steps, with an active
  // particle), walked kLanes at a time (walk_batch): consecutive groups, so neighbours.
  work_groups_.clear();
  for (int g = 0; g < ngroups; ++g) {
    const gravity_detail::Group& grp = groups[g];
    if (!range.has(static_cast<std::size_t>(grp.begin))) continue;  // another rank's group
    bool any = !active;
    for (int i = grp.begin; i < grp.end && !any; ++i) any = active[i];
    if (any) work_groups_.push_back(g);
  }
  constexpr int kLanes = WalkBatch::kLanes;
  const int lanes = walk_lanes_;  // groups per batch (kLanes but in tests)
  const int nwork = static_cast<int>(work_groups_.size());
  const int nbatches = (nwork + lanes - 1) / lanes;
  const int* work = work_groups_.data();

  // Small problems run on one thread: a parallel region costs more than it saves there.
#pragma omp parallel reduction(+ : n_node, n_part) if (n >= 4096)
  {
    gravity_detail::Lists* lists = &lists_[kLanes * omp_get_thread_num()];
    Targets T;
    T.sp.n = 0;
    SoftLeaves SL;
    WalkBatch B;
    std::vector<int> lane_targets[kLanes];  // each group's particles that get forces
    for (auto& v : lane_targets) v.reserve(kGroup);
#pragma omp for schedule(dynamic)
    for (int bi = 0; bi < nbatches; ++bi) {
      const int g0 = bi * lanes, g1 = std::min(nwork, g0 + lanes);
      // (the groups between two of the batch hold no particle computed here)
      const GroupClock clock(range, active, groups[work[g0]].begin, groups[work[g1 - 1]].end);
      B.live = 0;
      for (int l = 0; l < kLanes; ++l) {
        const gravity_detail::Group& grp = groups[work[std::min(g0 + l, g1 - 1)]];  // spare lanes: copies
        std::vector<int>& targets = lane_targets[l];
        Vec3 gmin = grp.bmin, gmax = grp.bmax;
        double grs = grp.rsoft;
        targets.clear();
        if (!active) {
          for (int i = grp.begin; i < grp.end; ++i) targets.push_back(i);
        } else {
          // Block steps: walk for the active particles only, with their (tighter) bounds.
          const double inf = std::numeric_limits<double>::infinity();
          gmin = Vec3(inf, inf, inf);
          gmax = Vec3(-inf, -inf, -inf);
          grs = 0.0;
          for (int i = grp.begin; i < grp.end; ++i) {
            if (!active[i]) continue;
            targets.push_back(i);
            for (int k = 0; k < 3; ++k) {
              gmin[k] = std::min(gmin[k], p.pos[i][k]);
              gmax[k] = std::max(gmax[k], p.pos[i][k]);
            }
            grs = std::max(grs, support_ * eps[i]);
          }
        }
        double amin = std::numeric_limits<double>::infinity();
        if (relative)
          for (int i : targets) amin = std::min(amin, norm(p.acc_grav[i]));
        const bool use_rel = relative && amin > 0 && std::isfinite(amin);
        for (int k = 0; k < 3; ++k) B.gmin[k][l] = gmin[k], B.gmax[k][l] = gmax[k];
        B.grs[l] = grs;
        B.rel_bound[l] = tol * amin;
        B.use_rel[l] = use_rel ? 1.0 : 0.0;
        if (g0 + l < g1) B.live |= 1u << l;
        lists[l].clear();
      }
      // ---- walk: build the groups' interaction lists (gravity.cpp's header: the criteria)
      if (lanes == 1) walk_one_group(walk, nnodes, B, 0, theta2, lists[0]);  // (tests: the reference)
      else ops.walk(walk, nnodes, B, theta2, lists);
      // (a distributed tree: the nodes whose particles this rank does not hold, which
      // Domain fetches before the walks are done again with the interactions)
      bool any_absent = false;
      for (int l = 0; l < g1 - g0; ++l) any_absent = any_absent || !lists[l].absent.empty();
      if (absent_out || any_absent) {
        if (any_absent) {
#pragma omp critical(emden_gravity_absent)
          for (int l = 0; l < g1 - g0; ++l) {
            if (absent_out) absent_out->insert(absent_out->end(), lists[l].absent.begin(), lists[l].absent.end());
            else incomplete = true;
          }
        }
        continue;
      }

      for (int l = 0; l < g1 - g0; ++l) {
        gravity_detail::Lists& L = lists[l];
        const std::vector<int>& targets = lane_targets[l];
        const int nt = static_cast<int>(targets.size());
        // ---- apply the lists to the group's particles, kChunk at a time
        long long n_newton = 0, n_soft = 0;
        for (std::size_t r = 0; r < L.newton.size(); r += 2) n_newton += L.newton[r + 1] - L.newton[r];
        for (int leaf : L.soft_leaves) n_soft += walk[leaf].count;
        const int nr_newton = static_cast<int>(L.newton.size() / 2);
        const int n_mp = static_cast<int>(L.nodes.size());
        SL.fill(walk, L.soft_leaves);
        for (int b = 0; b < nt; b += kChunk) {
          T.n = std::min(kChunk, nt - b);
          for (int t = 0; t < T.n + 8; ++t) {
            const int j = targets[b + std::min(t, T.n - 1)];  // padding: copies of the last target
            T.x[t] = p.pos[j].x;
            T.y[t] = p.pos[j].y;
            T.z[t] = p.pos[j].z;
            T.h[t] = eps[j];
            T.hinv[t] = epsinv_[j];
            T.idx[t] = j;
            T.ax[t] = T.ay[t] = T.az[t] = T.pot[t] = 0.0;
            T.sax[t] = T.say[t] = T.saz[t] = T.spot[t] = 0.0;
          }
          // Fixed order for every particle: Newtonian particles, then per subblock of 8
          // targets (fixed, whatever the vector width) the possibly-softened leaves that are
          // Newtonian for the whole subblock, the far pairs of the others, the softened
          // pairs; nodes.
          ops.newton(pos, mass, L.newton.data(), nr_newton, T, 0, T.n);
          for (int s0 = 0; s0 < T.n; s0 += 8) {
            const int s1 = std::min(s0 + 8, T.n);
            Vec3 smin(T.x[s0], T.y[s0], T.z[s0]), smax = smin;
            double hmax = T.h[s0];
            for (int t = s0 + 1; t < s1; ++t) {
              smin = Vec3(std::min(smin.x, T.x[t]), std::min(smin.y, T.y[t]), std::min(smin.z, T.z[t]));
              smax = Vec3(std::max(smax.x, T.x[t]), std::max(smax.y, T.y[t]), std::max(smax.z, T.z[t]));
              hmax = std::max(hmax, T.h[t]);
            }
            const double srs = support_ * hmax;
            L.sub_newton.clear();
            L.sub_soft.clear();
            ops.classify(SL, smin, smax, srs);  // SL.newton[k]: leaf k Newtonian for the subblock
            for (int k = 0; k < SL.n; ++k) push_range(SL.newton[k] ? L.sub_newton : L.sub_soft, SL.begin[k], SL.end[k]);
            ops.newton(pos, mass, L.sub_newton.data(), static_cast<int>(L.sub_newton.size() / 2), T, s0, s1);
            ops.soft(sc, L.sub_soft.data(), static_cast<int>(L.sub_soft.size() / 2), T, s0, s1);
          }
          for (int t = 0; t < T.n; ++t) {
            T.ax[t] += T.sax[t];
            T.ay[t] += T.say[t];
            T.az[t] += T.saz[t];
            T.pot[t] += T.spot[t];
          }
          (octupole ? ops.octupoles : ops.multipoles)(mom_d, mom_stride_, L.nodes.data(), n_mp, T);
          for (int t = 0; t < T.n; ++t) {
            p.acc_grav[T.idx[t]] = Vec3(G * T.ax[t], G * T.ay[t], G * T.az[t]);
            p.potential[T.idx[t]] = -G * T.pot[t];
          }
          n_part += T.n * (n_newton + n_soft - 1);  // the target itself is in the softened list
          n_node += T.n * static_cast<long long>(n_mp);
        }
      }
    }
  }
  if (incomplete) throw std::logic_error("Gravity: a walk needs particles this rank does not hold (halo incomplete)");
  if (absent_out) {
    std::sort(absent_out->begin(), absent_out->end());
    absent_out->erase(std::unique(absent_out->begin(), absent_out->end()), absent_out->end());
  }
  st.node_interactions = static_cast<double>(n_node);
  st.particle_interactions = static_cast<double>(n_part);
  st.interactions_per_particle = (st.node_interactions + st.particle_interactions) / static_cast<double>(n);
  return st;
}

void Gravity::compute_direct(Particles& p, const unsigned char* active, WorkRange range,
                             const std::vector<int>* sources) const {
  const long n = static_cast<long>(p.size());
  const long ns = sources ? static_cast<long>(sources->size()) : n;
  const int* src = sources ? sources->data() : nullptr;
  p.acc_grav.resize(n);
  p.potential.resize(n);
  const Kernel& K = kernel_;
  const double G = s_.G;
  std::vector<double> hinv(n);  // 1 / eps, as set_softening's
  for (long i = 0; i < n; ++i) hinv[i] = 1.0 / eps_of(p, i);
#pragma omp parallel for schedule(dynamic, 16) if (n >= 512)
  for (long i = 0; i < n; ++i) {
    if ((active && !active[i]) || !range.has(static_cast<std::size_t>(i))) continue;
    const Vec3 xi = p.pos[i];
    const double hi = eps_of(p, i);
    double ax = 0, ay = 0, az = 0, pot = 0;
    for (long js = 0; js < ns; ++js) {
      const long j = src ? src[js] : js;
      if (j == i) continue;  // no self force, no self potential
      const double dx = p.pos[j].x - xi.x, dy = p.pos[j].y - xi.y, dz = p.pos[j].z - xi.z;
      const double r2 = dx * dx + dy * dy + dz * dz;
      double f, ph;
      softened_pair(K, soft_kernel_, r2, hi, hinv[i], eps_of(p, j), hinv[j], f, ph);
      const double mf = p.mass[j] * f;
      ax += mf * dx;
      ay += mf * dy;
      az += mf * dz;
      pot += p.mass[j] * ph;
    }
    p.acc_grav[i] = Vec3(G * ax, G * ay, G * az);
    p.potential[i] = -G * pot;
  }
}

double Gravity::potential_energy(const Particles& p) {
  double e = 0;
  for (std::size_t i = 0; i < p.size(); ++i) e += p.mass[i] * p.potential[i];
  return 0.5 * e;
}

}  // namespace emden
