// Gravity application loops, included by gravity.cpp once per instruction set, each time
// inside its own namespace and (for AVX2 / AVX-512) a `#pragma GCC target` region.  No
// system headers are included here: everything the loops use (util/simd_vec.inc, the
// softened pair of gravity/gravity_iact.hpp) is compiled for the region's target.
//
// Requires from the includer: structs Targets, SoftPairs, SoftContext, SoftKernel, WalkBatch,
// SoftLeaves, Vec3,
// soft_pair_push, soft_pairs_accumulate, push_range, kMinMultipole, and
// EMDEN_SIMD_MAX = the widest vector in doubles (2, 4 or 8) that the region may use.
//
// Each target is one SIMD lane and accumulates over the sources in list order with the same
// IEEE operations as a scalar loop would (no reassociation; no implicit FMA: the includer
// compiles every copy with -ffp-contract=off, and the octupole loop's explicit vfma is one
// correctly rounded operation on every path), so the results are bitwise identical for every
// vector width and instruction set.

#include "util/simd_vec.inc"
#include "gravity/gravity_iact.hpp"

// Newtonian particle ranges [r[2k], r[2k+1]): a += m d / r^3, pot += m / r (d = x_j - x_t).
template <class V>
inline void newton_block(const double* __restrict pos, const double* __restrict mass, const int* ranges, int nr,
                         Targets& T, int t) {
  const V x0 = vload<V>(T.x + t), y0 = vload<V>(T.y + t), z0 = vload<V>(T.z + t);
  const V one = vset<V>(1.0);
  V ax = vset<V>(0.0), ay = ax, az = ax, pot = ax;
  for (int r = 0; r < nr; ++r) {
    const int end = ranges[2 * r + 1];
    for (int j = ranges[2 * r]; j < end; ++j) {
      const V dx = vset<V>(pos[3 * j]) - x0;
      const V dy = vset<V>(pos[3 * j + 1]) - y0;
      const V dz = vset<V>(pos[3 * j + 2]) - z0;
      const V rinv = one / vsqrt(dx * dx + dy * dy + dz * dz);
      const V mr = vset<V>(mass[j]) * rinv;
      const V mr3 = mr * rinv * rinv;
      ax += mr3 * dx;
      ay += mr3 * dy;
      az += mr3 * dz;
      pot += mr;
    }
  }
  vadd_store(T.ax + t, ax);
  vadd_store(T.ay + t, ay);
  vadd_store(T.az + t, az);
  vadd_store(T.pot + t, pot);
}

// Pair force factor and potential of queued pairs k .. k+W-1 (gravity_iact::soft_pair;
// coincident pairs are redone by soft_pairs_accumulate).
template <class V>
inline void soft_eval_block(const SoftKernel& K, SoftPairs& S, int k) {
  V f, ph;
  gravity_iact::soft_pair(K, vload<V>(S.r2 + k), vload<V>(S.hi + k), vload<V>(S.hinvi + k), vload<V>(S.hj + k),
                          vload<V>(S.hinvj + k), f, ph);
  __builtin_memcpy(S.f + k, &f, sizeof f);
  __builtin_memcpy(S.ph + k, &ph, sizeof ph);
}

// Evaluates the queued softened pairs with the widest vector and accumulates them.
inline void soft_flush(const SoftContext& c, Targets& T) {
  SoftPairs& S = T.sp;
  if (S.n == 0) return;
  for (int k = S.n; k < S.n + 8; ++k) {  // harmless padding
    S.r2[k] = S.hi[k] = S.hinvi[k] = S.hj[k] = S.hinvj[k] = 1.0;
  }
#if EMDEN_SIMD_MAX >= 8
  for (int k = 0; k < S.n; k += 8) soft_eval_block<vd8>(*c.sk, S, k);
#elif EMDEN_SIMD_MAX >= 4
  for (int k = 0; k < S.n; k += 4) soft_eval_block<vd4>(*c.sk, S, k);
#else
  for (int k = 0; k < S.n; k += 2) soft_eval_block<vd2>(*c.sk, S, k);
#endif
  soft_pairs_accumulate(c, T);
}

