// Smoothing kernels, W(r, h) = w(q) / h^3 with q = r / h, compact support: w = 0 for
// q >= support (the support radius in units of h, Kernel::support()).
//
// Every kernel here is a piecewise polynomial in q, so it is stored as exact power-series
// coefficients on each segment.  From them the constructor derives, by exact polynomial
// integration, the functions that kernel-consistent gravitational softening needs
// (Price & Monaghan 2007, MNRAS 374, 1347, eqs. 13-30):
//   enclosed mass fraction  M(q) = 4 pi int_0^q w(s) s^2 ds
//   softened potential      phi(r, h) = -G m Phi(q) / h,   Phi(q) = 1/q for q >= support
//   softened force          -dphi/dr  = -G m M(q) / r^2  (so -dphi/dr = F exactly)
//   d phi / d h             =  G m [Phi(q) - M(q)/q] / h^2
// Kernels (3D normalisation sigma):
//   cubic   M4, support 2   (Monaghan & Lattanzio 1985)     sigma = 1/pi
//   quartic M5, support 2.5                                  sigma = 1/(20 pi)
//   quintic M6, support 3                                    sigma = 1/(120 pi)
//   wendland_c2/c4/c6, support 2 (Wendland 1995; Dehnen & Aly 2012, MNRAS 425, 1068)
//           sigma = 21/(16 pi), 495/(256 pi), 1365/(512 pi)
#pragma once

#include <array>
#include <string>
#include <vector>

namespace emden {

struct Poly {
  static constexpr int kMaxDegree = 18;
  int degree = -1;  // -1: zero polynomial
  std::array<double, kMaxDegree + 1> c{};  // ascending powers

  double operator()(double q) const {
    double r = 0.0;
    for (int k = degree; k >= 0; --k) r = r * q + c[k];
    return r;
  }
};

class Kernel {
 public:
  // name: cubic, quartic, quintic, wendland_c2, wendland_c4, wendland_c6.
  // Throws std::invalid_argument for anything else.
  explicit Kernel(const std::string& name = "cubic");

  static const std::vector<std::string>& names();

  const std::string& name() const { return name_; }
  double support() const { return support_; }       // W = 0 for r >= support h
  double default_hfact() const { return hfact_; }
  double sigma() const { return sigma_; }           // 3D normalisation constant

  double w(double q) const { return q >= support_ ? 0.0 : seg(q).w(q); }
  double dw(double q) const { return q >= support_ ? 0.0 : seg(q).dw(q); }
  // Both at once (one segment lookup), for the hot loops.
  void w_dw(double q, double& w_out, double& dw_out) const {
    if (q >= support_) { w_out = dw_out = 0.0; return; }
    const Segment& s = seg(q);
    w_out = s.w(q);
    dw_out = s.dw(q);
  }

  // Kernel value and its h-derivative: W = w/h^3,  dW/dh = -(3 w + q w') / h^4.
  double W(double r, double h) const { double hi = 1.0 / h; return w(r * hi) * hi * hi * hi; }

  double mass_fraction(double q) const;  // M(q)
  double pot(double q) const;            // Phi(q), equals 1/q beyond the support
  double force(double q) const;          // M(q)/q^2 (finite at q = 0: equals 0)
  double dphi_dh(double q) const;        // Phi(q) - M(q)/q
  // The pieces of force_pot, segment by segment, for vectorised copies of it (the gravity
  // tree's softened pairs): segment k covers q < hi (and q >= the previous hi; the first
  // segment starts at 0, the last one ends at the support); on it force = mass_const/q^2 +
  // force_poly(q) and pot = mass_const/q + pot_poly(q), the mass_const terms only where
  // mass_const != 0 -- exactly the operations force_pot performs.
  struct GravitySegment {
    double hi, mass_const;
    Poly force_poly, pot_poly;
  };
  std::vector<GravitySegment> gravity_segments() const {
    std::vector<GravitySegment> out;
    for (const Segment& s : segs_) out.push_back({s.hi, s.mass_const, s.force_poly, s.pot_poly});
    return out;
  }
  // The SPH loops' kernel functions, segment by segment, for their vectorised copies
  // (sph/hydro_simd.inc): on segment k (q < hi, q >= the previous hi) w(q), w'(q), and
  // dphi_dh(q) = pot(q) - q force(q) from these polynomials -- the operations of w_dw and
  // dphi_dh above.
  struct PairSegment {
    double hi;
    Poly w, dw, pot, force;
  };
  std::vector<PairSegment> pair_segments() const;
  // force(q) and pot(q) with one segment lookup (the softened-gravity inner loop).
  void force_pot(double q, double& f, double& phi) const {
    if (q >= support_) {
      f = 1.0 / (q * q);
      phi = 1.0 / q;
      return;
    }
    const Segment& s = seg(q);
    if (s.mass_const != 0.0) {
      const double qi = 1.0 / q;
      f = s.mass_const * qi * qi + s.force_poly(q);
      phi = s.mass_const * qi + s.pot_poly(q);
    } else {
      f = s.force_poly(q);
      phi = s.pot_poly(q);
    }
  }

 private:
  struct Segment {
    double lo = 0.0, hi = 0.0;
    Poly w, dw;
    double mass_const = 0.0;  // M(q) = mass_const + mass_poly(q) on this segment
    Poly mass_poly;           // powers >= 3 only
    Poly force_poly;          // mass_poly(q)/q^2
    double pot_const = 0.0;   // Phi(q) = mass_const/q + pot_poly(q)
    Poly pot_poly;
  };
  const Segment& seg(double q) const {
    std::size_t k = 0;
    while (k + 1 < segs_.size() && q >= segs_[k].hi) ++k;
    return segs_[k];
  }
  void build(const std::vector<double>& breaks, const std::vector<Poly>& raw);

  std::string name_;
  double support_ = 2.0, hfact_ = 1.2, sigma_ = 0.0;
  std::vector<Segment> segs_;
};

}  // namespace emden
