// Gravity benchmarks:
//   bench_emden gravity [N...]        tree build and tree-gravity time for a uniform random
//                                     sphere (default criterion, tiny fixed softening), per
//                                     particle and scaled by N log2 N; default N = 1e4 1e5 1e6
//   bench_emden gravity-accuracy      markdown table of tree force errors against direct
//                                     summation on an Evrard sphere (adaptive softening) and
//                                     on 10 Plummer clumps: geometric theta = 0.3 ... 1.0 with
//                                     quadrupoles, theta 0.5, 0.7 with octupoles, the relative
//                                     criterion with octupoles (the default); --all adds the
//                                     cell-side node size and the relative criterion with
//                                     quadrupoles for comparison
//   bench_emden gravity-accuracy --file SNAPSHOT [--sample K]
//                                     the same errors on a snapshot's particles (h from
//                                     SmoothingLength), against direct summation for K
//                                     targets (default 4000, every N/K-th particle), for
//                                     theta 0.3-0.7 and the relative criterion, quadrupoles
//                                     and octupoles, with the time of one tree call
//   bench_emden gravity-step [--plummer N | --file SNAPSHOT] [--reps R]
//                            [--theta T | --relative TOL] [--order 2|3] [--leaf N]
//                                     one force evaluation (tree build + gravity) on a
//                                     centrally concentrated set: a Plummer sphere (a = 0.05,
//                                     truncated at 20 a, h = 1.2 (m/rho)^(1/3), adaptive
//                                     softening; default N = 1e5) or a snapshot's particles
//                                     (h from SmoothingLength); medians of R calls (default 5)
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include "bench.hpp"
#include "gravity/gravity.hpp"
#include "util/simd_level.hpp"
#include "io/snapshot.hpp"
#include "io/ic_reader.hpp"

using namespace emden;

namespace {

constexpr double kPi = 3.14159265358979323846;

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// CPU time of the whole process (all threads): wall >> cpu / threads means the cores were
// shared with other work while timing.
double cpu_now() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double median3(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

Particles make(std::size_t n) {
  Particles p;
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    p.id[i] = i + 1;
    p.mass[i] = 1.0 / n;
  }
  return p;
}

Vec3 in_unit_ball(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Vec3 x;
  do x = Vec3(U(rng), U(rng), U(rng));
  while (norm2(x) >= 1.0);
  return x;
}

Particles uniform_sphere(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  Particles p = make(n);
  const double rho = 1.0 / (4.0 / 3.0 * kPi);
  for (std::size_t i = 0; i < n; ++i) {
    p.pos[i] = in_unit_ball(rng);
    p.h[i] = 1.2 * std::cbrt(p.mass[i] / rho);
  }
  return p;
}

// Evrard (1988) initial density rho = M / (2 pi R^2 r): uniform sphere stretched radially,
// r -> R (r/R)^(3/2); h = 1.2 (m/rho)^(1/3) (about 58 neighbours with the cubic spline).
Particles evrard(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  Particles p = make(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 x = in_unit_ball(rng);
    const double r = norm(x);
    const double rs = std::pow(r, 1.5);
    p.pos[i] = r > 0 ? x * (rs / r) : x;
    const double rho = 1.0 / (2 * kPi * std::max(rs, 1e-6));
    p.h[i] = 1.2 * std::cbrt(p.mass[i] / rho);
  }
  return p;
}

// Ten Plummer clumps (a = 0.05, each truncated at 10 a) with centres uniform in the unit
// sphere; h = 1.2 (m/rho)^(1/3) from the summed analytic density.
Particles plummer_clumps(std::size_t n, int clumps, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  const double a = 0.05;
  std::vector<Vec3> c(clumps);
  for (Vec3& x : c) x = in_unit_ball(rng);
  Particles p = make(n);
  for (std::size_t i = 0; i < n; ++i) {
    double r;
    do {
      double u;
      do u = U(rng);
      while (u <= 0);
      r = a / std::sqrt(std::pow(u, -2.0 / 3.0) - 1.0);
    } while (r > 10 * a);
    Vec3 d(N(rng), N(rng), N(rng));
    p.pos[i] = c[i % clumps] + d * (r / norm(d));
  }
  const double mc = 1.0 / clumps;
  for (std::size_t i = 0; i < n; ++i) {
    double rho = 0;
    for (const Vec3& x : c) rho += 3 * mc / (4 * kPi * a * a * a) * std::pow(1 + norm2(p.pos[i] - x) / (a * a), -2.5);
    p.h[i] = 1.2 * std::cbrt(p.mass[i] / rho);
  }
  return p;
}

// One Plummer sphere (scale a = 0.05, truncated at 20 a) about the origin, h from the
// analytic density: a stand-in for a collapsed core (most pairs near the centre softened).
Particles plummer_sphere(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  const double a = 0.05;
  Particles p = make(n);
  for (std::size_t i = 0; i < n; ++i) {
    double r;
    do {
      double u;
      do u = U(rng);
      while (u <= 0);
      r = a / std::sqrt(std::pow(u, -2.0 / 3.0) - 1.0);
    } while (r > 20 * a);
    Vec3 d(N(rng), N(rng), N(rng));
    p.pos[i] = d * (r / norm(d));
    const double rho = 3.0 / (4 * kPi * a * a * a) * std::pow(1 + r * r / (a * a), -2.5);
    p.h[i] = 1.2 * std::cbrt(p.mass[i] / rho);
  }
  return p;
}

struct Errors {
  double median, p99, max, ipp;
};

Errors errors(const Particles& p, const Particles& ref, double ipp) {
  std::vector<double> e(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) e[i] = norm(p.acc_grav[i] - ref.acc_grav[i]) / norm(ref.acc_grav[i]);
  std::sort(e.begin(), e.end());
  return {e[e.size() / 2], e[static_cast<std::size_t>(0.99 * (e.size() - 1))], e.back(), ipp};
}

// The two opening criteria, spelled out (GravitySettings{} is the run's default: relative,
// octupole).
GravitySettings geometric(double theta, int order) {
  GravitySettings s;
  s.relative = false;
  s.theta = theta;
  s.order = order;
  return s;
}
GravitySettings relative(double tol, int order) {
  GravitySettings s;
  s.relative = true;
  s.error_tolerance = tol;
  s.order = order;
  return s;
}
const char* order_name(int order) { return order == 3 ? "octupole" : "quadrupole"; }

}  // namespace

