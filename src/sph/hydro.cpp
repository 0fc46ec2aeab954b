#include "sph/hydro.hpp"

#include "sph/h_solve.hpp"

#include "util/simd_level.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace emden {

hydro_detail::KernelPolys::KernelPolys(const Kernel& kernel) : support(kernel.support()) {
  const std::vector<Kernel::PairSegment> segs = kernel.pair_segments();
  nseg = static_cast<int>(segs.size());
  if (nseg < 1 || nseg > kMaxSeg) throw std::logic_error("KernelPolys: unexpected kernel segments");
  for (int s = 0; s < nseg; ++s) {
    hi[s] = segs[s].hi;
    wdeg[s] = segs[s].w.degree;
    dwdeg[s] = segs[s].dw.degree;
    pdeg[s] = segs[s].pot.degree;
    fdeg[s] = segs[s].force.degree;
    for (int d = 0; d <= Poly::kMaxDegree; ++d) {
      w[s][d] = segs[s].w.c[d];
      dw[s][d] = segs[s].dw.c[d];
      pot[s][d] = segs[s].pot.c[d];
      force[s][d] = segs[s].force.c[d];
    }
  }
}

HydroSettings HydroSettings::from_params(const Params& params, const Kernel& kernel) {
  HydroSettings s;
  s.hfact = params.get_double("sph.hfact");
  if (s.hfact == 0.0) s.hfact = kernel.default_hfact();
  s.h_tolerance = params.get_double("sph.h_tolerance");
  s.h_max_iterations = static_cast<int>(params.get_int("sph.h_max_iterations"));
  const std::string& sw = params.get_string("viscosity.switch");
  s.viscosity_switch = sw == "none" ? ViscositySwitch::None
                     : sw == "morris_monaghan" ? ViscositySwitch::MorrisMonaghan
                                               : ViscositySwitch::CullenDehnen;
  s.alpha = params.get_double("viscosity.alpha");
  s.alpha_min = params.get_double("viscosity.alpha_min");
  s.alpha_max = params.get_double("viscosity.alpha_max");
  s.beta = params.get_double("viscosity.beta");
  s.decay = params.get_double("viscosity.decay");
  s.balsara = params.get_bool("viscosity.balsara");
  if (s.alpha_min > s.alpha_max) params.fail("viscosity.alpha_min", "must not exceed viscosity.alpha_max");
  s.conductivity = params.get_bool("conductivity.enabled");
  s.alpha_u = params.get_double("conductivity.alpha_u");
  s.conductivity_pressure_signal = params.get_string("conductivity.signal") == "pressure";
  s.gravity_grad_h = params.get_bool("gravity.enabled") && params.get_double("gravity.softening") == 0.0;
  s.G = params.get_double("gravity.G");
  return s;
}

using hydro_detail::NeighbourCache;

namespace {

// Neighbours of one particle (the candidates within a radius), structure of arrays padded
// to whole vectors, with what the density sums read of them; and the per-pair terms of the
// last evaluation, summed afterwards in list order.
constexpr int kPad = 8;  // the widest vector, in doubles: lists are padded to it
struct NearList {
  std::vector<double> dx, dy, dz, r2, m, gm, vx, vy, vz;  // gm: mass, 0 for the particle itself
  std::vector<int> j;
  std::vector<double> t_rho, t_drho, t_divv, t_cx, t_cy, t_cz, t_g;
  int n = 0;
  void reserve(std::size_t cap) {
    cap += kPad;
    if (dx.size() >= cap) return;
    for (auto* v : {&dx, &dy, &dz, &r2, &m, &gm, &vx, &vy, &vz, &t_rho, &t_drho, &t_divv, &t_cx, &t_cy, &t_cz, &t_g})
      v->resize(cap);
    j.resize(cap);
  }
};

// Candidate neighbours of a group copied into contiguous coordinate arrays (padded to
// whole vectors with far-away points), for the vectorised distance tests (near_select).
struct CandidateBlock {
  std::vector<int> index;
  std::vector<double> x, y, z;
  int n = 0;

