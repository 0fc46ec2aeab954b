// The distributed particle state on K ranks (Domain::distribute, the halos, the passes of
// Propagator::distributed_forces) against one process in the same program (Domain(Comm())):
// run under mpirun on 1, 2, 3 and 4 ranks by tests/mpi/run_mpi.sh.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "domain/domain.hpp"
#include "gravity/gravity.hpp"
#include "integrate/propagator.hpp"
#include "sph/eos.hpp"
#include "sph/hydro.hpp"
#include "sph/kernel.hpp"

using namespace emden;

namespace {

// N particles, the same on every rank: uniform in a cube, or clustered (a Plummer-like
// sphere with three dense clumps: neighbour supports that differ by 100x).
Particles make_set(int n, bool clustered, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Particles p;
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    Vec3 x;
    if (!clustered) {
      x = Vec3(U(rng), U(rng), U(rng));
    } else {
      const double r = 0.2 / std::sqrt(std::pow(U(rng) * 0.98 + 0.01, -2.0 / 3.0) - 1.0);
      const double c = 2 * U(rng) - 1, ph = 2 * M_PI * U(rng), s = std::sqrt(1 - c * c);
      x = Vec3(r * s * std::cos(ph), r * s * std::sin(ph), r * c);
      if (i % 5 == 0) x = Vec3(0.3 * (i % 3) - 0.3, 0.1, 0.0) + 0.02 * x;  // clumps
    }
    p.pos[i] = x;
    p.vel[i] = Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5);
    p.mass[i] = 1.0 / n;
    p.u[i] = 1.0 + U(rng);
    p.id[i] = static_cast<std::uint64_t>(i);
    p.h[i] = clustered ? 0.05 : 0.1;
    p.alpha[i] = 1.0;
  }
  return p;
}

// This rank's slice of p: unequal sizes (rank r gets a share ~ r + 1), in order.
Particles slice(const Particles& all, const Comm& c) {
  const std::size_t n = all.size();
  const int K = c.size();
  const std::size_t tot = static_cast<std::size_t>(K * (K + 1) / 2);
  std::size_t a = 0;
  for (int r = 0; r < c.rank(); ++r) a += n * (r + 1) / tot;
  const std::size_t b = c.rank() == K - 1 ? n : a + n * (c.rank() + 1) / tot;
  Particles q;
  q.resize(b - a);
  std::vector<const void*> src;
  all.for_each_field([&](const FieldInfo&, const auto& v) { src.push_back(v.data()); });
  std::size_t f = 0;
  q.for_each_field([&](const FieldInfo&, auto& v) {
    using T = typename std::decay_t<decltype(v)>::value_type;
    const T* s = static_cast<const T*>(src[f++]);
    std::copy(s + a, s + b, v.begin());
  });
  return q;
}

// Every field of a and b bit for bit (names the first that differs).
void expect_same_bits(const Particles& a, const Particles& b) {
  ASSERT_EQ(a.size(), b.size());
  std::vector<std::pair<const char*, std::vector<unsigned char>>> fa, fb;
  auto bytes = [](auto& out) {
    return [&out](const FieldInfo& f, const auto& v) {
      std::vector<unsigned char> c(v.size() * sizeof(v[0]));
      if (!c.empty()) std::memcpy(c.data(), v.data(), c.size());
      out.emplace_back(f.name, std::move(c));
    };
  };
  a.for_each_field(bytes(fa));
  b.for_each_field(bytes(fb));
  for (std::size_t k = 0; k < fa.size(); ++k) EXPECT_TRUE(fa[k].second == fb[k].second) << "field " << fa[k].first;
}

struct Physics {
  Kernel kernel{"cubic"};
  EquationOfState eos;
  HydroSettings hs;
  GravitySettings gs;
  Physics() {
    eos.gamma = 5.0 / 3.0;
    hs.hfact = 1.2;
    hs.h_max_iterations = 100;  // (the cube's corner particles start far from their h)
    hs.gravity_grad_h = true;
  }
};

// One process's propagator and the K ranks' (each its own gravity: its buffers), and the
// same particles on a one-process domain (ref) and spread over the ranks (d).
struct OneAndMany {
  Physics ph;
  Hydro hydro{ph.kernel, ph.eos, ph.hs};
  Gravity g1{ph.kernel, ph.gs}, gk{ph.kernel, ph.gs};
  PhaseSeconds t1, tk;
  Propagator one{ph.kernel, ph.eos, hydro, &g1, false, t1};
  Propagator many{ph.kernel, ph.eos, hydro, &gk, false, tk};
  Domain ref{Comm()}, d;
  DensityStats s1, sk;
  OneAndMany(const Particles& all, const Comm& world) {
    ref.particles() = all;
    d.particles() = slice(all, world);
  }
  void forces(double dt_prev) {  // on both
    one.forces(ref, dt_prev, s1);
    many.forces(d, dt_prev, sk);
  }
};

}  // namespace

class Distributed : public ::testing::TestWithParam<bool> {};

