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
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    const int biased = static_cast<int>((bits >> 52) & 0x7ff);
    std::uint64_t a = bits & ((std::uint64_t(1) << 52) - 1);  // the magnitude's integer significand
    if (biased == 0x7ff) {  // inf / nan propagate as the plain sum would
      nonfinite_ += x;
      return;
    }
    if (biased == 0) {  // zero or subnormal: a 2^-1074
      if (a == 0) return;
    } else {
      a |= std::uint64_t(1) << 52;  // a 2^(biased - 1075)
    }
    const int shift = (biased == 0 ? 1 : biased) - 1075 + kOffset;  // bit position of a's lowest bit (>= 77)
    const int d = shift >> 5, s = shift & 31;
    // a << s spans at most 85 bits: three digits
    const std::int64_t lo = static_cast<std::int64_t>((a << s) & 0xffffffffULL);
    const std::int64_t mid = static_cast<std::int64_t>(s == 0 ? (a >> 32) : ((a >> (32 - s)) & 0xffffffffULL));
    const std::int64_t hi = static_cast<std::int64_t>(s == 0 ? 0 : (a >> (64 - s)));
    if (bits >> 63) {
      digit_[d] -= lo, digit_[d + 1] -= mid, digit_[d + 2] -= hi;
    } else {
      digit_[d] += lo, digit_[d + 1] += mid, digit_[d + 2] += hi;
    }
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