  void fill(const std::vector<int>& cand, const Particles& p) {
    n = static_cast<int>(cand.size());
    index.assign(cand.begin(), cand.end());
    index.resize(n + kPad, -1);
    x.resize(n + kPad); y.resize(n + kPad); z.resize(n + kPad);
    for (int k = 0; k < n; ++k) {
      const Vec3& q = p.pos[cand[k]];
      x[k] = q.x; y[k] = q.y; z[k] = q.z;
    }
    for (int k = n; k < n + kPad; ++k) x[k] = y[k] = z[k] = 1e150;  // r^2 ~ 1e300: never near
  }
  // Keeps the candidates keep[0..m) (increasing), in order; supp2 (if given) alongside.
  void compact(const int* keep, int m, double* supp2) {
    for (int t = 0; t < m; ++t) {
      const int k = keep[t];
      index[t] = index[k];
      x[t] = x[k]; y[t] = y[k]; z[t] = z[k];
      if (supp2) supp2[t] = supp2[k];
    }
    n = m;
    for (int k = n; k < n + kPad; ++k) {
      index[k] = -1;
      x[k] = y[k] = z[k] = 1e150;
      if (supp2) supp2[k] = 0.0;
    }
  }
};

// The periodic box's size for the minimum image (zero: open boundaries).
struct Image {
  double L[3] = {0, 0, 0}, half[3] = {0, 0, 0};
  bool periodic = false;
  explicit Image(const Box& box) : periodic(box.periodic) {
    if (!periodic) return;
    const Vec3 s = box.size();
    for (int k = 0; k < 3; ++k) L[k] = s[k], half[k] = 0.5 * s[k];
  }
};
// x_i - x_j component under the minimum image, branch-free: the same operations as the
// vectorised copy in hydro_simd.inc (near_select), so both agree bit for bit.  (The squared
// separations recomputed from these in this file equal near_select's as long as the build
// does not contract them into fused multiply-adds: the default flags have no -march.)
inline double image(double d, const Image& im, int k) {
  return im.periodic ? d + ((d > im.half[k] ? -im.L[k] : 0.0) + (d < -im.half[k] ? im.L[k] : 0.0)) : d;
}
// x_i - x_k of candidate k of block b, and its square, into dx[t], dy[t], dz[t], r2[t].
inline void store_separation(const CandidateBlock& b, int k, const Vec3& xi, const Image& im, int t, double* dx,
                             double* dy, double* dz, double* r2) {
  const double x = image(xi.x - b.x[k], im, 0), y = image(xi.y - b.y[k], im, 1), z = image(xi.z - b.z[k], im, 2);
  dx[t] = x;
  dy[t] = y;
  dz[t] = z;
  r2[t] = x * x + y * y + z * z;
}

// Groups searched together by one candidate walk (Octree::candidates_batch): the same
// candidate lists, the walk ~1.4x cheaper on the collapsed Evrard sphere (perf: 6.5% of the
// run -> 4.6%; it is then bound by its chain of dependent node loads).
constexpr int kBatch = CandidateBatch::kLanes;

// The octree groups with work in this call, in order (indices into tree.groups()): those of
// this rank's range with an active particle (every particle: act null).
std::vector<int> work_groups(const Octree& tree, const ActiveSet* act, const WorkRange& range) {
  std::vector<int> work;
  const std::vector<int>& groups = tree.groups();
  work.reserve(groups.size());
  for (int gi = 0; gi < static_cast<int>(groups.size()); ++gi) {
    const TreeNode& g = tree.nodes()[groups[gi]];
    if (!range.has(static_cast<std::size_t>(g.begin))) continue;  // another rank's group
    if (range.only_groups && !range.only_groups[gi]) continue;   // (a pass over some groups only)
    bool any = !act;
    for (int i = g.begin; i < g.begin + g.count && !any; ++i) any = act->active[i];
    if (any) work.push_back(gi);
  }
  return work;
}

// Batch bi of the work list: its entries [w0, w1) and the particles [begin, end) from its
// first group's start to its last group's end (the clock's range: the groups between them
// have nothing to compute here).
struct BatchSpan {
  int w0, w1, begin, end;
};
BatchSpan batch_span(const Octree& tree, const std::vector<int>& work, int bi) {
  const int w0 = bi * kBatch, w1 = std::min(static_cast<int>(work.size()), w0 + kBatch);
  const TreeNode& first = tree.nodes()[tree.groups()[work[w0]]];
  const TreeNode& last = tree.nodes()[tree.groups()[work[w1 - 1]]];
  return {w0, w1, first.begin, last.begin + last.count};
}

// Bounding box of a group's active particles (block steps: the candidate search need not
// cover the inactive ones).
inline void active_bounds(const Particles& p, const ActiveSet& act, const TreeNode& group, Vec3& lo, Vec3& hi) {
  const double inf = std::numeric_limits<double>::infinity();
  lo = Vec3(inf, inf, inf);
  hi = Vec3(-inf, -inf, -inf);
  for (int i = group.begin; i < group.begin + group.count; ++i) {
    if (!act.active[i]) continue;
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p.pos[i][k]);
      hi[k] = std::max(hi[k], p.pos[i][k]);
    }
  }
}

// A candidate list as ranges of particles (begin, end, begin, end, ...), into rg with no
// spare capacity (the lists of every group live until the force loop: memory).  The walks
// append whole leaves in tree order; ranges less than kRangeGap apart are joined (a
// superset of the candidates, in order, is as good: the force loop cuts the list to the
// group's reach).  Measured at N = 10^6: ~35 ranges per group, 0.66x of them with the joins
// of gaps up to 8 particles, for 8% more candidates.
constexpr int kRangeGap = 8;
// On a distributed tree (gap 0) only ranges that touch are joined: the particles held there
// between two leaves need not lie between them in the tree's order.
inline void to_ranges(const std::vector<int>& cand, std::vector<int>& tmp, std::vector<int>& rg, int gap) {
  tmp.clear();
  for (const int j : cand) {
    if (!tmp.empty() && j >= tmp.back() && j - tmp.back() <= gap) {
      tmp.back() = j + 1;
    } else {
      tmp.push_back(j);
      tmp.push_back(j + 1);
    }
  }
  std::vector<int>(tmp).swap(rg);  // exact capacity
}

// x rounded down to a float (the cache's node supports: 4 bytes each, never above the value).
inline float float_below(double x) {
  float f = static_cast<float>(x);
  if (static_cast<double>(f) > x) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}

// The particles of the ranges rg, in order, into out.
inline void from_ranges(const std::vector<int>& rg, std::vector<int>& out) {
  out.clear();
  for (std::size_t k = 0; k < rg.size(); k += 2)
    for (int j = rg[k]; j < rg[k + 1]; ++j) out.push_back(j);
}