TEST_P(Distributed, MigrationKeepsEveryParticleOnceInTheOrderOfOneProcess) {
  const Comm world = Comm::world();
  const Particles all = make_set(3000, GetParam(), 5);
  Domain ref{Comm()};
  ref.particles() = all;
  ref.set_box(Box());
  ref.sync(2.0);
  Domain d;
  d.particles() = slice(all, world);
  d.set_box(Box());
  d.sync(2.0);
  // every ID exactly once
  const Particles got = d.gather_all();
  std::vector<std::uint64_t> ids = got.id;
  std::sort(ids.begin(), ids.end());
  for (std::size_t k = 0; k < ids.size(); ++k) ASSERT_EQ(ids[k], k);
  ASSERT_EQ(d.global_count(), all.size());
  // the pieces, concatenated, are one process's Morton order (every field)
  expect_same_bits(got, ref.particles());
  // and every rank has one process's tree: each node's box and support
  const auto& a = d.tree().nodes();
  const auto& b = ref.tree().nodes();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(std::memcmp(&a[k].bmin, &b[k].bmin, sizeof(Vec3)), 0) << k;
    ASSERT_EQ(std::memcmp(&a[k].bmax, &b[k].bmax, sizeof(Vec3)), 0) << k;
    ASSERT_EQ(a[k].hsupport, b[k].hsupport) << k;
    ASSERT_EQ(a[k].count, b[k].count) << k;
  }
}

TEST_P(Distributed, HaloHoldsEveryNeighbourOfOneProcess) {
  // After the density loop's passes (fetching what its walks met), every neighbour a
  // particle has among all N particles (|x_i - x_j| < s h_i, s the support ratio, by brute
  // force) is held on its rank (own or halo), and after the force loop's passes every neighbour of the
  // symmetric criterion (s max(h_i, h_j)).
  const Comm world = Comm::world();
  Physics ph;
  const Hydro hydro(ph.kernel, ph.eos, ph.hs);
  const Particles all = make_set(2500, GetParam(), 9);
  Domain ref{Comm()};
  ref.particles() = all;
  ref.sync(2.0);
  hydro.density(ref.particles(), ref.tree(), 0.0);
  const Particles& rp = ref.particles();  // converged h, Morton order

  Domain d;
  d.particles() = slice(all, world);
  d.sync(2.0);
  Particles& p = d.particles();
  WorkRange range;
  range.end = d.own();
  DensityStats st = hydro.density(p, d.tree(), 0.0, nullptr, range);
  const std::vector<double> h0(p.h.begin(), p.h.begin() + d.own());
  for (int pass = 0;; ++pass) {
    std::int64_t more = st.incomplete_groups.empty() ? 0 : 1;
    if (world.max(more) == 0) break;
    ASSERT_LT(pass, 8);
    d.fetch_halo(st.absent_nodes, {Field::pos, Field::vel, Field::mass, Field::h, Field::u, Field::id});
    std::vector<unsigned char> mask(d.tree().groups().size(), 0);
    for (int g : st.incomplete_groups) {
      mask[g] = 1;
      const TreeNode& nd = d.tree().nodes()[d.tree().groups()[g]];
      for (int i = nd.begin; i < nd.begin + nd.count; ++i) p.h[i] = all.h[0];  // (as it started)
    }
    WorkRange again = range;
    again.only_groups = mask.data();
    st = hydro.density(p, d.tree(), 0.0, nullptr, again);
  }
  // the density loop's neighbours (|x_i - x_j| < s h_i) are all held
  const std::size_t F = d.global_first();
  const double z = ph.kernel.support();
  auto neighbours = [&](const Particles& q, std::size_t i, const Vec3& x, double hi, bool symmetric) {
    std::vector<std::uint64_t> ids;
    for (std::size_t j = 0; j < q.size(); ++j)
      if (norm(q.pos[j] - x) < z * (symmetric ? std::max(hi, q.h[j]) : hi)) ids.push_back(q.id[j]);
    std::sort(ids.begin(), ids.end());
    (void)i;
    return ids;
  };
  for (std::size_t i = 0; i < d.own(); ++i) {
    ASSERT_EQ(p.id[i], rp.id[F + i]);
    ASSERT_EQ(p.h[i], rp.h[F + i]) << "the density loop's h differs from one process's";
    ASSERT_EQ(neighbours(rp, F + i, p.pos[i], p.h[i], false), neighbours(p, i, p.pos[i], p.h[i], false))
        << "particle " << p.id[i];
  }
  // the force loop's (|x_i - x_j| < s max(h_i, h_j)) after its passes: the supports
  // grew with the new h, and its walks fetch what they meet
  d.update_halo({Field::h, Field::rho, Field::omega, Field::pressure, Field::cs, Field::divv, Field::curlv,
                 Field::zeta, Field::u, Field::alpha});
  d.refit_distributed(z);
  HaloNeeds needs = hydro.forces(p, d.tree(), nullptr, range);
  for (int pass = 0;; ++pass) {
    std::int64_t more = needs.incomplete_groups.empty() ? 0 : 1;
    if (world.max(more) == 0) break;
    ASSERT_LT(pass, 8);
    d.fetch_halo(needs.absent_nodes, {Field::pos, Field::vel, Field::mass, Field::h, Field::u, Field::id, Field::rho,
                                      Field::omega, Field::pressure, Field::cs, Field::divv, Field::curlv, Field::zeta,
                                      Field::alpha});
    std::vector<unsigned char> mask(d.tree().groups().size(), 0);
    for (int g : needs.incomplete_groups) mask[g] = 1;
    WorkRange again = range;
    again.only_groups = mask.data();
    needs = hydro.forces(p, d.tree(), nullptr, again);
  }
  std::size_t checked = 0;
  for (std::size_t i = 0; i < d.own(); ++i) {
    const std::vector<std::uint64_t> want = neighbours(rp, F + i, p.pos[i], p.h[i], true);
    ASSERT_EQ(want, neighbours(p, i, p.pos[i], p.h[i], true)) << "particle " << p.id[i];
    checked += want.size();
  }
  EXPECT_GT(checked, d.own() * 20);
  if (world.size() > 1) {
    EXPECT_GT(d.halo_size(), 0u);
  }
}

