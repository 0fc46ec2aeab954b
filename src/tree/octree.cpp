#include "tree/octree.hpp"

#include "util/simd_level.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace emden {

namespace {

constexpr int kBits = 21;  // bits per axis of the Morton key (63-bit keys)

// Spread the low 21 bits of v so that bit k moves to bit 3k.
std::uint64_t spread_bits(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// Stable LSD radix sort of the indices 0..n-1 by key (11-bit digits, passes where every
// key has the same digit skipped): O(N), and the same order as a stable comparison sort.
void radix_order(const std::vector<std::uint64_t>& key, std::vector<std::size_t>& order) {
  const std::size_t n = key.size();
  constexpr int kDigit = 11, kBuckets = 1 << kDigit;
  std::vector<std::uint64_t> k(key), k_tmp(n);
  std::vector<std::size_t> idx(n), idx_tmp(n);
  for (std::size_t i = 0; i < n; ++i) idx[i] = i;
  std::vector<std::size_t> count(kBuckets);
  for (int shift = 0; shift < 3 * kBits; shift += kDigit) {
    std::fill(count.begin(), count.end(), 0);
    for (std::size_t i = 0; i < n; ++i) ++count[(k[i] >> shift) & (kBuckets - 1)];
    if (count[(k[0] >> shift) & (kBuckets - 1)] == n) continue;  // one digit for all: no-op
    std::size_t sum = 0;
    for (std::size_t& c : count) {
      const std::size_t c0 = c;
      c = sum;
      sum += c0;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t dst = count[(k[i] >> shift) & (kBuckets - 1)]++;
      k_tmp[dst] = k[i];
      idx_tmp[dst] = idx[i];
    }
    k.swap(k_tmp);
    idx.swap(idx_tmp);
  }
  order.swap(idx);
}

int octant_at(std::uint64_t key, int level) { return static_cast<int>((key >> (3 * (kBits - 1 - level))) & 7); }
// The end of octant `oct` among keys [start, end): keys of one node share every bit above
// `level`, so their octants at `level` are sorted.
int octant_end(const std::vector<std::uint64_t>& keys, int start, int end, int level, int oct) {
  return static_cast<int>(std::partition_point(keys.begin() + start, keys.begin() + end,
                                               [&](std::uint64_t k) { return octant_at(k, level) <= oct; }) -
                          keys.begin());
}

}  // namespace

void Octree::root_cell(const Box& box, const Vec3& lo_in, const Vec3& hi_in, Vec3& center, double& half) {
  const Vec3 lo = box.periodic ? box.lo : lo_in, hi = box.periodic ? box.hi : hi_in;
  double side = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  if (!(side > 0)) side = 1.0;
  side *= 1.0 + 1e-12;
  center = (lo + hi) * 0.5;
  half = 0.5 * side;
}

std::uint64_t Octree::morton_key(const Vec3& x, const Vec3& center, double half) {
  const double side = 2.0 * half;
  const Vec3 corner = center - Vec3(half, half, half);
  const double cells = static_cast<double>(1u << kBits);
  std::uint64_t ijk[3];
  for (int k = 0; k < 3; ++k) {
    double f = (x[k] - corner[k]) / side * cells;
    f = std::min(std::max(f, 0.0), cells - 1.0);
    ijk[k] = static_cast<std::uint64_t>(f);
  }
  return spread_bits(ijk[0]) << 2 | spread_bits(ijk[1]) << 1 | spread_bits(ijk[2]);
}

void Octree::stable_key_order(const std::vector<std::uint64_t>& keys, std::vector<std::size_t>& order) {
  if (keys.empty()) {
    order.clear();
    return;
  }
  radix_order(keys, order);
}

void Octree::cut_from_keys(const std::vector<std::uint64_t>& keys, const Box& box, const Vec3& center, double half) {
  box_ = box;
  nodes_.clear();
  leaves_.clear();
  groups_.clear();
  global_begin_.clear();
  partial_ = false;
  if (keys.empty()) return;
  structure(keys, center, half);
}

void Octree::set_local_view(const std::vector<int>& begin) {
  if (global_begin_.empty()) {
    global_begin_.resize(nodes_.size());
    for (std::size_t k = 0; k < nodes_.size(); ++k) global_begin_[k] = nodes_[k].begin;
  }
  partial_ = false;
  for (std::size_t k = 0; k < nodes_.size(); ++k) {
    nodes_[k].begin = begin[k];
    partial_ = partial_ || begin[k] == kAbsent;
  }
}

void Octree::build(Particles& p, const Box& box, double kernel_support,
                   std::vector<std::size_t>* order_out) {
  box_ = box;
  const std::size_t n = p.size();
  nodes_.clear();
  leaves_.clear();
  groups_.clear();
  if (order_out) order_out->clear();
  if (n == 0) return;

  // Root cell: the periodic box (its largest side), or the particles' bounding cube.
  Vec3 lo, hi;
  if (box.periodic) {
    for (std::size_t i = 0; i < n; ++i) p.pos[i] = box.wrap(p.pos[i]);
  } else {
    lo = hi = p.pos[0];
    for (const Vec3& x : p.pos)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], x[k]);
        hi[k] = std::max(hi[k], x[k]);
      }
  }
  Vec3 center;
  double half;
  root_cell(box, lo, hi, center, half);

  std::vector<std::uint64_t> key(n);
