// Octree neighbour search against brute force, on open and periodic, uniform and clustered sets.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "test_setups.hpp"
#include "tree/octree.hpp"
#include "util/simd_level.hpp"

using namespace emden;

namespace {

Particles random_particles(int n, unsigned seed, bool clustered, const Box& box) {
  return emden_test::seeded_particles(n, seed, 0, 1, [&](Particles& p, int i, emden_test::Draws& d) {
    Vec3 x;
    if (clustered && i % 2 == 0) {  // half the points in a tight Gaussian clump
      x = Vec3(0.3 + 0.03 * d.g(), 0.6 + 0.03 * d.g(), 0.5 + 0.03 * d.g());
    } else {
      x = Vec3(d.u(), d.u(), d.u());
    }
    p.pos[i] = box.periodic ? box.wrap(x) : x;
    p.mass[i] = 1.0 / n;
    p.h[i] = 0.02 + 0.08 * d.u();
  });
}

void check_against_brute_force(bool periodic, bool clustered) {
  const Box box = emden_test::unit_box(periodic);
  Particles p = random_particles(3000, 7 + periodic + 2 * clustered, clustered, box);
  Octree tree(8);
  const double zeta = 2.0;
  tree.build(p, box, zeta);
  // IDs survive the Morton reordering.
  std::vector<std::uint64_t> ids(p.id);
  std::sort(ids.begin(), ids.end());
  for (std::size_t i = 0; i < ids.size(); ++i) ASSERT_EQ(ids[i], i + 1);

  std::vector<int> cand;
  int checked = 0;
  for (int leaf : tree.leaves()) {
    const TreeNode& n = tree.nodes()[leaf];
    for (bool symmetric : {false, true}) {
      double r = 0;
      for (int i = n.begin; i < n.begin + n.count; ++i) r = std::max(r, zeta * p.h[i]);
      cand.clear();
      tree.candidates(n.bmin, n.bmax, r, symmetric, cand);
      for (int i = n.begin; i < n.begin + n.count; ++i) {
        std::vector<int> found;
        for (int j : cand) {
          const double d2 = norm2(box.separation(p.pos[i], p.pos[j]));
          const double ri = zeta * p.h[i], rj = zeta * p.h[j];
          const double rr = symmetric ? std::max(ri, rj) : ri;
          if (d2 < rr * rr) found.push_back(j);
        }
        std::vector<int> ref;
        for (std::size_t j = 0; j < p.size(); ++j) {
          const double d2 = norm2(box.separation(p.pos[i], p.pos[j]));
          const double ri = zeta * p.h[i], rj = zeta * p.h[j];
          const double rr = symmetric ? std::max(ri, rj) : ri;
          if (d2 < rr * rr) ref.push_back(static_cast<int>(j));
        }
        std::sort(found.begin(), found.end());
        ASSERT_EQ(found, ref) << "particle " << i << " symmetric=" << symmetric;
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 2 * 3000);
}

}  // namespace

TEST(Tree, NeighboursMatchBruteForceOpenUniform) { check_against_brute_force(false, false); }
TEST(Tree, NeighboursMatchBruteForceOpenClustered) { check_against_brute_force(false, true); }
TEST(Tree, NeighboursMatchBruteForcePeriodicUniform) { check_against_brute_force(true, false); }
TEST(Tree, NeighboursMatchBruteForcePeriodicClustered) { check_against_brute_force(true, true); }

TEST(Tree, NodesCoverContiguousRanges) {
  Box box;
  Particles p = random_particles(1000, 3, true, box);
  Octree tree(10);
  tree.build(p, box, 2.0);
  const auto& nodes = tree.nodes();
  ASSERT_FALSE(nodes.empty());
  EXPECT_EQ(nodes[0].count, 1000);
  int total = 0;
  for (int leaf : tree.leaves()) total += nodes[leaf].count;
  EXPECT_EQ(total, 1000);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].leaf) continue;
    int sum = 0;
    for (int c = static_cast<int>(i) + 1; c < nodes[i].next; c = nodes[c].next) sum += nodes[c].count;
    EXPECT_EQ(sum, nodes[i].count);
  }
  for (std::size_t i = 0; i < p.size(); ++i)  // every particle inside its leaf's box
    for (int leaf : tree.leaves()) {
      const TreeNode& n = nodes[leaf];
      if (static_cast<int>(i) < n.begin || static_cast<int>(i) >= n.begin + n.count) continue;
      for (int k = 0; k < 3; ++k) {
        EXPECT_GE(p.pos[i][k], n.bmin[k]);
        EXPECT_LE(p.pos[i][k], n.bmax[k]);
        EXPECT_LE(std::abs(p.pos[i][k] - n.center[k]), n.half * (1 + 1e-9));
      }
    }
}