TEST_P(Distributed, ForcesOfKRanksAreOneProcessesBitForBit) {
  // One force evaluation (sync, density and h, switch, tree gravity, forces) on K ranks and
  // on one process: every field of every particle bit for bit.
  OneAndMany x(make_set(4000, GetParam(), 13), Comm::world());
  x.forces(0.0);
  EXPECT_EQ(x.s1.iterations, x.sk.iterations);
  EXPECT_EQ(x.s1.neighbours, x.sk.neighbours);
  EXPECT_EQ(x.d.halo_size(), 0u);  // (dropped after the forces)
  expect_same_bits(x.d.gather_all(), x.ref.particles());
  // and a second evaluation on the moved particles (the tree rebuilt, particles migrated)
  for (Domain* dom : {&x.ref, &x.d}) {
    Particles& q = dom->particles();
    for (std::size_t i = 0; i < q.size(); ++i) q.pos[i] += 0.01 * q.vel[i];
  }
  x.forces(0.01);
  expect_same_bits(x.d.gather_all(), x.ref.particles());
}

TEST_P(Distributed, RebalancingKeepsTheTreeAndTheResults) {
  // Unequal work between rebuilds re-cuts the pieces over the same tree: the particles move
  // between ranks, every node stays one process's, and the next force evaluation too.
  const Comm world = Comm::world();
  OneAndMany x(make_set(3000, GetParam(), 21), world);
  x.forces(0.0);
  Domain& d = x.d;
  const std::vector<std::size_t> before = d.pieces();
  // measured costs that make rank 0's particles 5x dearer, and unequal work
  d.cost().resize(d.own(), 0.0);
  for (std::size_t i = 0; i < d.own(); ++i) d.cost()[i] = world.rank() == 0 ? 5.0 : 1.0;
  bool moved = false;
  for (int s = 0; s < Domain::kBalanceSteps; ++s) {
    d.add_work(world.rank() == 0 ? 5.0 : 1.0);
    moved = d.rebalance_if_needed(2.0) || moved;
  }
  EXPECT_EQ(moved, world.size() > 1);
  if (world.size() > 1) {
    EXPECT_EQ(d.rebalances(), 1);
    EXPECT_NE(d.pieces(), before);
    EXPECT_LT(d.pieces()[1], before[1]);  // rank 0's piece shrank
  }
  const auto& a = d.tree().nodes();
  const auto& b = x.ref.tree().nodes();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(std::memcmp(&a[k].bmin, &b[k].bmin, sizeof(Vec3)), 0) << k;
    ASSERT_EQ(a[k].hsupport, b[k].hsupport) << k;
  }
  expect_same_bits(d.gather_all(), x.ref.particles());
  // and the next evaluation (a rebuild) on both
  x.forces(0.01);
  expect_same_bits(d.gather_all(), x.ref.particles());
}

INSTANTIATE_TEST_SUITE_P(Sets, Distributed, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "clustered" : "uniform"; });

// gtest under MPI: every rank runs every test (their collectives in step); the exit status
// is 1 on every rank if any rank failed.
int main(int argc, char** argv) {
  Comm::init(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  const Comm world = Comm::world();
  // (the other ranks print only their failures, tagged with the rank)
  struct FailurePrinter : ::testing::EmptyTestEventListener {
    int rank;
    explicit FailurePrinter(int r) : rank(r) {}
    void OnTestPartResult(const ::testing::TestPartResult& r) override {
      if (r.failed())
        std::fprintf(stderr, "rank %d: %s:%d: failure\n%s\n", rank, r.file_name() ? r.file_name() : "?", r.line_number(),
                     r.summary());
    }
  };
  if (!world.root()) {
    auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
    listeners.Append(new FailurePrinter(world.rank()));
  }
  std::int64_t failed = RUN_ALL_TESTS() != 0;
  failed = world.max(failed);
  if (world.root()) std::printf("mpi unit tests on %d ranks: %s\n", world.size(), failed ? "FAILED" : "passed");
  Comm::finalize();
  return failed ? 1 : 0;
}
