#include "sph/kernel.hpp"

#include <cmath>
#include <stdexcept>

namespace emden {

namespace {

constexpr double kPi = 3.14159265358979323846;

Poly make_poly(std::initializer_list<double> coeffs) {
  Poly p;
  for (double c : coeffs) p.c[++p.degree] = c;
  return p;
}

Poly add(const Poly& a, const Poly& b) {
  Poly r;
  r.degree = std::max(a.degree, b.degree);
  for (int k = 0; k <= r.degree; ++k) r.c[k] = (k <= a.degree ? a.c[k] : 0.0) + (k <= b.degree ? b.c[k] : 0.0);
  return r;
}

Poly scale(const Poly& a, double s) {
  Poly r = a;
  for (int k = 0; k <= r.degree; ++k) r.c[k] *= s;
  return r;
}

Poly mul(const Poly& a, const Poly& b) {
  Poly r;
  if (a.degree < 0 || b.degree < 0) return r;
  r.degree = a.degree + b.degree;
  if (r.degree > Poly::kMaxDegree) throw std::logic_error("kernel polynomial degree too high");
  for (int i = 0; i <= a.degree; ++i)
    for (int j = 0; j <= b.degree; ++j) r.c[i + j] += a.c[i] * b.c[j];
  return r;
}

Poly power(const Poly& a, int n) {
  Poly r = make_poly({1.0});
  for (int k = 0; k < n; ++k) r = mul(r, a);
  return r;
}

Poly derivative(const Poly& a) {
  Poly r;
  for (int k = 1; k <= a.degree; ++k) r.c[k - 1] = k * a.c[k];
  r.degree = std::max(a.degree - 1, -1);
  return r;
}

// Antiderivative with zero constant term.
Poly integral(const Poly& a) {
  Poly r;
  if (a.degree < 0) return r;
  r.degree = a.degree + 1;
  if (r.degree > Poly::kMaxDegree) throw std::logic_error("kernel polynomial degree too high");
  for (int k = 0; k <= a.degree; ++k) r.c[k + 1] = a.c[k] / (k + 1);
  return r;
}

// (a - q)^n as a polynomial in q.
Poly shifted_power(double a, int n) { return power(make_poly({a, -1.0}), n); }

// M-spline: w(q) = sum_k coef_k (a_k - q)^n for q < a_k; one polynomial per segment
// [breaks[j], breaks[j+1]).
std::vector<Poly> mspline(const std::vector<double>& breaks, const std::vector<double>& a,
                          const std::vector<double>& coef, int n) {
  std::vector<Poly> out;
  for (std::size_t j = 0; j + 1 < breaks.size(); ++j) {
    Poly p;
    for (std::size_t k = 0; k < a.size(); ++k)
      if (a[k] > breaks[j]) p = add(p, scale(shifted_power(a[k], n), coef[k]));
    out.push_back(p);
  }
  return out;
}

}  // namespace

const std::vector<std::string>& Kernel::names() {
  static const std::vector<std::string> n = {"cubic", "quartic", "quintic",
                                             "wendland_c2", "wendland_c4", "wendland_c6"};
  return n;
}

Kernel::Kernel(const std::string& name) : name_(name) {
  std::vector<double> breaks;
  std::vector<Poly> raw;
  if (name == "cubic") {
    // w = 1/4 (2-q)^3 - (1-q)^3  (Monaghan & Lattanzio 1985)
    support_ = 2.0; hfact_ = 1.2; sigma_ = 1.0 / kPi;
    breaks = {0.0, 1.0, 2.0};
    raw = mspline(breaks, {2.0, 1.0}, {0.25, -1.0}, 3);
  } else if (name == "quartic") {
    support_ = 2.5; hfact_ = 1.2; sigma_ = 1.0 / (20.0 * kPi);
    breaks = {0.0, 0.5, 1.5, 2.5};
    raw = mspline(breaks, {2.5, 1.5, 0.5}, {1.0, -5.0, 10.0}, 4);
  } else if (name == "quintic") {
    support_ = 3.0; hfact_ = 1.0; sigma_ = 1.0 / (120.0 * kPi);
    breaks = {0.0, 1.0, 2.0, 3.0};
    raw = mspline(breaks, {3.0, 2.0, 1.0}, {1.0, -6.0, 15.0}, 5);
  } else if (name == "wendland_c2") {
    // (1 - q/2)^4 (1 + 2q)
    support_ = 2.0; hfact_ = 1.3; sigma_ = 21.0 / (16.0 * kPi);
    breaks = {0.0, 2.0};
    raw = {mul(power(make_poly({1.0, -0.5}), 4), make_poly({1.0, 2.0}))};
  } else if (name == "wendland_c4") {
    // (1 - q/2)^6 (1 + 3q + 35/12 q^2)
    support_ = 2.0; hfact_ = 1.5; sigma_ = 495.0 / (256.0 * kPi);
    breaks = {0.0, 2.0};
    raw = {mul(power(make_poly({1.0, -0.5}), 6), make_poly({1.0, 3.0, 35.0 / 12.0}))};
  } else if (name == "wendland_c6") {
    // (1 - q/2)^8 (1 + 4q + 25/4 q^2 + 4 q^3)
    support_ = 2.0; hfact_ = 1.6; sigma_ = 1365.0 / (512.0 * kPi);
    breaks = {0.0, 2.0};
    raw = {mul(power(make_poly({1.0, -0.5}), 8), make_poly({1.0, 4.0, 6.25, 4.0}))};
  } else {
    throw std::invalid_argument("unknown kernel '" + name + "'");
  }
  build(breaks, raw);
}

void Kernel::build(const std::vector<double>& breaks, const std::vector<Poly>& raw) {
  segs_.clear();
  const Poly q2 = make_poly({0.0, 0.0, 1.0});
  double mass_at_lo = 0.0;
  for (std::size_t j = 0; j < raw.size(); ++j) {
    Segment s;
    s.lo = breaks[j];
    s.hi = breaks[j + 1];
    s.w = scale(raw[j], sigma_);
    s.dw = derivative(s.w);
    // M(q) = M(lo) + int_lo^q 4 pi w s^2 ds; the antiderivative starts at q^3.
    s.mass_poly = integral(scale(mul(s.w, q2), 4.0 * kPi));
    s.mass_const = mass_at_lo - s.mass_poly(s.lo);
    mass_at_lo = s.mass_const + s.mass_poly(s.hi);
    // mass_poly has no powers below 3, so mass_poly/q^2 is a polynomial.
    s.force_poly.degree = std::max(s.mass_poly.degree - 2, -1);
    for (int k = 3; k <= s.mass_poly.degree; ++k) s.force_poly.c[k - 2] = s.mass_poly.c[k];
    segs_.push_back(s);
  }
  // Phi(q) = Phi(hi) + int_q^hi M(s)/s^2 ds, integrated inward from Phi(support) = 1/support.
  double pot_at_hi = 1.0 / support_;
  for (std::size_t j = segs_.size(); j-- > 0;) {
    Segment& s = segs_[j];
    const Poly B = integral(s.force_poly);  // int of the polynomial part of M/q^2
    // int_q^hi (K/s^2 + p(s)) ds = K/q - K/hi + B(hi) - B(q)
    s.pot_poly = scale(B, -1.0);
    s.pot_const = 0.0;
    const double c0 = pot_at_hi - s.mass_const / s.hi + B(s.hi);
    s.pot_poly.c[0] += c0;
    if (s.pot_poly.degree < 0) s.pot_poly.degree = 0;
    if (s.lo > 0.0) pot_at_hi = s.mass_const / s.lo + s.pot_poly(s.lo);
  }
}

double Kernel::mass_fraction(double q) const {
  if (q >= support_) return 1.0;
  const Segment& s = seg(q);
  return s.mass_const + s.mass_poly(q);
}

double Kernel::force(double q) const {
  if (q >= support_) return 1.0 / (q * q);
  const Segment& s = seg(q);
  return (s.mass_const != 0.0 ? s.mass_const / (q * q) : 0.0) + s.force_poly(q);
}

double Kernel::pot(double q) const {
  if (q >= support_) return 1.0 / q;
  const Segment& s = seg(q);
  return (s.mass_const != 0.0 ? s.mass_const / q : 0.0) + s.pot_poly(q);
}

std::vector<Kernel::PairSegment> Kernel::pair_segments() const {
  std::vector<PairSegment> out;
  for (const Segment& s : segs_) out.push_back({s.hi, s.w, s.dw, s.pot_poly, s.force_poly});
  return out;
}

double Kernel::dphi_dh(double q) const {
  if (q >= support_) return 0.0;
  const Segment& s = seg(q);
  // Phi - M/q: the mass_const/q parts cancel; mass_poly/q = q * force_poly.
  return s.pot_poly(q) - q * s.force_poly(q);
}

}  // namespace emden
