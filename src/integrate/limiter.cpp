#include "integrate/limiter.hpp"

#include <algorithm>
#include <limits>

namespace emden {

namespace {
inline void atomic_min(int* a, int v) {
  int cur = __atomic_load_n(a, __ATOMIC_RELAXED);
  while (v < cur && !__atomic_compare_exchange_n(a, &cur, v, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}
}  // namespace

std::vector<int> limiter_sweep(const Particles& p, const Octree& tree, double support, const unsigned char* source,
                               const int* bin, int levels, int* cap, const WorkRange& range) {
  const std::vector<int>& groups = tree.groups();
  const std::vector<TreeNode>& nodes = tree.nodes();
  const Box& box = tree.box();
  const int ng = static_cast<int>(groups.size());
  std::vector<int> absent;
#pragma omp parallel
  {
    std::vector<int> cand, longer, my_absent;
#pragma omp for schedule(dynamic, 4)
    for (int g = 0; g < ng; ++g) {
      const TreeNode& grp = nodes[groups[g]];
      if (grp.begin < 0 || !range.has(static_cast<std::size_t>(grp.begin))) continue;
      const double inf = std::numeric_limits<double>::infinity();
      Vec3 lo(inf, inf, inf), hi(-inf, -inf, -inf);
      double radius = 0.0;
      for (int i = grp.begin; i < grp.begin + grp.count; ++i) {
        if (!source[i]) continue;
        radius = std::max(radius, support * p.h[i]);
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p.pos[i][k]), hi[k] = std::max(hi[k], p.pos[i][k]);
      }
      if (radius == 0.0) continue;
      cand.clear();
      // (symmetric: nodes whose own support reaches the group too, so j with h_j > h_i count)
      tree.candidates(lo, hi, radius, true, cand, 1.0, &my_absent);
      // Only a j whose bin exceeds a source's bin + levels can be lowered: the others are
      // left out before any distance is computed (most neighbours have similar steps).
      int bmin = std::numeric_limits<int>::max();
      for (int i = grp.begin; i < grp.begin + grp.count; ++i)
        if (source[i]) bmin = std::min(bmin, bin[i]);
      longer.clear();
      for (const int j : cand)
        if (bin[j] > bmin + levels) longer.push_back(j);
      if (longer.empty()) continue;
      for (int i = grp.begin; i < grp.begin + grp.count; ++i) {
        if (!source[i]) continue;
        const double ri2 = support * support * p.h[i] * p.h[i];  // (as the force loop's pairs)
        const int limit = bin[i] + levels;
        for (const int j : longer) {
          if (bin[j] <= limit || j == i) continue;
          const Vec3 dx = box.separation(p.pos[i], p.pos[j]);
          const double r2 = dot(dx, dx);
          if (r2 < std::max(ri2, support * support * p.h[j] * p.h[j])) atomic_min(&cap[j], limit);
        }
      }
    }
    if (!my_absent.empty()) {
#pragma omp critical(emden_limiter_absent)
      absent.insert(absent.end(), my_absent.begin(), my_absent.end());
    }
  }
  std::sort(absent.begin(), absent.end());
  absent.erase(std::unique(absent.begin(), absent.end()), absent.end());
  return absent;
}

}  // namespace emden
