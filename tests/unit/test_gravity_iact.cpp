// The softened gravity pair (gravity/gravity_iact.hpp): V = double gives the bits of the
// pair written directly with Kernel::force_pot, and every vector width the bits of double,
// lane by lane, for every kernel.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>

#include "gravity/gravity.hpp"
#include "sph/kernel.hpp"
#include "util/simd_level.hpp"

using namespace emden;

namespace {

constexpr int kSoftPairs = 256;  // a multiple of every vector width

struct SoftPairSet {
  double r2[kSoftPairs], hi[kSoftPairs], hinvi[kSoftPairs], hj[kSoftPairs], hinvj[kSoftPairs];
};

// The kernel's softened force and potential as Gravity lays them out.
gravity_detail::SoftKernel soft_kernel(const Kernel& kernel) { return gravity_detail::soft_kernel_of(kernel); }

// Pairs inside and beyond each softening length, equal and different lengths, and at the
// support's edge (r = support h, where q = r (1/h) may round to either side).
SoftPairSet random_soft_pairs(const Kernel& K, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  SoftPairSet s;
  for (int k = 0; k < kSoftPairs; ++k) {
    s.hi[k] = 0.1 + U(rng);
    s.hj[k] = k % 4 == 0 ? s.hi[k] : 0.1 + U(rng);
    const double r = k % 16 == 1 ? K.support() * s.hi[k] : 1.2 * K.support() * U(rng) * std::max(s.hi[k], s.hj[k]);
    s.r2[k] = k % 32 == 5 ? 1e-30 : r * r;
    if (s.r2[k] == 0.0) s.r2[k] = 1e-20;
    s.hinvi[k] = 1.0 / s.hi[k];
    s.hinvj[k] = 1.0 / s.hj[k];
  }
  return s;
}

// The pair as written directly with Kernel::force_pot.
void direct_pair(const Kernel& K, double r2, double hi, double hj, double& f, double& ph) {
  const double r = std::sqrt(r2), rinv = 1.0 / r;
  auto one = [&](double h, double& fo, double& po) {
    if (r >= K.support() * h) {
      fo = rinv * rinv * rinv;
      po = rinv;
    } else {
      const double hinv = 1.0 / h, q = r * hinv;
      K.force_pot(q, fo, po);
      fo *= hinv * hinv * rinv;
      po *= hinv;
    }
  };
  double fi, pi, fj, pj;
  one(hi, fi, pi);
  one(hj, fj, pj);
  f = hj == hi ? fi : 0.5 * (fi + fj);
  ph = hj == hi ? pi : 0.5 * (pi + pj);
}

}  // namespace

namespace giact_base {
#define EMDEN_SIMD_MAX 2
#include "util/simd_vec.inc"
#include "gravity/gravity_iact.hpp"
#include "gravity_iact_lanes.inc"
#undef EMDEN_SIMD_MAX
}  // namespace giact_base
#if EMDEN_MULTI_ISA
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace giact_avx2 {
#define EMDEN_SIMD_MAX 4
#include "util/simd_vec.inc"
#include "gravity/gravity_iact.hpp"
#include "gravity_iact_lanes.inc"
#undef EMDEN_SIMD_MAX
void eval_vd4(const gravity_detail::SoftKernel& K, const SoftPairSet& s, double* f, double* ph) {
  eval_soft_pairs<vd4>(K, s, f, ph);
}
}  // namespace giact_avx2
#pragma GCC pop_options
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
namespace giact_avx512 {
#define EMDEN_SIMD_MAX 8
#include "util/simd_vec.inc"
#include "gravity/gravity_iact.hpp"
#include "gravity_iact_lanes.inc"
#undef EMDEN_SIMD_MAX
void eval_vd8(const gravity_detail::SoftKernel& K, const SoftPairSet& s, double* f, double* ph) {
  eval_soft_pairs<vd8>(K, s, f, ph);
}
}  // namespace giact_avx512
#pragma GCC pop_options
#endif

namespace {
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
}  // namespace

TEST(GravityPair, DoubleAndEveryVectorWidthGiveTheBitsOfTheDirectPair) {
  for (const std::string& name : Kernel::names()) {
    const Kernel K(name);
    const gravity_detail::SoftKernel sk = soft_kernel(K);
    const SoftPairSet s = random_soft_pairs(K, 7);
    double f[kSoftPairs], ph[kSoftPairs], fv[kSoftPairs], pv[kSoftPairs];
    int softened = 0;
    for (int k = 0; k < kSoftPairs; ++k) {
      double fr, pr;
      direct_pair(K, s.r2[k], s.hi[k], s.hj[k], fr, pr);
      giact_base::gravity_iact::soft_pair(sk, s.r2[k], s.hi[k], s.hinvi[k], s.hj[k], s.hinvj[k], f[k], ph[k]);
      EXPECT_TRUE(same_bits(f[k], fr) && same_bits(ph[k], pr)) << name << " pair " << k;
      softened += std::sqrt(s.r2[k]) < K.support() * std::max(s.hi[k], s.hj[k]);
    }
    EXPECT_GT(softened, kSoftPairs / 2);  // (most pairs softened on at least one length)
    auto expect_same = [&](const char* what) {
      for (int k = 0; k < kSoftPairs; ++k)
        EXPECT_TRUE(same_bits(f[k], fv[k]) && same_bits(ph[k], pv[k])) << name << " " << what << " pair " << k;
    };
    giact_base::eval_soft_pairs<giact_base::vd2>(sk, s, fv, pv);
    expect_same("vd2");
#if EMDEN_MULTI_ISA
    if (simd::max_level() >= 1) {
      giact_avx2::eval_vd4(sk, s, fv, pv);
      expect_same("vd4");
    }
    if (simd::max_level() >= 2) {
      giact_avx512::eval_vd8(sk, s, fv, pv);
      expect_same("vd8");
    }
#endif
  }
}