// Sums over neighbours of one particle at trial smoothing length h.
struct DensitySums {
  double rho = 0, drho_dh = 0, divv = 0, dphidh = 0;
  Vec3 curl;
  int n = 0;
};
using DensitySumsFn = DensitySums (*)(const hydro_detail::KernelPolys&, NearList&, const Vec3&, double);
// The candidates of a block near x_i, their block indices into out (see hydro_simd.inc).
using NearSelectFn = int (*)(const CandidateBlock&, const double*, const Vec3&, const Image&, double, int, int*);
// The candidates of a block that may be within reach of a point of a box (open boundaries).
using BoxSelectFn = int (*)(const CandidateBlock&, const double*, const Vec3&, const Vec3&, double, int*);

// The interacting neighbours of one particle in the force loop (r < support max(h_i, h_j)),
// structure of arrays padded to whole vectors: what the pair terms read of each neighbour,
// and the terms (summed afterwards in list order).
struct PairList {
  std::vector<double> dx, dy, dz, r2, s2, m, vx, vy, vz, rho, cs, u, P, hinv, h4inv, pterm, qfac, alpha, zom;
  std::vector<double> t_ax, t_ay, t_az, t_gx, t_gy, t_gz, t_pdv, t_visc, t_cond, t_vsig;
  std::vector<int> k;  // candidate index
  int n = 0;
  void reserve(std::size_t cap) {
    cap += kPad;
    if (dx.size() >= cap) return;
    for (auto* v : {&dx, &dy, &dz, &r2, &s2, &m, &vx, &vy, &vz, &rho, &cs, &u, &P, &hinv, &h4inv, &pterm, &qfac, &alpha,
                    &zom, &t_ax, &t_ay, &t_az, &t_gx, &t_gy, &t_gz, &t_pdv, &t_visc, &t_cond, &t_vsig})
      v->resize(cap);
    k.resize(cap);
  }
};

// What the pair terms read of particle i and of the settings.
struct ForceTarget {
  double hinv, h4inv, pterm, qfac, alpha, zom;  // i's ForceRecord
  double s2;                                    // (support h_i)^2
  double rho, cs, u, P;
  Vec3 vel;
  double beta, alpha_u;
  bool grad_h, conduct, pressure_signal;
};
using ForceTermsFn = void (*)(const hydro_detail::KernelPolys&, const ForceTarget&, PairList&);

// A kernel's shape: segment count and polynomial degrees (at most these) of w, w', the
// softened potential and force, fixed at compile time so that the evaluation is
// straight-line code.  One per built-in kernel (sph/kernel.cpp): cubic, quartic, quintic,
// Wendland C2, C4, C6; a new kernel needs its line here (shape_id says so).
template <int NSeg, int DW, int DDW, int DP, int DF>
struct Shape {
  static constexpr int kSeg = NSeg, kDW = DW, kDDW = DDW, kDP = DP, kDF = DF;
  using type = Shape;
  static bool matches(const hydro_detail::KernelPolys& K) {
    if (K.nseg != NSeg) return false;
    for (int s = 0; s < NSeg; ++s)
      if (K.wdeg[s] > DW || K.dwdeg[s] > DDW || K.pdeg[s] > DP || K.fdeg[s] > DF) return false;
    return true;
  }
};
template <int I> struct ShapeAt;
template <> struct ShapeAt<0> : Shape<2, 3, 2, 5, 4> {};
template <> struct ShapeAt<1> : Shape<3, 4, 3, 6, 5> {};
template <> struct ShapeAt<2> : Shape<3, 5, 4, 7, 6> {};
template <> struct ShapeAt<3> : Shape<1, 5, 4, 7, 6> {};
template <> struct ShapeAt<4> : Shape<1, 8, 7, 10, 9> {};
template <> struct ShapeAt<5> : Shape<1, 11, 10, 13, 12> {};
constexpr int kShapes = 6;

int shape_id(const hydro_detail::KernelPolys& K) {
  if (ShapeAt<0>::matches(K)) return 0;
  if (ShapeAt<1>::matches(K)) return 1;
  if (ShapeAt<2>::matches(K)) return 2;
  if (ShapeAt<3>::matches(K)) return 3;
  if (ShapeAt<4>::matches(K)) return 4;
  if (ShapeAt<5>::matches(K)) return 5;
  throw std::logic_error("Hydro: the kernel's polynomial shape is not in hydro.cpp's list (ShapeAt)");
}

}  // namespace

