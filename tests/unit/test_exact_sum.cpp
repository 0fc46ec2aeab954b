// ExactSum (src/util/exact_sum.hpp): energy.txt's sums, which must not depend on the order
// of the terms (threads, MPI ranks).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "util/exact_sum.hpp"

using emden::ExactSum;

TEST(ExactSum, IsTheExactSumOfItsTerms) {
  // Sums whose exact value is a double, built to defeat a plain sum: the total is exact here.
  ExactSum a;
  a.add(1e300);
  a.add(1.0);
  a.add(-1e300);
  EXPECT_EQ(a.value(), 1.0);  // a plain sum gives 0
  ExactSum b;
  b.add(0.1);
  b.add(0.2);
  b.add(-0.3);
  EXPECT_EQ(b.value(), 2.7755575615628914e-17);  // the exact sum of the three doubles
  ExactSum c;
  c.add(4.9406564584124654e-324);  // the smallest subnormal, twice
  c.add(4.9406564584124654e-324);
  EXPECT_EQ(c.value(), 2 * 4.9406564584124654e-324);
  ExactSum d;
  for (int k = 0; k < 1000; ++k) d.add(k % 2 ? -0.1 : 0.1);
  EXPECT_EQ(d.value(), 0.0);
  ExactSum e;
  e.add(-2.5);
  e.add(-1e-20);
  EXPECT_EQ(e.value(), -2.5);  // within an ulp of the exact -2.50000000000000000001
}

TEST(ExactSum, DoesNotDependOnTheOrderOrTheSplit) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  std::vector<double> v(20000);
  for (double& x : v) x = g(rng) * std::exp(8 * g(rng));
  ExactSum ref;
  for (double x : v) ref.add(x);
  double plain_min = INFINITY, plain_max = -INFINITY;
  for (int trial = 0; trial < 5; ++trial) {
    std::shuffle(v.begin(), v.end(), rng);
    ExactSum whole, part[3];
    double plain = 0;
    for (std::size_t i = 0; i < v.size(); ++i) {
      whole.add(v[i]);
      part[i % 3].add(v[i]);
      plain += v[i];
    }
    part[0].merge(part[1]);
    part[0].merge(part[2]);
    EXPECT_EQ(whole.value(), ref.value());
    EXPECT_EQ(part[0].value(), ref.value());
    plain_min = std::min(plain_min, plain);
    plain_max = std::max(plain_max, plain);
  }
  EXPECT_LT(plain_min, plain_max) << "(the data should make a plain sum depend on the order)";
  // and the exact value is within the plain sums' spread (a sanity bound on the rounding)
  EXPECT_GE(ref.value(), plain_min - 1e-9 * std::abs(plain_min));
  EXPECT_LE(ref.value(), plain_max + 1e-9 * std::abs(plain_max));
}

TEST(ExactSum, KeepsInfinitiesAndNans) {
  ExactSum a;
  a.add(1.0);
  a.add(INFINITY);
  EXPECT_EQ(a.value(), INFINITY);
  a.add(NAN);
  EXPECT_TRUE(std::isnan(a.value()));
}
