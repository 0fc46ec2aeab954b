// The SPH candidate walk of up to 8 groups at once (Octree::candidates_batch), included by
// octree.cpp once per instruction set inside its own namespace and `#pragma GCC target`
// region, as gravity_simd.inc.  Requires: TreeNode, CandidateBatch, EMDEN_SIMD_MAX.
//
// One depth-first pass serves the batch: at each node every lane still inside the subtree
// evaluates its group's test, with the scalar walk's IEEE operations in the same order
// (Octree::dist2_box_box and axis_gap: the same maxima, minima, differences and sum; no
// FMA), so each lane's decision is bitwise the scalar walk's; leaves within reach append
// their particles to the lane's list, and the pass descends with the lanes that open a node
// (a stack restores the others at the subtree's end).  Each group's list is therefore
// exactly, and in the same order, that of its own walk.

#include "util/simd_vec.inc"

__attribute__((noinline)) void candidates_batch(const TreeNode* nodes, int nn, const CandidateBatch& B, bool symmetric,
                                                std::vector<int>* out) {
  static_assert(CandidateBatch::kLanes == 8, "one 8-lane vector per batch");
  vd8l gmin[3], gmax[3], L[3], rad, zero, scale;
  for (int k = 0; k < 3; ++k) {
    __builtin_memcpy(&gmin[k], B.gmin[k], sizeof(vd8l));
    __builtin_memcpy(&gmax[k], B.gmax[k], sizeof(vd8l));
    splat8(L[k], B.L[k]);
  }
  __builtin_memcpy(&rad, B.radius, sizeof rad);
  splat8(zero, 0.0);
  splat8(scale, B.support_scale);
  struct Frame {
    int end;
    unsigned mask;
  };
  Frame stack[64];  // one frame per level at most (21 levels)
  int sp = 0;
  unsigned mask = B.live;
  int i = 0;
  while (i < nn) {
    while (sp > 0 && i >= stack[sp - 1].end) mask = stack[--sp].mask;
    const TreeNode& n = nodes[i];
    vd8l d2 = zero;
    for (int k = 0; k < 3; ++k) {
      vd8l lob, hib;
      splat8(lob, n.bmin[k]);
      splat8(hib, n.bmax[k]);
      const vd8l x = lob - gmax[k], y = gmin[k] - hib;
      const vd8l mxy = x < y ? y : x;       // std::max(x, y)
      vd8l g = zero < mxy ? mxy : zero;     // std::max(0.0, .)
      if (B.periodic) {                     // the nearer periodic images (axis_gap)
        const vd8l xp = x - L[k], yp = (gmin[k] + L[k]) - hib;
        const vd8l mp = xp < yp ? yp : xp;
        const vd8l gp = zero < mp ? mp : zero;
        const vd8l xm = x + L[k], ym = (gmin[k] - L[k]) - hib;
        const vd8l mm = xm < ym ? ym : xm;
        const vd8l gm = zero < mm ? mm : zero;
        const vd8l mpm = gm < gp ? gm : gp;  // std::min(g_plus, g_minus)
        g = mpm < g ? mpm : g;               // std::min(g, .)
      }
      d2 = d2 + g * g;
    }
    vd8l r = rad;
    if (symmetric) {
      vd8l hs;
      splat8(hs, n.hsupport);
      hs = scale * hs;
      r = rad < hs ? hs : rad;  // std::max(radius, support_scale * hsupport)
    }
    const unsigned reach = ~lane_bits8(d2 >= r * r) & mask;
    if (n.leaf) {
      for (unsigned b = reach; b; b &= b - 1) {
        std::vector<int>& o = out[__builtin_ctz(b)];
        if (n.begin < 0) {  // a leaf whose particles this rank does not hold (Octree::kAbsent)
          o.push_back(-1 - i);
          continue;
        }
        for (int j = n.begin; j < n.begin + n.count; ++j) o.push_back(j);
      }
      i = n.next;
    } else if (!reach) {
      i = n.next;
    } else {
      if (reach != mask) {
        stack[sp++] = Frame{n.next, mask};
        mask = reach;
      }
      ++i;
    }
  }
}