// Possibly softened particle ranges.  The pairs beyond both softening radii,
// r >= support max(eps_t, eps_j) with r > 0, are summed here as Newtonian; each other pair
// (inside a softening radius, or the target itself) is queued (soft_pair_push) for the
// SIMD kernel evaluation and accumulated separately, so each target's far and softened
// sums both run in list order.
template <class V>
inline void soft_block(const SoftContext& c, const int* ranges, int nr, Targets& T, int t, int t1) {
  const V x0 = vload<V>(T.x + t), y0 = vload<V>(T.y + t), z0 = vload<V>(T.z + t);
  const V rs0 = vset<V>(c.support) * vload<V>(T.h + t);
  const V rs0sq = rs0 * rs0;
  const V one = vset<V>(1.0), zero = vset<V>(0.0);
  const int lanes = t1 - t;  // targets of this call in this block (the rest: padding or others)
  const unsigned all = (1u << (sizeof(V) / sizeof(double))) - 1;
  const double* __restrict pos = c.pos;
  const double* __restrict mass = c.mass;
  const double* __restrict eps = c.eps;
  const double support = c.support;
  V ax = zero, ay = zero, az = zero, pot = zero;
  for (int r = 0; r < nr; ++r) {
    const int end = ranges[2 * r + 1];
    for (int j = ranges[2 * r]; j < end; ++j) {
      const V dx = vset<V>(pos[3 * j]) - x0;
      const V dy = vset<V>(pos[3 * j + 1]) - y0;
      const V dz = vset<V>(pos[3 * j + 2]) - z0;
      const V r2 = dx * dx + dy * dy + dz * dz;
      const double rsj = support * eps[j];
      const V rsj2 = vset<V>(rsj * rsj);  // (support eps_j)^2, as the walk's radii
      const V rs2 = rs0sq > rsj2 ? rs0sq : rsj2;  // = max(rs0, support eps_j)^2
      const auto far = (r2 >= rs2) & (r2 > zero);
      unsigned bits = ~mask_bits(far, static_cast<V*>(nullptr)) & all;
      // Inside lanes get rinv = 0: they add (+-)0 here and go to the queue.
      const V rinv = far ? one / vsqrt(r2) : zero;
      const V mr = vset<V>(mass[j]) * rinv;
      const V mr3 = mr * rinv * rinv;
      ax += mr3 * dx;
      ay += mr3 * dy;
      az += mr3 * dz;
      pot += mr;
      while (bits) {
        const int l = __builtin_ctz(bits);
        bits &= bits - 1;
        if (l < lanes) {
          soft_pair_push(c, T, t + l, j);
          if (T.sp.n == SoftPairs::kCap) soft_flush(c, T);
        }
      }
    }
  }
  vadd_store(T.ax + t, ax);
  vadd_store(T.ay + t, ay);
  vadd_store(T.az + t, az);
  vadd_store(T.pot + t, pot);
}

// Multipole nodes at mom + stride * index: com[3], m, the traceless quadrupole q[6]
// (xx, xy, xz, yy, yz, zz) and, in octupole_block, the traceless octupole O[10] (xxx, xxy,
// xxz, xyy, xyz, xzz, yyy, yyz, yzz, zzz); d = com - x_t, u = d.Q.d / r^5, P_a = O_abc d_b d_c,
// w = d.P / r^7:
//   phi = -m/r - 1/2 u + 5/2 w,
//   a   = (m/r^3 + 5/2 u / r^2 - 35/2 w / r^2) d - Q.d / r^5 + 15/2 P / r^7
// (the terms of 1/|r - s| expanded about the COM; O traceless, so only O_abc r_a r_b r_c
// survives the contraction with the third derivatives of 1/r).
//
// Quadrupole nodes (gravity.multipole_order = 2), separate multiplies and adds: the
// arithmetic of the runs stored in tests/reference/global_steps.
template <class V>
inline void multipole_block(const double* __restrict mom, int stride, const int* idx, int nn, Targets& T, int t) {
  const V x0 = vload<V>(T.x + t), y0 = vload<V>(T.y + t), z0 = vload<V>(T.z + t);
  const V one = vset<V>(1.0), half = vset<V>(0.5), five_half = vset<V>(2.5);
  V ax = vset<V>(0.0), ay = ax, az = ax, pot = ax;
  for (int k = 0; k < nn; ++k) {
    const double* c = mom + static_cast<long>(stride) * idx[k];
    const V dx = vset<V>(c[0]) - x0, dy = vset<V>(c[1]) - y0, dz = vset<V>(c[2]) - z0;
    const V m = vset<V>(c[3]);
    const V rinv = one / vsqrt(dx * dx + dy * dy + dz * dz);
    const V rinv2 = rinv * rinv;
    const V rinv5 = rinv2 * rinv2 * rinv;
    const V qx = vset<V>(c[4]) * dx + vset<V>(c[5]) * dy + vset<V>(c[6]) * dz;
    const V qy = vset<V>(c[5]) * dx + vset<V>(c[7]) * dy + vset<V>(c[8]) * dz;
    const V qz = vset<V>(c[6]) * dx + vset<V>(c[8]) * dy + vset<V>(c[9]) * dz;
    const V u = (dx * qx + dy * qy + dz * qz) * rinv5;  // d.Q.d / r^5
    const V mr = m * rinv;
    const V rad = mr + five_half * u;  // times rinv2: the radial factor
    const V phi = mr + half * u;
    const V radial = rad * rinv2;
    ax += radial * dx - qx * rinv5;
    ay += radial * dy - qy * rinv5;
    az += radial * dz - qz * rinv5;
    pot += phi;
  }
  vadd_store(T.ax + t, ax);
  vadd_store(T.ay + t, ay);
  vadd_store(T.az + t, az);
  vadd_store(T.pot + t, pot);
}

