// The tree walk's softened pairs (queued, SIMD kernel evaluation), its subblock split of
// the possibly-softened leaves, and the tree's radix-sorted Morton order.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "gravity/gravity.hpp"
#include "util/simd_level.hpp"

using namespace emden;

namespace {

// A dense core in a wide halo: h from 1e-3 to ~0.3, so softening radii differ by orders of
// magnitude between neighbouring nodes, and the core groups queue hundreds of softened
// pairs per block (more than the queue holds: it is flushed mid-list).
Particles core_halo(int n, double hscale, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  Particles p;
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    const bool core = i % 3 != 0;
    const double r = core ? 0.02 * std::pow(U(rng), 1.0 / 3.0) : 0.05 + 0.95 * U(rng);
    Vec3 d(G(rng), G(rng), G(rng));
    p.pos[i] = d * (r / norm(d));
    p.mass[i] = (1.0 + U(rng)) / n;
    p.id[i] = i + 1;
    p.h[i] = hscale * (core ? 0.004 : 0.02 + 0.3 * r);
  }
  return p;
}

double max_rel_error(const Particles& a, const Particles& ref) {
  double e = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    e = std::max(e, norm(a.acc_grav[i] - ref.acc_grav[i]) / norm(ref.acc_grav[i]));
  return e;
}

}  // namespace

// With theta tiny every node is opened, so the tree sums every pair particle by particle:
// the SIMD softened-pair evaluation must then equal the scalar direct sum (up to summation
// order) for every kernel, inside and across its segments, and for fixed softening.
TEST(GravityWalk, SoftenedPairsMatchDirectSumForEveryKernel) {
  for (const std::string& name : Kernel::names()) {
    const Kernel K(name);
    for (double fixed : {0.0, 0.05}) {
      Particles base = core_halo(1500, 3.0, 5);
      Octree tree;
      tree.build(base, Box{}, K.support());
      GravitySettings s;
      s.theta = 1e-3;
      s.softening = fixed;
      Gravity grav(K, s);
      Particles p = base, ref = base;
      grav.compute(p, tree);
      grav.compute_direct(ref);
      EXPECT_LT(max_rel_error(p, ref), 1e-11) << name << " softening " << fixed;
      double pe = 0;
      for (std::size_t i = 0; i < p.size(); ++i)
        pe = std::max(pe, std::abs(p.potential[i] - ref.potential[i]) / std::abs(ref.potential[i]));
      EXPECT_LT(pe, 1e-11) << name << " softening " << fixed;
    }
  }
}

// The default tree on the same strongly varying softening stays close to direct summation.
TEST(GravityWalk, CoreHaloTreeMatchesDirect) {
  const Kernel K("cubic");
  Particles base = core_halo(6000, 1.0, 7);
  Octree tree;
  tree.build(base, Box{}, K.support());
  Gravity grav(K, GravitySettings{});
  Particles p = base, ref = base;
  grav.compute(p, tree);
  grav.compute_direct(ref);
  EXPECT_LT(max_rel_error(p, ref), 2e-3);
}

// Thread counts and SIMD paths give the same bits on the core-halo set (above the serial
// threshold, many flushes of the softened-pair queue, subblock splits of every kind).
TEST(GravityWalk, CoreHaloBitwiseForThreadsAndSimdPaths) {
  const Kernel K("cubic");
  Particles base = core_halo(6000, 1.5, 11);
  Octree tree;
  tree.build(base, Box{}, K.support());
  const int saved_threads = omp_get_max_threads();
  const int saved_level = simd::level();
  std::vector<Particles> out;
  for (int level = 0; level <= simd::max_level(); ++level) {
    for (int threads : {1, 2}) {
      simd::set_level(level);
      omp_set_num_threads(threads);
      Particles p = base;
      Gravity(K, GravitySettings{}).compute(p, tree);
      out.push_back(p);
    }
  }
  omp_set_num_threads(saved_threads);
  simd::set_level(saved_level);
  for (std::size_t k = 1; k < out.size(); ++k) {
    EXPECT_EQ(0, std::memcmp(out[0].acc_grav.data(), out[k].acc_grav.data(), base.size() * sizeof(Vec3))) << k;
    EXPECT_EQ(0, std::memcmp(out[0].potential.data(), out[k].potential.data(), base.size() * sizeof(double))) << k;
  }
}

// The radix sort is stable: coincident particles (equal keys) keep their relative order,
// and a second build on sorted particles changes nothing.
TEST(GravityWalk, TreeOrderIsStableAndIdempotent) {
  Particles p;
  const int n = 5000;
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    const int site = i % 700;  // 700 distinct points, ~7 particles on each
    std::mt19937_64 r(site);
    std::uniform_real_distribution<double> V(0.0, 1.0);
    p.pos[i] = Vec3(V(r), V(r), V(r));
    p.id[i] = i + 1;
    p.mass[i] = 1.0 / n;
    p.h[i] = 0.05;
  }
  Octree tree;
  tree.build(p, Box{}, 2.0);
  for (int i = 1; i < n; ++i) {
    if (p.pos[i].x == p.pos[i - 1].x && p.pos[i].y == p.pos[i - 1].y && p.pos[i].z == p.pos[i - 1].z) {
      ASSERT_LT(p.id[i - 1], p.id[i]) << i;
    }
  }
  std::vector<std::size_t> order;
  Particles q = p;
  tree.build(q, Box{}, 2.0, &order);
  EXPECT_TRUE(order.empty());
  EXPECT_EQ(0, std::memcmp(p.id.data(), q.id.data(), n * sizeof(std::uint64_t)));
}
