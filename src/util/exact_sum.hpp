// Sums of doubles that do not depend on the order of the terms: every term is added exactly
// into a fixed-point accumulator that spans the whole double range (Kulisch's long
// accumulator: 72 digits of 32 bits, 2^-1152 .. 2^1152), integer additions only, and the
// exact total is rounded to a double once.  So a sum over the particles gives the same bits
// on any number of threads or MPI ranks (the ranks add their accumulators' digits, integer
// sums), which is what energy.txt needs.  The value is the exact total's top 96 bits added
// as three doubles (within one ulp of the exact total).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

namespace emden {

class ExactSum {
 public:
  static constexpr int kDigits = 72;      // 32-bit digits
  static constexpr int kOffset = 1152;    // bit 0 of digit 0 is 2^-kOffset (below every subnormal's bits)

  void add(double x) {
    if (x == 0.0) return;
    if (!std::isfinite(x)) {
      nonfinite_ += x;  // inf / nan propagate as the plain sum would
      return;
    }
    int e;
    const double f = std::frexp(x, &e);  // x = f 2^e, 0.5 <= |f| < 1
    // x = m 2^(e - 53) with m an integer of at most 53 bits (exact), e - 53 >= -1127
    const std::int64_t m = static_cast<std::int64_t>(std::ldexp(f, 53));
    const int shift = e - 53 + kOffset;  // bit position of m's lowest bit, >= 25
    const bool neg = m < 0;
    std::uint64_t a = static_cast<std::uint64_t>(neg ? -m : m);
    int d = shift / 32;
    const int s = shift % 32;
    // a << s spans at most 85 bits: three digits
    const std::uint64_t lo = (a << s) & 0xffffffffULL;
    const std::uint64_t mid = (s == 0 ? (a >> 32) : ((a >> (32 - s)) & 0xffffffffULL));
    const std::uint64_t hi = (s == 0 ? 0 : (a >> (64 - s)));
    const std::int64_t sign = neg ? -1 : 1;
    digit_[d] += sign * static_cast<std::int64_t>(lo);
    if (d + 1 < kDigits) digit_[d + 1] += sign * static_cast<std::int64_t>(mid);
    if (d + 2 < kDigits) digit_[d + 2] += sign * static_cast<std::int64_t>(hi);
    if (++pending_ >= (1 << 28)) normalize();
  }
  ExactSum& operator+=(double x) {
    add(x);
    return *this;
  }
  // Adds another accumulator's exact total.
  void merge(const ExactSum& o) {
    normalize();
    for (int k = 0; k < kDigits; ++k) digit_[k] += o.digit_[k];
    nonfinite_ += o.nonfinite_;
    pending_ = 1 << 27;  // digits may now be up to twice their range: normalise soon
    normalize();
  }

  // Carries propagated: every digit in [0, 2^32) but the top one, which keeps the sign.
  void normalize() {
    for (int k = 0; k + 1 < kDigits; ++k) {
      const std::int64_t c = digit_[k] >> 32;  // floor division (arithmetic shift)
      digit_[k] -= c * (std::int64_t(1) << 32);
      digit_[k + 1] += c;
    }
    pending_ = 0;
  }

  // The total rounded to a double (the same bits for the same exact total).
  double value() const {
    if (nonfinite_ != 0.0 || std::isnan(nonfinite_)) return nonfinite_;
    ExactSum t = *this;
    t.normalize();
    const bool neg = t.digit_[kDigits - 1] < 0;
    if (neg) {  // magnitude: negate the two's-complement digit string
      for (int k = 0; k < kDigits; ++k) t.digit_[k] = -t.digit_[k];
      t.normalize();
    }
    int top = kDigits - 1;
    while (top >= 0 && t.digit_[top] == 0) --top;
    if (top < 0) return 0.0;
    double v = 0.0;
    for (int k = top; k >= 0 && k >= top - 2; --k)
      v += std::ldexp(static_cast<double>(t.digit_[k]), 32 * k - kOffset);
    return neg ? -v : v;
  }

  // The digits, for a reduction over MPI ranks (integer sums).
  std::int64_t* digits() { return digit_; }
  static constexpr int digit_count() { return kDigits; }
  double& nonfinite() { return nonfinite_; }

 private:
  std::int64_t digit_[kDigits] = {};
  double nonfinite_ = 0.0;
  int pending_ = 0;
};

}  // namespace emden