#pragma omp parallel for schedule(static) if (n >= 16384)
  for (std::size_t i = 0; i < n; ++i) key[i] = morton_key(p.pos[i], center, half);
  // Stable order: equal keys keep their previous relative order (reproducible runs).
  std::vector<std::size_t> order;
  radix_order(key, order);
  bool sorted = true;
  for (std::size_t i = 0; i < n && sorted; ++i) sorted = order[i] == i;
  // The keys go into tree_key before the permutation, which then sorts them with the
  // other arrays (no second key array).
  p.tree_key.swap(key);
  std::vector<std::uint64_t>().swap(key);
  if (!sorted) {
    p.permute(order);
    if (order_out) order_out->swap(order);
  }
  std::vector<std::size_t>().swap(order);
  cut(p, center, half, kernel_support);
}

void Octree::rebuild_from_keys(Particles& p, const Box& box, double kernel_support, const Vec3& root_center,
                               double root_half) {
  box_ = box;
  nodes_.clear();
  leaves_.clear();
  groups_.clear();
  if (p.size() == 0) return;
  cut(p, root_center, root_half, kernel_support);
}

void Octree::cut(const Particles& p, const Vec3& center, double half, double kernel_support) {
  global_begin_.clear();
  partial_ = false;
  structure(p.tree_key, center, half);
  refit(p, kernel_support);
}

void Octree::structure(const std::vector<std::uint64_t>& key, const Vec3& center, double half) {
  root_center_ = center;
  root_half_ = half;
  const std::size_t n = key.size();
  // Exactly the nodes this tree needs: no spare capacity kept over the run (and no
  // reallocation, with old and new arrays side by side, while building).
  const std::size_t count = count_nodes(key, 0, static_cast<int>(n), 0);
  if (nodes_.capacity() != count) std::vector<TreeNode>().swap(nodes_);
  nodes_.reserve(count);
  build_node(key, 0, static_cast<int>(n), 0, center, half);
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    if (nodes_[i].leaf) leaves_.push_back(static_cast<int>(i));
  groups_.clear();
  for (int i = 0; i < static_cast<int>(nodes_.size());) {
    if (nodes_[i].count <= group_size_ || nodes_[i].leaf) {
      groups_.push_back(i);
      i = nodes_[i].next;
    } else {
      ++i;
    }
  }
}

// The number of nodes build_node creates for keys [begin, end) at this level (the same
// recursion without the nodes).
std::size_t Octree::count_nodes(const std::vector<std::uint64_t>& keys, int begin, int end, int level) const {
  std::size_t count = 1;
  if ((end - begin) <= leaf_size_ || level >= kBits) return count;
  int start = begin;
  for (int oct = 0; oct < 8 && start < end; ++oct) {
    const int stop = octant_end(keys, start, end, level, oct);
    if (stop > start) count += count_nodes(keys, start, stop, level + 1);
    start = stop;
  }
  return count;
}

int Octree::build_node(const std::vector<std::uint64_t>& keys, int begin, int end, int level,
                       const Vec3& center, double half) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(TreeNode{});
  {
    TreeNode& node = nodes_.back();
    node.center = center;
    node.half = half;
    node.begin = begin;
    node.count = end - begin;
    node.leaf = (end - begin) <= leaf_size_ || level >= kBits;
  }
  if (!nodes_[index].leaf) {
    int start = begin;
    for (int oct = 0; oct < 8 && start < end; ++oct) {
      const int stop = octant_end(keys, start, end, level, oct);
      if (stop > start) {
        const double q = 0.5 * half;
        const Vec3 c(center.x + ((oct & 4) ? q : -q), center.y + ((oct & 2) ? q : -q),
                     center.z + ((oct & 1) ? q : -q));
        build_node(keys, start, stop, level + 1, c, q);
      }
      start = stop;
    }
  }
  nodes_[index].next = static_cast<int>(nodes_.size());
  return index;
}

void Octree::refit(const Particles& p, double kernel_support) {
  refit_leaves(p, kernel_support, 0, static_cast<int>(leaves_.size()));
  refit_internal();
}