// Octupole nodes (the default), the same terms with fused multiply-adds (vfma): 38 of the
// 106 multiplies and adds fuse, ~8% less gravity time on the collapsed Evrard sphere.
template <class V>
inline void octupole_block(const double* __restrict mom, int stride, const int* idx, int nn, Targets& T, int t) {
  const V x0 = vload<V>(T.x + t), y0 = vload<V>(T.y + t), z0 = vload<V>(T.z + t);
  const V one = vset<V>(1.0), half = vset<V>(0.5), five_half = vset<V>(2.5), m_five_half = vset<V>(-2.5);
  const V c15_2 = vset<V>(7.5), m_c35_2 = vset<V>(-17.5);
  V ax = vset<V>(0.0), ay = ax, az = ax, pot = ax;
  for (int k = 0; k < nn; ++k) {
    const double* c = mom + static_cast<long>(stride) * idx[k];
    const V dx = vset<V>(c[0]) - x0, dy = vset<V>(c[1]) - y0, dz = vset<V>(c[2]) - z0;
    const V m = vset<V>(c[3]);
    const V rinv = one / vsqrt(vfma(dz, dz, vfma(dy, dy, dx * dx)));
    const V rinv2 = rinv * rinv;
    const V rinv5 = rinv2 * rinv2 * rinv;
    const V qx = vfma(vset<V>(c[6]), dz, vfma(vset<V>(c[5]), dy, vset<V>(c[4]) * dx));
    const V qy = vfma(vset<V>(c[8]), dz, vfma(vset<V>(c[7]), dy, vset<V>(c[5]) * dx));
    const V qz = vfma(vset<V>(c[9]), dz, vfma(vset<V>(c[8]), dy, vset<V>(c[6]) * dx));
    const V u = vfma(dz, qz, vfma(dy, qy, dx * qx)) * rinv5;  // d.Q.d / r^5
    const V mr = m * rinv;
    // P with the trace conditions O_xzz = -O_xxx - O_xyy, O_yzz = -O_xxy - O_yyy,
    // O_zzz = -O_xxz - O_yyz folded in (5 terms per component instead of 6).
    const V zz = dz * dz;
    const V xmz = vfma(dx, dx, -zz), ymz = vfma(dy, dy, -zz);
    const V dx2 = dx + dx, dy2 = dy + dy;
    const V xy2 = dx2 * dy, xz2 = dx2 * dz, yz2 = dy2 * dz;
    const double* o = c + 10;
    const V px = vfma(vset<V>(o[4]), yz2,
                      vfma(vset<V>(o[2]), xz2, vfma(vset<V>(o[1]), xy2, vfma(vset<V>(o[3]), ymz, vset<V>(o[0]) * xmz))));
    const V py = vfma(vset<V>(o[7]), yz2,
                      vfma(vset<V>(o[4]), xz2, vfma(vset<V>(o[3]), xy2, vfma(vset<V>(o[6]), ymz, vset<V>(o[1]) * xmz))));
    const V pz = vfma(vset<V>(o[8]), yz2,
                      vfma(vset<V>(o[5]), xz2, vfma(vset<V>(o[4]), xy2, vfma(vset<V>(o[7]), ymz, vset<V>(o[2]) * xmz))));
    const V rinv7 = rinv5 * rinv2;
    const V w = vfma(dz, pz, vfma(dy, py, dx * px)) * rinv7;  // O:ddd / r^7
    const V p7 = c15_2 * rinv7;
    const V rad = vfma(m_c35_2, w, vfma(five_half, u, mr));  // times rinv2: the radial factor
    const V phi = vfma(m_five_half, w, vfma(half, u, mr));
    const V radial = rad * rinv2;
    ax += vfma(p7, px, vfma(radial, dx, -(qx * rinv5)));  // (one add on the loop-carried chain)
    ay += vfma(p7, py, vfma(radial, dy, -(qy * rinv5)));
    az += vfma(p7, pz, vfma(radial, dz, -(qz * rinv5)));
    pot += phi;
  }
  vadd_store(T.ax + t, ax);
  vadd_store(T.ay + t, ay);
  vadd_store(T.az + t, az);
  vadd_store(T.pot + t, pot);
}