int bench_gravity(int argc, char** argv) {
  std::vector<std::size_t> sizes;
  for (int i = 1; i < argc; ++i) sizes.push_back(static_cast<std::size_t>(std::atof(argv[i])));
  if (sizes.empty()) sizes = {10000, 100000, 1000000};
  const Kernel K("cubic");
  GravitySettings s;  // the run's defaults (relative criterion, octupole)
  s.softening = 1e-5;
  const char* isa[] = {"SSE2", "AVX2", "AVX-512"};
  std::printf("# tree gravity, uniform random sphere, relative criterion %.4f, %s, fixed softening %.0e, %d threads, "
              "%s loops\n",
              s.error_tolerance, order_name(s.order), s.softening, omp_get_max_threads(), isa[simd::level()]);
  std::printf("| N | tree build [s] | gravity [s] | gravity CPU [s] | gravity per particle [us] | "
              "interactions/particle | t / (N log2 N) [ns] |\n|---|---|---|---|---|---|---|\n");
  for (std::size_t n : sizes) {
    const Particles base = uniform_sphere(n, 1234);
    std::vector<double> tb, tg, tc;
    Particles p;
    Octree tree;
    for (int rep = 0; rep < 3; ++rep) {
      p = base;
      const double t0 = now();
      tree.build(p, Box{}, K.support());
      tb.push_back(now() - t0);
    }
    Gravity grav(K, s);
    GravityStats st = grav.compute(p, tree);  // untimed: the relative criterion needs |a_old|
    for (int rep = 0; rep < 3; ++rep) {
      const double t0 = now(), c0 = cpu_now();
      st = grav.compute(p, tree);
      tg.push_back(now() - t0);
      tc.push_back(cpu_now() - c0);
    }
    const double b = median3(tb), g = median3(tg);
    std::printf("| %zu | %.4f | %.4f | %.4f | %.3f | %.0f | %.2f |\n", n, b, g, median3(tc), 1e6 * g / n,
                st.interactions_per_particle, 1e9 * g / (n * std::log2(static_cast<double>(n))));
    std::fflush(stdout);
  }
  return 0;
}