void Octree::refit_leaves(const Particles& p, double kernel_support, int l0, int l1) {
  // Leaves from their particles (in parallel: each is independent); minima and maxima are
  // exact, so the nodes do not depend on the threads.
#pragma omp parallel for schedule(static) if (l1 - l0 >= 4096)
  for (int li = l0; li < l1; ++li) {
    TreeNode& n = nodes_[leaves_[li]];
    const double inf = std::numeric_limits<double>::infinity();
    Vec3 lo(inf, inf, inf), hi(-inf, -inf, -inf);
    double hs = 0.0;
    for (int j = n.begin; j < n.begin + n.count; ++j) {
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], p.pos[j][k]);
        hi[k] = std::max(hi[k], p.pos[j][k]);
      }
      hs = std::max(hs, kernel_support * p.h[j]);
    }
    n.bmin = lo;
    n.bmax = hi;
    n.hsupport = hs;
  }
}

void Octree::refit_internal() {
  // The other nodes bottom-up from their children (after them in depth-first order).
  for (std::size_t ii = nodes_.size(); ii-- > 0;) {
    TreeNode& n = nodes_[ii];
    if (n.leaf) continue;
    const double inf = std::numeric_limits<double>::infinity();
    Vec3 lo(inf, inf, inf), hi(-inf, -inf, -inf);
    double hs = 0.0;
    for (int c = static_cast<int>(ii) + 1; c < n.next; c = nodes_[c].next) {
      const TreeNode& ch = nodes_[c];
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], ch.bmin[k]);
        hi[k] = std::max(hi[k], ch.bmax[k]);
      }
      hs = std::max(hs, ch.hsupport);
    }
    n.bmin = lo;
    n.bmax = hi;
    n.hsupport = hs;
  }
}

double Octree::dist2_to_node(const Vec3& x, const TreeNode& n) const {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double g = axis_gap(x[k], x[k], n.bmin[k], n.bmax[k], k);
    d2 += g * g;
  }
  return d2;
}

double Octree::dist2_box_box(const Vec3& amin, const Vec3& amax, const TreeNode& n) const {
  const double gx = axis_gap(amin.x, amax.x, n.bmin.x, n.bmax.x, 0);
  const double gy = axis_gap(amin.y, amax.y, n.bmin.y, n.bmax.y, 1);
  const double gz = axis_gap(amin.z, amax.z, n.bmin.z, n.bmax.z, 2);
  return gx * gx + gy * gy + gz * gz;
}

void Octree::candidates(const Vec3& gmin, const Vec3& gmax, double radius, bool symmetric,
                        std::vector<int>& out, double support_scale, std::vector<int>* absent) const {
  const int nn = static_cast<int>(nodes_.size());
  int i = 0;
  while (i < nn) {
    const TreeNode& n = nodes_[i];
    const double r = symmetric ? std::max(radius, support_scale * n.hsupport) : radius;
    if (dist2_box_box(gmin, gmax, n) >= r * r) {
      i = n.next;
    } else if (n.leaf) {
      if (n.begin < 0) {
        if (absent) absent->push_back(i);
      } else {
        for (int j = n.begin; j < n.begin + n.count; ++j) out.push_back(j);
      }
      i = n.next;
    } else {
      ++i;
    }
  }
}

}  // namespace emden

// ---- The batched candidate walk, one copy per instruction set (octree_simd.inc); no
// fused multiply-add contraction, so that every copy decides as the scalar walk.
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
namespace emden::octree_simd_base {
#define EMDEN_SIMD_MAX 2
#include "tree/octree_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace emden::octree_simd_base
#pragma GCC pop_options
#if EMDEN_MULTI_ISA
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#pragma GCC optimize("fp-contract=off")
namespace emden::octree_simd_avx2 {
#define EMDEN_SIMD_MAX 4
#include "tree/octree_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace emden::octree_simd_avx2
#pragma GCC pop_options
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#pragma GCC optimize("fp-contract=off")
namespace emden::octree_simd_avx512 {
#define EMDEN_SIMD_MAX 8
#include "tree/octree_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace emden::octree_simd_avx512
#pragma GCC pop_options
#endif

namespace emden {

void Octree::candidates_batch(CandidateBatch b, bool symmetric, std::vector<int>* out) const {
  b.periodic = box_.periodic;
  for (int k = 0; k < 3; ++k) b.L[k] = box_.periodic ? box_.hi[k] - box_.lo[k] : 0.0;
  const int nn = static_cast<int>(nodes_.size());
#if EMDEN_MULTI_ISA
  const int level = simd::level();
  if (level >= 2) return octree_simd_avx512::candidates_batch(nodes_.data(), nn, b, symmetric, out);
  if (level == 1) return octree_simd_avx2::candidates_batch(nodes_.data(), nn, b, symmetric, out);
#endif
  octree_simd_base::candidates_batch(nodes_.data(), nn, b, symmetric, out);
}

std::vector<int> Octree::brute_force_neighbours(const Particles& p, const Box& box, const Vec3& x,
                                                double radius) {
  std::vector<int> out;
  for (std::size_t j = 0; j < p.size(); ++j)
    if (norm2(box.separation(x, p.pos[j])) < radius * radius) out.push_back(static_cast<int>(j));
  return out;
}

}  // namespace emden