// ---- The tree walk of up to 8 target groups at once, one lane per group.
//
// Neighbouring groups open nearly the same nodes, so one depth-first pass serves them all:
// at each node every lane still inside the subtree evaluates its group's test (Gravity::
// compute's scalar criteria, the same IEEE operations in the same order, so each lane's
// outcome is bitwise the scalar walk's), appends the node to its lists as that walk would,
// and the pass descends with the lanes that open it (a stack restores the others at the
// subtree's end).  Each group's lists are therefore exactly, and in the same order, those of
// its own walk; the tests cost one vector evaluation per node instead of one per group.
__attribute__((noinline)) void walk_batch(const gravity_detail::WalkNode* walk, int nnodes, const WalkBatch& B,
                                          double theta2, gravity_detail::Lists* L) {
  static_assert(WalkBatch::kLanes == 8, "one 8-lane vector per batch");
  using gravity_detail::WalkNode;
  vd8l gmin[3], gmax[3], grs, rb, th2, zero;
  for (int k = 0; k < 3; ++k) {
    __builtin_memcpy(&gmin[k], B.gmin[k], sizeof(vd8l));
    __builtin_memcpy(&gmax[k], B.gmax[k], sizeof(vd8l));
  }
  __builtin_memcpy(&grs, B.grs, sizeof grs);
  __builtin_memcpy(&rb, B.rel_bound, sizeof rb);
  vd8l use_rel_v;
  __builtin_memcpy(&use_rel_v, B.use_rel, sizeof use_rel_v);
  splat8(th2, theta2);
  splat8(zero, 0.0);
  const vm8l use_rel = use_rel_v != zero;
  struct Frame {
    int end;
    unsigned mask;
  };
  Frame stack[64];  // one frame per level at most (keys of 63 bits: 21 levels)
  int sp = 0;
  unsigned mask = B.live;
  int i = 0;
  while (i < nnodes) {
    while (sp > 0 && i >= stack[sp - 1].end) mask = stack[--sp].mask;
    const WalkNode& nd = walk[i];
    if (nd.flags & WalkNode::kMassless) {  // contributes nothing
      i = nd.next;
      continue;
    }
    // box_box_d2(group, node) and point_box_d2(node com, group), lane by lane
    vd8l db2 = zero, d2 = zero;
    for (int k = 0; k < 3; ++k) {
      vd8l bl, bh, c;
      splat8(bl, nd.bmin[k]);
      splat8(bh, nd.bmax[k]);
      splat8(c, nd.com[k]);
      const vd8l a = bl - gmax[k], b = gmin[k] - bh;
      const vd8l m1 = a < b ? b : a;         // std::max(a, b)
      const vd8l g = zero < m1 ? m1 : zero;  // std::max(0.0, m1)
      db2 = db2 + g * g;
      const vd8l a2 = gmin[k] - c, b2 = c - gmax[k];
      const vd8l m2 = a2 < b2 ? b2 : a2;
      const vd8l g2 = zero < m2 ? m2 : zero;
      d2 = d2 + g2 * g2;
    }
    vd8l rsn, l2, gml2;
    splat8(rsn, nd.rsoft);
    splat8(l2, nd.l2);
    splat8(gml2, nd.gml2);
    const vd8l rs = grs < rsn ? rsn : grs;  // std::max(grs, rsoft)
    const vm8l newt_m = (db2 > zero) & (db2 >= rs * rs);
    const vm8l acc_m = use_rel ? (gml2 <= rb * d2 * d2) : (l2 < th2 * d2);
    const unsigned newt = lane_bits8(newt_m) & mask;
    const unsigned acc = lane_bits8(acc_m);
    const bool leaf = nd.flags & WalkNode::kLeaf;
    const unsigned as_node = nd.count > kMinMultipole ? newt & acc : 0u;
    const unsigned as_newton = newt & ~as_node & (leaf ? ~0u : acc);
    const unsigned as_soft = leaf ? mask & ~newt : 0u;
    const unsigned open = mask & ~(as_node | as_newton | as_soft);
    for (unsigned b = as_node; b; b &= b - 1) L[__builtin_ctz(b)].nodes.push_back(i);
    if (nd.begin < 0) {  // (Octree::kAbsent: a node whose particles this rank does not hold as one range)
      for (unsigned b = as_newton; b; b &= b - 1) push_absent(walk, i, L[__builtin_ctz(b)]);
      for (unsigned b = as_soft; b; b &= b - 1) L[__builtin_ctz(b)].absent.push_back(i);
    } else {
      for (unsigned b = as_newton; b; b &= b - 1) push_range(L[__builtin_ctz(b)].newton, nd.begin, nd.begin + nd.count);
      for (unsigned b = as_soft; b; b &= b - 1) L[__builtin_ctz(b)].soft_leaves.push_back(i);
    }
    if (!open) {
      i = nd.next;
    } else {
      if (open != mask) {
        stack[sp++] = Frame{nd.next, mask};
        mask = open;
      }
      ++i;
    }
  }
}