namespace {
// Tree errors on a snapshot's particles, against direct summation for a sample of targets.
int accuracy_on_file(const std::string& file, std::size_t sample) {
  const Kernel K("cubic");
  Particles base = read_initial_conditions(file).particles;
  const std::size_t n = base.size();
  Octree tree;
  tree.build(base, Box{}, K.support());  // permutes base into tree order
  const std::size_t stride = std::max<std::size_t>(1, n / std::max<std::size_t>(1, sample));
  std::vector<unsigned char> pick(n, 0);
  std::vector<std::size_t> picked;
  for (std::size_t i = 0; i < n; i += stride) {
    pick[i] = 1;
    picked.push_back(i);
  }
  Particles ref = base;
  Gravity(K, GravitySettings{}).compute_direct(ref, pick.data());
  std::printf("Tree force error on %s, N = %zu, %zu targets against direct summation, %d threads\n\n", file.c_str(),
              n, picked.size(), omp_get_max_threads());
  std::printf("| criterion | median | 99th pct | max | interactions/particle | s per call |\n|---|---|---|---|---|---|\n");
  auto row = [&](const char* crit, const GravitySettings& s) {
    Gravity g(K, s);
    Particles q = base;
    if (s.relative) g.compute(q, tree);  // the previous call's |a| for the criterion
    const double t0 = now();
    const GravityStats st = g.compute(q, tree);
    const double dt = now() - t0;
    std::vector<double> e;
    for (std::size_t i : picked) e.push_back(norm(q.acc_grav[i] - ref.acc_grav[i]) / norm(ref.acc_grav[i]));
    std::sort(e.begin(), e.end());
    std::printf("| %s | %.2e | %.2e | %.2e | %.0f | %.3f |\n", crit, e[e.size() / 2],
                e[static_cast<std::size_t>(0.99 * (e.size() - 1))], e.back(), st.interactions_per_particle, dt);
    std::fflush(stdout);
  };
  char crit[96];
  for (int order : {2, 3}) {
    for (double th : {0.3, 0.4, 0.5, 0.6, 0.7}) {
      std::snprintf(crit, sizeof crit, "theta = %.1f, %s", th, order_name(order));
      row(crit, geometric(th, order));
    }
    for (double tol : {0.0005, 0.001, 0.002, 0.004}) {
      std::snprintf(crit, sizeof crit, "relative %.4f, %s%s", tol, order_name(order),
                    order == 3 && tol == 0.002 ? " (default)" : "");
      row(crit, relative(tol, order));
    }
  }
  return 0;
}
}  // namespace

int bench_gravity_accuracy(int argc, char** argv) {
  bool all = false;
  std::string file;
  std::size_t sample = 4000;
  for (int i = 1; i < argc; ++i) {
    all = all || std::strcmp(argv[i], "--all") == 0;
    if (std::strcmp(argv[i], "--file") == 0 && i + 1 < argc) file = argv[++i];
    else if (std::strcmp(argv[i], "--sample") == 0 && i + 1 < argc) sample = static_cast<std::size_t>(std::atof(argv[++i]));
  }
  if (!file.empty()) return accuracy_on_file(file, sample);
  const Kernel K("cubic");
  const std::size_t n = 10000;
  struct Set {
    const char* name;
    Particles p;
  };
  std::vector<Set> sets;
  sets.push_back({"Evrard sphere, adaptive softening", evrard(n, 99)});
  sets.push_back({"10 Plummer clumps, adaptive softening", plummer_clumps(n, 10, 77)});
  std::printf("Tree force error |a_tree - a_direct| / |a_direct|, N = %zu, cubic kernel\n\n", n);
  std::printf("| distribution | criterion | median | 99th pct | max | interactions/particle |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (Set& set : sets) {
    Octree tree;
    tree.build(set.p, Box{}, K.support());
    Particles ref = set.p;
    Gravity(K, GravitySettings{}).compute_direct(ref);
    auto row = [&](const char* crit, Gravity& g) {
      Particles q = set.p;
      GravityStats st = g.compute(q, tree);
      if (g.settings().relative) st = g.compute(q, tree);  // after the first call's |a|
      const Errors e = errors(q, ref, st.interactions_per_particle);
      std::printf("| %s | %s | %.2e | %.2e | %.2e | %.0f |\n", set.name, crit, e.median, e.p99, e.max, e.ipp);
      std::fflush(stdout);
    };
    char crit[96];
    for (double th : {0.3, 0.5, 0.7, 1.0}) {
      Gravity g(K, geometric(th, 2));
      std::snprintf(crit, sizeof crit, "theta = %.1f, quadrupole", th);
      row(crit, g);
    }
    for (double th : {0.5, 0.7}) {
      Gravity g(K, geometric(th, 3));
      std::snprintf(crit, sizeof crit, "theta = %.1f, octupole", th);
      row(crit, g);
    }
    for (double tol : {0.001, 0.002, 0.005}) {
      Gravity g(K, relative(tol, 3));
      std::snprintf(crit, sizeof crit, "relative %.3f, octupole%s", tol, tol == 0.002 ? " (default)" : "");
      row(crit, g);
    }
    if (all) {
      for (double th : {0.3, 0.5, 0.7, 1.0}) {
        Gravity g(K, geometric(th, 2));
        g.set_node_size(Gravity::NodeSize::CellSide);
        std::snprintf(crit, sizeof crit, "theta = %.1f, quadrupole, l = cell side", th);
        row(crit, g);
      }
      for (double tol : {0.0005, 0.001, 0.002, 0.005}) {
        Gravity g(K, relative(tol, 2));
        std::snprintf(crit, sizeof crit, "relative %.4f, quadrupole", tol);
        row(crit, g);
      }
    }
  }
  return 0;
}