// ---- Vectorised pair loops, one copy per instruction set (see hydro_simd.inc).  Identical
// results need identical operations in every copy: no fused multiply-add contraction.
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
namespace hydro_simd_base {
#define EMDEN_SIMD_MAX 2
#include "sph/hydro_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace hydro_simd_base
#pragma GCC pop_options
#if EMDEN_MULTI_ISA
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#pragma GCC optimize("fp-contract=off")
namespace hydro_simd_avx2 {
#define EMDEN_SIMD_MAX 4
#include "sph/hydro_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace hydro_simd_avx2
#pragma GCC pop_options
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#pragma GCC optimize("fp-contract=off")
namespace hydro_simd_avx512 {
#define EMDEN_SIMD_MAX 8
#include "sph/hydro_simd.inc"
#undef EMDEN_SIMD_MAX
}  // namespace hydro_simd_avx512
#pragma GCC pop_options
#endif

namespace {
// The pair-loop functions of the copy for this CPU (simd::level()), one table per copy.
struct PairOps {
  DensitySumsFn (*density)(int shape, bool grav);
  NearSelectFn (*select)(bool forces, bool periodic);
  ForceTermsFn (*forces)(int shape);
  BoxSelectFn box_select;
};
PairOps pair_ops() {
#if EMDEN_MULTI_ISA
  const int level = simd::level();
  if (level >= 2)
    return {hydro_simd_avx512::density_fn, hydro_simd_avx512::select_fn, hydro_simd_avx512::forces_fn,
            hydro_simd_avx512::box_select};
  if (level == 1)
    return {hydro_simd_avx2::density_fn, hydro_simd_avx2::select_fn, hydro_simd_avx2::forces_fn,
            hydro_simd_avx2::box_select};
#endif
  return {hydro_simd_base::density_fn, hydro_simd_base::select_fn, hydro_simd_base::forces_fn,
          hydro_simd_base::box_select};
}

}  // namespace

DensityStats Hydro::density(Particles& p, Octree& tree, double dt_prev, const ActiveSet* act, WorkRange range) const {
  const double support = kernel_.support();
  const Box& box = tree.box();
  const std::vector<int>& groups = tree.groups();
  std::int64_t total_iter = 0, total_bisect = 0, total_neigh = 0, total_unconv = 0, total_solved = 0;
  int max_iter = 0;
  const HSolveParams solve_params{s_.hfact, s_.h_tolerance, std::max(1, s_.h_max_iterations)};
  std::vector<int> unconverged;  // particle indices (merged from the threads, then sorted)

  // The pair sums for this kernel's shape, the gravity term and the CPU (once per call).
  const PairOps ops = pair_ops();
  const DensitySumsFn sums_fn = ops.density(shape_id(polys_), s_.gravity_grad_h);
  const NearSelectFn select_near = ops.select(false, box.periodic);
  const BoxSelectFn box_select = ops.box_select;
  const Image image_of(box);

  const std::vector<int> work = work_groups(tree, act, range);
  const int nbatches = (static_cast<int>(work.size()) + kBatch - 1) / kBatch;
  // The candidate lists are kept for forces() (hydro_detail::NeighbourCache): the walk then
  // takes nodes within kMargin x their support radius too, with the supports of now.
  NeighbourCache& cache = cache_;
  cache.ready = false;
  if (cache_on_ && range.only_groups) {
    // a second pass over the groups the first could not complete (a distributed tree whose
    // halo was incomplete): their lists join the first pass's
    std::vector<int> merged;
    std::set_union(cache.work.begin(), cache.work.end(), work.begin(), work.end(), std::back_inserter(merged));
    cache.work.swap(merged);
  } else if (cache_on_) {
    const std::vector<TreeNode>& nodes = tree.nodes();
    cache.tree = nodes.data();
    cache.nnodes = nodes.size();
    cache.work = work;
    cache.node_support.resize(nodes.size());
    for (std::size_t k = 0; k < nodes.size(); ++k) cache.node_support[k] = float_below(nodes[k].hsupport);
    cache.ranges.resize(groups.size());
    cache.radius.assign(groups.size(), 0.0);
  }
  const bool partial = tree.partial();
  std::vector<int> absent_nodes, incomplete_groups;

#pragma omp parallel reduction(+ : total_iter, total_bisect, total_neigh, total_unconv, total_solved) \
    reduction(max : max_iter)
  {
    std::vector<int> my_unconverged;
    std::vector<int> own_cand, my_absent, my_incomplete;
    std::vector<int> lane_cand[kBatch];
    for (auto& c : lane_cand) c.reserve(1024);
    double lane_r[kBatch];
    CandidateBlock group_block, own_block;
    std::vector<int> keep, range_tmp;
    NearList near;
#pragma omp for schedule(dynamic)
    for (int bi = 0; bi < nbatches; ++bi) {
      // kBatch consecutive groups, their candidates from one walk (Octree::candidates_batch);
      // the groups between two of them have no particle to solve here.
      const BatchSpan span = batch_span(tree, work, bi);
      const int w0 = span.w0, w1 = span.w1;
      const GroupClock clock(range, act ? act->active : nullptr, span.begin, span.end);
      CandidateBatch batch{};  // (spare lanes zero: defined values, never live)
      for (int l = 0; l < kBatch; ++l) {
        lane_cand[l].clear();
        lane_r[l] = 0.0;
        if (w0 + l >= w1) continue;
        const TreeNode& group = tree.nodes()[groups[work[w0 + l]]];
        double group_r = 0.0;
        if (!act) {
          // First guess: the previous h advanced with the continuity equation, dh/dt = h div v / 3.
          for (int i = group.begin; i < group.begin + group.count; ++i) {
            if (dt_prev > 0 && p.h[i] > 0)
              p.h[i] *= std::min(1.25, std::max(0.8, 1.0 + dt_prev * p.divv[i] / 3.0));
          }
          for (int i = group.begin; i < group.begin + group.count; ++i) group_r = std::max(group_r, support * p.h[i]);
        } else {  // block steps: h was predicted with the drift; only active particles count
          for (int i = group.begin; i < group.begin + group.count; ++i)
            if (act->active[i]) group_r = std::max(group_r, support * p.h[i]);
          if (group_r == 0.0) continue;  // no active particle with an h in this group
        }
        Vec3 gmin = group.bmin, gmax = group.bmax;
        if (act) active_bounds(p, *act, group, gmin, gmax);
        // Margin so that most h updates stay inside the candidate radius.
        group_r *= 1.2;
        lane_r[l] = group_r;
        for (int k = 0; k < 3; ++k) batch.gmin[k][l] = gmin[k], batch.gmax[k][l] = gmax[k];
        batch.radius[l] = group_r;
        batch.live |= 1u << l;
      }
      // (With the cache, symmetric: a superset of the plain lists, in the same order, so the
      // particles within each trial radius are the same.)
      batch.support_scale = NeighbourCache::kMargin;
      tree.candidates_batch(batch, cache_on_, lane_cand);

      for (int l = 0; l < kBatch; ++l) {
        if (!(batch.live >> l & 1u)) continue;
        const TreeNode& group = tree.nodes()[groups[work[w0 + l]]];
        const double group_r = lane_r[l];
        // A distributed tree: a leaf this rank does not hold (marker -1 - node) makes the
        // group wait for the next pass, once Domain has fetched the leaves recorded here.
        if (partial) {
          bool complete = true;
          for (const int j : lane_cand[l])
            if (j < 0) my_absent.push_back(-1 - j), complete = false;
          if (!complete) {
            my_incomplete.push_back(work[w0 + l]);
            continue;
          }
        }
        // (the counters as they were, should a particle's own walk meet an absent leaf)
        const std::int64_t c_iter = total_iter, c_bisect = total_bisect, c_neigh = total_neigh,
                           c_unconv = total_unconv, c_solved = total_solved;
        const int c_max = max_iter;
        const std::size_t c_list = my_unconverged.size();
        bool missing = false;
        // The list kept for forces() as ranges; the particles within group_r of the group's
        // box are all that the h iterations below can reach (cover: want <= group_r).
        if (cache_on_) {
          to_ranges(lane_cand[l], range_tmp, cache.ranges[work[w0 + l]], partial ? 0 : kRangeGap);
          cache.radius[work[w0 + l]] = group_r;
        }
        group_block.fill(lane_cand[l], p);
        if (!box.periodic) {
          const Vec3 glo(batch.gmin[0][l], batch.gmin[1][l], batch.gmin[2][l]);
          const Vec3 ghi(batch.gmax[0][l], batch.gmax[1][l], batch.gmax[2][l]);
          keep.resize(group_block.n + kPad);
          const int m = box_select(group_block, nullptr, glo, ghi, group_r * group_r, keep.data());
          group_block.compact(keep.data(), m, nullptr);
        }

        for (int i = group.begin; i < group.begin + group.count; ++i) {
          if (act && !act->active[i]) continue;
          ++total_solved;
          const Vec3 xi = p.pos[i];
          const double mi = p.mass[i];
          double near_r = 0.0;
          // Particles within `radius` of i, with their separations, from a candidate block
          // (kept in candidate order; the compaction is branch-free).
          auto gather = [&](double radius, CandidateBlock& block) {
            const double r2max = radius * radius;
            near.reserve(block.n);
            const int m = select_near(block, nullptr, xi, image_of, r2max, -1, near.j.data());
            for (int t = 0; t < m; ++t) {
              const int k = near.j[t];
              store_separation(block, k, xi, image_of, t, near.dx.data(), near.dy.data(), near.dz.data(), near.r2.data());
              near.j[t] = block.index[k];
            }
            for (int k = 0; k < m; ++k) {
              const int j = near.j[k];
              near.m[k] = p.mass[j];
              near.gm[k] = j == i ? 0.0 : p.mass[j];
              near.vx[k] = p.vel[j].x;
              near.vy[k] = p.vel[j].y;
              near.vz[k] = p.vel[j].z;
            }
            for (int k = m; k < m + kPad; ++k) {  // padding: beyond every support, no mass
              near.dx[k] = near.dy[k] = near.dz[k] = 0.0;
              near.vx[k] = near.vy[k] = near.vz[k] = 0.0;
              near.m[k] = near.gm[k] = 0.0;
              near.r2[k] = 4.0 * r2max + 1.0;
            }
            near.n = m;
            near_r = radius;
          };
          // The list is gathered 2% beyond support h: a later, larger trial h rarely needs a new
          // gather, and the sums go over few pairs beyond the support (they add zeros, so the
          // margin does not change the results; 2% against 20% made density 15% faster).
          auto cover = [&](double h) {
            if (support * h <= near_r) return;
            const double want = 1.02 * support * h;
            if (want <= group_r) {
              gather(want, group_block);
            } else {  // h grew past the group's candidates: walk again for this particle
              own_cand.clear();
              const std::size_t before = my_absent.size();
              tree.candidates(xi, xi, 1.25 * support * h, false, own_cand, 1.0, partial ? &my_absent : nullptr);
              missing = missing || my_absent.size() != before;
              own_block.fill(own_cand, p);
              gather(1.25 * support * h, own_block);
            }
          };
          // All sums of particle i at trial h: density and dh-derivative for the solve, and
          // (so that a converged first iteration needs no second pass) div v, curl v and the
          // gravity grad-h sum.  The sums of the last evaluated h are kept: it is within the
          // tolerance of the root.
          const Vec3 vi = p.vel[i];
          DensitySums s;
          auto rho_at = [&](double h) {
            cover(h);
            s = sums_fn(polys_, near, vi, h);
            return RhoAtH{s.rho, s.drho_dh};
          };
          // A particle not converged after h_max_iterations evaluations is counted in
          // DensityStats.
          const HSolution sol = solve_h(rho_at, mi, p.h[i] > 0 ? p.h[i] : 0.1, solve_params);
          total_iter += sol.evaluations;
          max_iter = std::max(max_iter, sol.evaluations);
          if (sol.bisected) ++total_bisect;
          if (!sol.converged) {
            ++total_unconv;
            my_unconverged.push_back(i);
          }

          const double h = sol.h, hinv = 1.0 / h;
          const double rho = sol.rho, dphidh = s.dphidh, divv = s.divv;
          const Vec3 curl = s.curl;
          const int nn = s.n;
          const double omega = sol.omega;
          const double old_divv = p.divv[i];
          p.h[i] = h;
          p.rho[i] = rho;
          p.omega[i] = omega;
          p.divv[i] = -divv / (omega * rho);
          p.curlv[i] = norm(curl) / (omega * rho);
          const double dt_own = act ? act->dt[i] : dt_prev;
          p.ddivv_dt[i] = dt_own > 0 ? (p.divv[i] - old_divv) / dt_own : 0.0;
          p.nneigh[i] = nn;
          // zeta_i = dh/drho sum_j m_j dphi_ij/dh,  dh/drho = -h/(3 rho),  dphi/dh = G dphi_dh(q)/h^2
          p.zeta[i] = s_.gravity_grad_h ? -h / (3.0 * rho) * s_.G * dphidh * hinv * hinv : 0.0;
          p.u[i] = eos_.internal_energy(rho, p.u[i]);
          p.pressure[i] = eos_.pressure(rho, p.u[i]);
          p.cs[i] = eos_.sound_speed(rho, p.u[i]);
          total_neigh += nn;
          if (missing) break;
        }
        if (missing) {  // this group again in the next pass (the caller restores its particles)
          total_iter = c_iter, total_bisect = c_bisect, total_neigh = c_neigh, total_unconv = c_unconv;
          total_solved = c_solved, max_iter = c_max;
          my_unconverged.resize(c_list);
          my_incomplete.push_back(work[w0 + l]);
        }
      }
    }
    if (!my_unconverged.empty()) {
#pragma omp critical(emden_unconverged)
      unconverged.insert(unconverged.end(), my_unconverged.begin(), my_unconverged.end());
    }
    if (!my_absent.empty() || !my_incomplete.empty()) {
#pragma omp critical(emden_absent)
      {
        absent_nodes.insert(absent_nodes.end(), my_absent.begin(), my_absent.end());
        incomplete_groups.insert(incomplete_groups.end(), my_incomplete.begin(), my_incomplete.end());
      }
    }
  }
  if (range.whole(p.size()) && !tree.partial()) tree.refit(p, support);
  cache.ready = cache_on_;
  DensityStats st;
  st.iterations = total_iter;
  st.bisections = total_bisect;
  st.max_iterations = max_iter;
  st.mean_neighbours = total_solved ? static_cast<double>(total_neigh) / total_solved : 0.0;
  st.solved = total_solved;
  st.neighbours = total_neigh;
  st.unconverged = total_unconv;
  std::sort(unconverged.begin(), unconverged.end());
  for (std::size_t k = 0; k < std::min<std::size_t>(5, unconverged.size()); ++k)
    st.unconverged_ids.push_back(p.id[unconverged[k]]), st.unconverged_index.push_back(unconverged[k]);
  std::sort(absent_nodes.begin(), absent_nodes.end());
  absent_nodes.erase(std::unique(absent_nodes.begin(), absent_nodes.end()), absent_nodes.end());
  std::sort(incomplete_groups.begin(), incomplete_groups.end());
  st.absent_nodes.swap(absent_nodes);
  st.incomplete_groups.swap(incomplete_groups);
  return st;
}

using hydro_detail::ForceRecord;


HaloNeeds Hydro::forces(Particles& p, const Octree& tree, const ActiveSet* act, WorkRange range) const {
  const double support = kernel_.support();
  const Box& box = tree.box();
  const std::vector<int>& groups = tree.groups();
  const bool evolve_u = eos_.evolves_u();
  const int n = static_cast<int>(p.size());
  std::vector<ForceRecord>& rec = records_;
  rec.resize(p.size());
  const Vec3* pos = p.pos.data();
  const Vec3* vel = p.vel.data();
  const double *h = p.h.data(), *rho = p.rho.data(), *cs = p.cs.data(), *u = p.u.data();
  const double *pressure = p.pressure.data(), *mass = p.mass.data();
  const PairOps ops = pair_ops();  // for this kernel's shape and the CPU
  const ForceTermsFn terms_fn = ops.forces(shape_id(polys_));
  const NearSelectFn select_pairs = ops.select(true, box.periodic);
  const BoxSelectFn box_select = ops.box_select;
  const Image image_of(box);
  const std::vector<int> work = work_groups(tree, act, range);
  const int nbatches = (static_cast<int>(work.size()) + kBatch - 1) / kBatch;
  // The density loop's lists serve if they are this tree's and this work's, and no node's
  // support radius grew past what that walk allowed for (hydro_detail::NeighbourCache).
  NeighbourCache& cache = cache_;
  bool use_cache = cache_on_ && cache.ready && cache.tree == tree.nodes().data() &&
                   cache.nnodes == tree.nodes().size() && cache.work == work;
  for (std::size_t k = 0; use_cache && k < cache.nnodes; ++k)
    use_cache = tree.nodes()[k].hsupport <= NeighbourCache::kMargin * static_cast<double>(cache.node_support[k]);
  cache.ready = false;
  std::int64_t from_cache = 0, walked = 0;
  const bool partial = tree.partial();
  HaloNeeds needs;

#pragma omp parallel reduction(+ : from_cache, walked)
  {
    std::vector<int> my_absent, my_incomplete;
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) {
      ForceRecord& r = rec[i];
      r.hinv = 1.0 / p.h[i];
      r.h4inv = r.hinv * r.hinv * r.hinv * r.hinv;
      const double rho_i = p.rho[i];
      r.q_fac = 1.0 / (p.omega[i] * rho_i * rho_i);
      r.p_term = p.pressure[i] * r.q_fac;
      r.alpha = p.alpha[i];
      if (s_.balsara) {  // Balsara (1995): |div v| / (|div v| + |curl v| + 1e-4 c/h)
        const double dv = std::abs(p.divv[i]);
        r.alpha *= dv / (dv + p.curlv[i] + 1e-4 * p.cs[i] * r.hinv + 1e-300);
      }
      r.zeta_om = p.zeta[i] / p.omega[i];
    }

    std::vector<int> lane_cand[kBatch];
    for (auto& c : lane_cand) c.reserve(2048);
    CandidateBlock block;
    PairList pl;
    std::vector<double> support2;  // (support h_j)^2 of each candidate
    std::vector<int> keep;
    Vec3 lane_lo[kBatch], lane_hi[kBatch];  // each lane's group box
    double lane_r2[kBatch];                 // and its largest (support h_i)^2
#pragma omp for schedule(dynamic)
    for (int bi = 0; bi < nbatches; ++bi) {
      // kBatch consecutive groups, their candidates from one walk (as in density())
      const BatchSpan span = batch_span(tree, work, bi);
      const int w0 = span.w0, w1 = span.w1;
      const GroupClock clock(range, act ? act->active : nullptr, span.begin, span.end);
      CandidateBatch batch{};  // (spare lanes zero: defined values, never live)
      unsigned lanes = 0;      // lanes with a group to compute (from the cache or walked)
      for (int l = 0; l < kBatch; ++l) {
        lane_cand[l].clear();
        if (w0 + l >= w1) continue;
        const TreeNode& group = tree.nodes()[groups[work[w0 + l]]];
        double group_r = 0.0, group_r2 = 0.0;
        for (int i = group.begin; i < group.begin + group.count; ++i)
          if (!act || act->active[i]) {
            group_r = std::max(group_r, support * p.h[i]);
            group_r2 = std::max(group_r2, support * support * h[i] * h[i]);  // as ri2max below
          }
        if (group_r == 0.0) continue;  // no active particle with an h in this group
        Vec3 gmin = group.bmin, gmax = group.bmax;
        if (act) active_bounds(p, *act, group, gmin, gmax);
        lanes |= 1u << l;
        lane_lo[l] = gmin;
        lane_hi[l] = gmax;
        lane_r2[l] = group_r2;
        if (use_cache && group_r <= cache.radius[work[w0 + l]]) {
          from_ranges(cache.ranges[work[w0 + l]], lane_cand[l]);
          ++from_cache;
          continue;
        }
        ++walked;
        for (int k = 0; k < 3; ++k) batch.gmin[k][l] = gmin[k], batch.gmax[k][l] = gmax[k];
        batch.radius[l] = group_r;
        batch.live |= 1u << l;
      }
      if (batch.live) tree.candidates_batch(batch, true, lane_cand);

      for (int l = 0; l < kBatch; ++l) {
        if (!(lanes >> l & 1u)) continue;
        const TreeNode& group = tree.nodes()[groups[work[w0 + l]]];
        const std::vector<int>& all = lane_cand[l];
        if (partial) {  // a leaf this rank does not hold: the group waits for the next pass
          bool complete = true;
          for (const int j : all)
            if (j < 0) my_absent.push_back(-1 - j), complete = false;
          if (!complete) {
            my_incomplete.push_back(work[w0 + l]);
            continue;
          }
        }
        block.fill(all, p);
        support2.resize(all.size() + kPad);
        for (std::size_t k = 0; k < all.size(); ++k) support2[k] = support * support * h[all[k]] * h[all[k]];
        std::fill(support2.begin() + all.size(), support2.end(), 0.0);  // padding: no support
        if (!box.periodic) {  // only what can be within support max(h_i, h_j) of the group's box
          keep.resize(all.size() + kPad);
          block.compact(keep.data(), box_select(block, support2.data(), lane_lo[l], lane_hi[l], lane_r2[l], keep.data()),
                        support2.data());
        }
        const int* cand = block.index.data();
        pl.reserve(block.n);

        for (int i = group.begin; i < group.begin + group.count; ++i) {
          if (act && !act->active[i]) continue;
          const ForceRecord& a = rec[i];
          const double ri2max = support * support * h[i] * h[i];
          const Vec3 xi = pos[i];
          // The neighbours: r < support max(h_i, h_j), not i itself.
          const int m = select_pairs(block, support2.data(), xi, image_of, ri2max, i, pl.k.data());
          pl.n = m;
          for (int t = 0; t < m; ++t) {
            const int k = pl.k[t], j = cand[k];
            const ForceRecord& b = rec[j];
            store_separation(block, k, xi, image_of, t, pl.dx.data(), pl.dy.data(), pl.dz.data(), pl.r2.data());
            pl.s2[t] = support2[k];
            pl.m[t] = mass[j];
            pl.vx[t] = vel[j].x;
            pl.vy[t] = vel[j].y;
            pl.vz[t] = vel[j].z;
            pl.rho[t] = rho[j];
            pl.cs[t] = cs[j];
            pl.u[t] = u[j];
            pl.P[t] = pressure[j];
            pl.hinv[t] = b.hinv;
            pl.h4inv[t] = b.h4inv;
            pl.pterm[t] = b.p_term;
            pl.qfac[t] = b.q_fac;
            pl.alpha[t] = b.alpha;
            pl.zom[t] = b.zeta_om;
          }
          for (int t = m; t < m + kPad; ++t) {  // padding: finite, never summed
            pl.dx[t] = pl.dy[t] = pl.dz[t] = pl.m[t] = pl.vx[t] = pl.vy[t] = pl.vz[t] = 0.0;
            pl.cs[t] = pl.u[t] = pl.P[t] = pl.hinv[t] = pl.h4inv[t] = pl.pterm[t] = pl.qfac[t] = 0.0;
            pl.alpha[t] = pl.zom[t] = 0.0;
            pl.r2[t] = pl.rho[t] = 1.0;
            pl.s2[t] = 0.0;
          }
          const ForceTarget ti{a.hinv, a.h4inv, a.p_term, a.q_fac, a.alpha, a.zeta_om, ri2max, rho[i], cs[i], u[i], pressure[i],
                               vel[i], s_.beta, s_.alpha_u, s_.gravity_grad_h, s_.conductivity && evolve_u,
                               s_.conductivity_pressure_signal};
          terms_fn(polys_, ti, pl);
          Vec3 acc, acc_gh;
          double dudt_pdv = 0.0, dudt_visc = 0.0, dudt_cond = 0.0, vsig_max = cs[i];
          for (int t = 0; t < m; ++t) {
            acc.x -= pl.t_ax[t];
            acc.y -= pl.t_ay[t];
            acc.z -= pl.t_az[t];
            acc_gh.x -= pl.t_gx[t];
            acc_gh.y -= pl.t_gy[t];
            acc_gh.z -= pl.t_gz[t];
            dudt_pdv += pl.t_pdv[t];
            dudt_visc += pl.t_visc[t];
            dudt_cond += pl.t_cond[t];
            vsig_max = std::max(vsig_max, pl.t_vsig[t]);
          }
          // Total acceleration: hydro + gravity (computed before) + grad-h gravity term.
          p.acc_grav[i] += acc_gh;
          p.acc[i] = acc + p.acc_grav[i];
          // A non-evolving EOS fixes u(rho) (the pdV part); dudt then holds the viscous and
          // conductive heating the EOS discards, for the E_lost column of energy.txt.
          p.dudt[i] = evolve_u ? dudt_pdv + dudt_visc + dudt_cond : dudt_visc + dudt_cond;
          p.vsig_max[i] = vsig_max;
        }
      }
    }
    if (!my_absent.empty() || !my_incomplete.empty()) {
#pragma omp critical(emden_absent)
      {
        needs.absent_nodes.insert(needs.absent_nodes.end(), my_absent.begin(), my_absent.end());
        needs.incomplete_groups.insert(needs.incomplete_groups.end(), my_incomplete.begin(), my_incomplete.end());
      }
    }
  }
  cache.used += from_cache;
  cache.walked += walked;
  std::sort(needs.absent_nodes.begin(), needs.absent_nodes.end());
  needs.absent_nodes.erase(std::unique(needs.absent_nodes.begin(), needs.absent_nodes.end()), needs.absent_nodes.end());
  std::sort(needs.incomplete_groups.begin(), needs.incomplete_groups.end());
  return needs;
}

void Hydro::update_viscosity_switch(Particles& p, double dt_global, const ActiveSet* act) const {
  const std::size_t n = p.size();
  switch (s_.viscosity_switch) {
    case ViscositySwitch::None:
      for (std::size_t i = 0; i < n; ++i)
        if (!act || act->active[i]) p.alpha[i] = s_.alpha, p.dalpha_dt[i] = 0.0;
      break;
    case ViscositySwitch::MorrisMonaghan:
      // d alpha/dt = -(alpha - alpha_min)/tau + max(-div v, 0) (alpha_max - alpha), tau = h/(l c)
      for (std::size_t i = 0; i < n; ++i) {
        if (act && !act->active[i]) continue;
        const double tau = p.h[i] / (s_.decay * std::max(p.cs[i], 1e-300));
        const double source = std::max(-p.divv[i], 0.0) * (s_.alpha_max - p.alpha[i]);
        p.dalpha_dt[i] = -(p.alpha[i] - s_.alpha_min) / tau + source;
      }
      break;
    case ViscositySwitch::CullenDehnen:
      // Cullen & Dehnen (2010, MNRAS 408, 669), eqs. 13-16: the shock indicator is the rate
      // at which the flow becomes convergent, A = xi max(-d(div v)/dt, 0), limited in shear
      // flows by xi = (div v)^2 / ((div v)^2 + |curl v|^2) (a Balsara-type weight in place of
      // their R-weighted estimate).  alpha jumps up to alpha_loc and decays on tau = h/(l v_sig).
      // The signal speed is the particle's own sound speed (Cullen & Dehnen write the largest
      // signal speed among the neighbours; c_i keeps the switch a function of the particle
      // alone, and a neighbour's shock raises alpha through A).  d(div v)/dt is over the
      // particle's own step (block steps: act->dt).
      #pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < n; ++i) {
        if (act && !act->active[i]) continue;
        const double dt = act ? act->dt[i] : dt_global;
        const double h = p.h[i];
        const double dv2 = p.divv[i] * p.divv[i], cv2 = p.curlv[i] * p.curlv[i];
        const double xi = dv2 / (dv2 + cv2 + 1e-300);
        const double A = xi * std::max(-p.ddivv_dt[i], 0.0);
        const double vsig = std::max(p.cs[i], 1e-300);
        const double alpha_loc =
            std::max(s_.alpha_min, s_.alpha_max * h * h * A / (vsig * vsig + h * h * A));
        if (alpha_loc > p.alpha[i]) {
          p.alpha[i] = alpha_loc;
        } else {
          const double tau = h / (s_.decay * vsig);
          p.alpha[i] = alpha_loc + (p.alpha[i] - alpha_loc) * std::exp(-dt / tau);
        }
        p.dalpha_dt[i] = 0.0;
      }
      break;
  }
}

}  // namespace emden
