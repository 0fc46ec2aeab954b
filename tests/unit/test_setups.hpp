// Particle sets and run parameters that several tests start from.  Data only: nothing here
// calls the code's physics, so independent reference tests may use it too.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "util/params.hpp"
#include "particles/particles.hpp"
#include "util/box.hpp"

namespace emden_test {

// The unit cube [0, 1)^3, periodic or open (its bounds then unused).
inline emden::Box unit_box(bool periodic = true) {
  emden::Box b;
  b.periodic = periodic;
  b.lo = emden::Vec3(0, 0, 0);
  b.hi = emden::Vec3(1, 1, 1);
  return b;
}

// One seeded generator with a uniform draw on [lo, hi) and a standard normal draw, in the
// order they are called (the sets below are reproducible bit for bit).
class Draws {
 public:
  explicit Draws(unsigned seed, double lo = 0.0, double hi = 1.0) : rng_(seed), U_(lo, hi) {}
  double u() { return U_(rng_); }
  double g() { return G_(rng_); }

 private:
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> U_;
  std::normal_distribution<double> G_{0.0, 1.0};
};

// n particles with ids 1..n; place(p, i, draws) then sets particle i (the rest, or another
// id), in index order, from draws uniform on [lo, hi) and standard normal.
template <class Place>
emden::Particles seeded_particles(int n, unsigned seed, double lo, double hi, Place place) {
  Draws d(seed, lo, hi);
  emden::Particles p;
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    p.id[i] = i + 1;
    place(p, i, d);
  }
  return p;
}

// Random velocities of the given amplitude and u scattered by up to +-50 %.
inline void stir(emden::Particles& p, unsigned seed, double amplitude) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.vel[i] = amplitude * emden::Vec3(U(rng), U(rng), U(rng));
    p.u[i] *= 1.0 + 0.5 * U(rng);
  }
}

// A periodic cubic-lattice box at pressure 1 (gamma 5/3, to t = 1): stirred, shocks, shear,
// viscosity and conduction all act.
inline emden::Params turbulent_box_params(int particles) {
  emden::Params p;
  p.set("ic.generator", std::string("uniform"));
  p.set("ic.particles", std::int64_t(particles));
  p.set("ic.lattice", std::string("cubic"));
  p.set("ic.pressure", 1.0);
  p.set("eos.gamma", 5.0 / 3.0);
  p.set("time.end", 1.0);
  return p;
}

// The self-gravitating Evrard sphere (gamma 5/3).
inline emden::Params evrard_params(int particles) {
  emden::Params p;
  p.set("ic.generator", std::string("evrard"));
  p.set("ic.particles", std::int64_t(particles));
  p.set("eos.gamma", 5.0 / 3.0);
  p.set("gravity.enabled", true);
  return p;
}

}  // namespace emden_test