TEST(Tree, BatchedCandidateWalkGivesEveryGroupTheListOfItsOwnWalk) {
  // Groups searched 8 (or 1, 5) at a time, one SIMD lane each, against one candidates() call
  // per group: the same lists in the same order, on every SIMD path, open and periodic,
  // uniform and clustered, plain and symmetric (node support radii), with radii that differ
  // from lane to lane (a group box grown to a range of sizes, some beyond the leaves).
  struct LevelGuard {  // the SIMD level back to the default even when an assertion returns
    int saved = simd::level();
    ~LevelGuard() { simd::set_level(saved); }
  } guard;
  int compared = 0;
  for (bool periodic : {false, true}) {
    for (bool clustered : {false, true}) {
      const Box box = emden_test::unit_box(periodic);
      Particles p = random_particles(4000, 21 + periodic + 2 * clustered, clustered, box);
      Octree tree(8, 32);
      tree.build(p, box, 2.0);
      const std::vector<int>& groups = tree.groups();
      std::mt19937_64 rng(5);
      std::uniform_real_distribution<double> U(0.0, 1.0);
      std::vector<double> radius(groups.size());
      for (double& r : radius) r = 0.01 + 0.2 * U(rng) * U(rng);
      for (int level = 0; level <= simd::max_level(); ++level) {
        simd::set_level(level);
        for (double scale : {0.0, 1.0, 1.3}) {  // 0: not symmetric; else the support's scale
          const bool symmetric = scale > 0.0;
          for (int lanes : {1, 5, 8}) {
            for (std::size_t g0 = 0; g0 < groups.size(); g0 += lanes) {
              CandidateBatch b;
              if (symmetric) b.support_scale = scale;
              std::vector<int> out[CandidateBatch::kLanes];
              const std::size_t g1 = std::min(groups.size(), g0 + lanes);
              for (std::size_t g = g0; g < g0 + CandidateBatch::kLanes; ++g) {
                const std::size_t gg = std::min(g, g1 - 1);  // spare lanes: copies, not live
                const TreeNode& n = tree.nodes()[groups[gg]];
                for (int k = 0; k < 3; ++k) b.gmin[k][g - g0] = n.bmin[k], b.gmax[k][g - g0] = n.bmax[k];
                b.radius[g - g0] = radius[gg];
                if (g < g1 && !(lanes == 8 && (g - g0) == 3 && g0 % 16 == 0)) b.live |= 1u << (g - g0);  // (a gap)
              }
              tree.candidates_batch(b, symmetric, out);
              for (std::size_t g = g0; g < g0 + CandidateBatch::kLanes; ++g) {
                if (!(b.live >> (g - g0) & 1u)) {
                  EXPECT_TRUE(out[g - g0].empty());
                  continue;
                }
                const TreeNode& n = tree.nodes()[groups[g]];
                std::vector<int> ref;
                tree.candidates(n.bmin, n.bmax, radius[g], symmetric, ref, symmetric ? scale : 1.0);
                ASSERT_EQ(out[g - g0], ref) << "group " << g << " level " << level << " lanes " << lanes
                                            << " periodic " << periodic << " support scale " << scale;
                ++compared;
              }
            }
          }
        }
      }
    }
  }
  std::printf("  batched candidate walks compared with one walk per group: %d\n", compared);
}