// Cover targets [t, n) with blocks: full blocks of the widest vector, then the narrowest
// vector that holds the rest (lanes past T.n are padding, copies of the last target, and
// are discarded).  A block costs about the same per source whatever its width, so fewer
// blocks win.  With t a multiple of 8 and n - t <= 8 every block lies inside [t, t + 8),
// whatever the vector width (the subblocks of compute).
template <class Block>
inline void cover(int t, int n, Block block) {
  while (t < n) {
#if EMDEN_SIMD_MAX >= 8
    if (n - t > 4) {
      block(vd8{}, t);
      t += 8;
      continue;
    }
#endif
#if EMDEN_SIMD_MAX >= 4
    if (n - t > 2) {
      block(vd4{}, t);
      t += 4;
      continue;
    }
#endif
    block(vd2{}, t);
    t += 2;
  }
}

// Which possibly softened leaves are Newtonian for every target of a subblock with box
// [smin, smax] and largest softening radius srs (Gravity::compute): L.newton[k] = 1 when the
// box distance d2 > 0 and d2 >= max(srs, rsoft_k)^2.  The operations of box_box_d2 and of
// the std::max calls, in their order, lane by lane, so the answer is the scalar test's.
void classify_leaves(SoftLeaves& L, const Vec3& smin, const Vec3& smax, double srs) {
#if EMDEN_SIMD_MAX >= 8
  using V = vd8;
#elif EMDEN_SIMD_MAX >= 4
  using V = vd4;
#else
  using V = vd2;
#endif
  constexpr int W = sizeof(V) / sizeof(double);
  V* const tag = nullptr;
  const V zero = vset<V>(0.0), rs0 = vset<V>(srs);
  V amin[3], amax[3];
  for (int a = 0; a < 3; ++a) amin[a] = vset<V>(smin[a]), amax[a] = vset<V>(smax[a]);
  for (int k = 0; k < L.n; k += W) {
    V d2 = zero;
    for (int a = 0; a < 3; ++a) {
      const V x = vload<V>(&L.lo[a][k]) - amax[a], y = amin[a] - vload<V>(&L.hi[a][k]);
      const V m = x < y ? y : x;        // std::max(bmin - amax, amin - bmax)
      const V g = zero < m ? m : zero;  // std::max(0.0, .)
      d2 = d2 + g * g;
    }
    const V rk = vload<V>(&L.rsoft[k]);
    const V rs = rs0 < rk ? rk : rs0;  // std::max(srs, rsoft)
    const unsigned bits = mask_bits((d2 > zero) & (d2 >= rs * rs), tag);
    for (int l = 0; l < W; ++l) L.newton[k + l] = static_cast<unsigned char>((bits >> l) & 1u);
  }
}

void newton(const double* pos, const double* mass, const int* ranges, int nr, Targets& T, int t0, int t1) {
  cover(t0, t1, [&](auto v, int t) { newton_block<decltype(v)>(pos, mass, ranges, nr, T, t); });
}

void soft(const SoftContext& c, const int* ranges, int nr, Targets& T, int t0, int t1) {
  cover(t0, t1, [&](auto v, int t) { soft_block<decltype(v)>(c, ranges, nr, T, t, t1); });
  soft_flush(c, T);
}

void multipoles(const double* mom, int stride, const int* idx, int nn, Targets& T) {
  cover(0, T.n, [&](auto v, int t) { multipole_block<decltype(v)>(mom, stride, idx, nn, T, t); });
}

void octupoles(const double* mom, int stride, const int* idx, int nn, Targets& T) {
  cover(0, T.n, [&](auto v, int t) { octupole_block<decltype(v)>(mom, stride, idx, nn, T, t); });
}