int bench_gravity_step(int argc, char** argv) {
  std::size_t n = 100000;
  int reps = 5;
  GravitySettings s;  // the run's defaults unless --theta (geometric) or --relative
  int leaf = 12;      // octree leaf size (Octree's default)
  std::string file;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--plummer") == 0) n = static_cast<std::size_t>(std::atof(argv[i + 1]));
    else if (std::strcmp(argv[i], "--file") == 0) file = argv[i + 1];
    else if (std::strcmp(argv[i], "--reps") == 0) reps = std::atoi(argv[i + 1]);
    else if (std::strcmp(argv[i], "--theta") == 0) s = geometric(std::atof(argv[i + 1]), s.order);
    else if (std::strcmp(argv[i], "--relative") == 0) s = relative(std::atof(argv[i + 1]), s.order);
    else if (std::strcmp(argv[i], "--order") == 0) s.order = std::atoi(argv[i + 1]);
    else if (std::strcmp(argv[i], "--leaf") == 0) leaf = std::atoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "gravity-step: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  const Kernel K("cubic");
  Particles base;
  std::string what;
  if (!file.empty()) {
    base = read_initial_conditions(file).particles;
    what = file;
  } else {
    base = plummer_sphere(n, 4321);
    what = "Plummer sphere a = 0.05";
  }
  Gravity grav(K, s);
  Particles p = base;
  Octree tree(leaf);
  std::vector<double> tb, tg, tc;
  GravityStats st;
  for (int rep = 0; rep < reps; ++rep) {
    p = base;
    const double t0 = now();
    tree.build(p, Box{}, K.support());
    const double tb0 = now() - t0;
    if (s.relative) grav.compute(p, tree);  // untimed: the criterion needs the previous |a|
    const double t1 = now(), c1 = cpu_now();
    st = grav.compute(p, tree);
    tg.push_back(now() - t1);
    tc.push_back(cpu_now() - c1);
    tb.push_back(tb0);
  }
  char crit[64];
  if (s.relative) std::snprintf(crit, sizeof crit, "relative %.4g, %s", s.error_tolerance, order_name(s.order));
  else std::snprintf(crit, sizeof crit, "theta %.2f, %s", s.theta, order_name(s.order));
  double chk = 0;
  for (std::size_t i = 0; i < p.size(); ++i) chk += norm(p.acc_grav[i]) + p.potential[i];
  // FNV-1a over the bytes of acc_grav and potential: equal hashes = bitwise equal results.
  unsigned long long hash = 1469598103934665603ULL;
  auto mix = [&hash](const void* data, std::size_t bytes) {
    const unsigned char* b = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < bytes; ++k) hash = (hash ^ b[k]) * 1099511628211ULL;
  };
  mix(p.acc_grav.data(), p.size() * sizeof(Vec3));
  mix(p.potential.data(), p.size() * sizeof(double));
  const double g = median3(tg);
  std::printf("gravity-step: %s, N = %zu, %s, %d threads: tree %.4f s, gravity %.4f s (CPU %.4f s), "
              "%.3f us/particle, %.0f interactions/particle (%.0f particle, %.0f node), checksum %.17g hash %016llx\n",
              what.c_str(), p.size(), crit, omp_get_max_threads(), median3(tb), g, median3(tc), 1e6 * g / p.size(),
              st.interactions_per_particle, st.particle_interactions / p.size(), st.node_interactions / p.size(), chk, hash);
  return 0;
}
