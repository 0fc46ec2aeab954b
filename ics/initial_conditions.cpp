// Dispatch on ic.generator and the checks every set of initial conditions passes.
#include "ics/initial_conditions.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <tuple>
#include <type_traits>
#include <cmath>
#include <sstream>
#include <iomanip>
#include <limits>
#include <string>
#include <vector>

#include "io/snapshot.hpp"
#include "io/ic_reader.hpp"
#include "parallel/comm.hpp"
#include "sph/kernel.hpp"

namespace emden {

namespace {

constexpr double kPi = 3.14159265358979323846;

// First guess of h for the particles whose h is missing (<= 0 or not finite).
// Periodic box: from the mean density.  Open boundaries: from the mass within the
// distance to the k-th nearest particle, found on a uniform grid over the central
// 96 % of the particles in each axis (outliers are clamped into the edge cells).
void guess_missing_h(Particles& p, const Box& box, double hfact) {
  const std::size_t n = p.size();
  std::vector<std::size_t> missing;
  for (std::size_t i = 0; i < n; ++i)
    if (!(p.h[i] > 0.0) || !std::isfinite(p.h[i])) missing.push_back(i);
  if (missing.empty()) return;

  double mtot = 0.0;
  for (double m : p.mass) mtot += m;

  if (box.periodic || n < 2) {
    double vol = 1.0;
    const Vec3 L = box.size();
    for (int a = 0; a < 3; ++a) vol *= box.periodic ? L[a] : 1.0;
    const double rho = mtot / vol;
    for (std::size_t i : missing) p.h[i] = initial_h_guess(p.mass[i], rho, hfact);
    return;
  }

  const std::size_t kNeigh = std::min<std::size_t>(32, n - 1);
  Vec3 lo, hi;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> c(n);
    for (std::size_t i = 0; i < n; ++i) c[i] = p.pos[i][a];
    const std::size_t k5 = n / 50, k95 = n - 1 - n / 50;
    std::nth_element(c.begin(), c.begin() + k5, c.end());
    lo[a] = c[k5];
    std::nth_element(c.begin(), c.begin() + k95, c.end());
    hi[a] = c[k95];
  }
  Vec3 ext = hi - lo;
  double ext_max = std::max({ext.x, ext.y, ext.z});
  if (!(ext_max > 0.0)) ext_max = 1.0;
  for (int a = 0; a < 3; ++a) ext[a] = std::max(ext[a], 1e-3 * ext_max);
  // About two particles per cell over the central region.
  const double cell = std::cbrt(ext.x * ext.y * ext.z / (0.5 * 0.96 * 0.96 * 0.96 * n));
  std::array<std::int64_t, 3> nc{};
  for (int a = 0; a < 3; ++a)
    nc[a] = std::min<std::int64_t>(1024, std::max<std::int64_t>(1, std::llround(ext[a] / cell)));
  // Flat distributions round thin axes up to one cell: keep the grid O(N) anyway.
  while (nc[0] * nc[1] * nc[2] > 2 * static_cast<std::int64_t>(n) + 64)
    for (int a = 0; a < 3; ++a) nc[a] = std::max<std::int64_t>(1, nc[a] * 3 / 4);
  auto cell_index = [&](const Vec3& x, int a) {
    const double f = (x[a] - lo[a]) / ext[a] * nc[a];
    const double c = std::floor(std::min(std::max(f, 0.0), static_cast<double>(nc[a] - 1)));
    return static_cast<std::int64_t>(c);
  };
  const double cw[3] = {ext.x / nc[0], ext.y / nc[1], ext.z / nc[2]};
  const std::int64_t ncell = nc[0] * nc[1] * nc[2];
  std::vector<std::int64_t> start(ncell + 1, 0), cell_of(n), order(n);
  for (std::size_t i = 0; i < n; ++i) {
    cell_of[i] = (cell_index(p.pos[i], 0) * nc[1] + cell_index(p.pos[i], 1)) * nc[2] +
                 cell_index(p.pos[i], 2);
    ++start[cell_of[i] + 1];
  }
  for (std::int64_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
  {
    std::vector<std::int64_t> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) order[fill[cell_of[i]]++] = static_cast<std::int64_t>(i);
  }
  const double cw_min = std::min({cw[0], cw[1], cw[2]});

  std::vector<std::pair<double, std::size_t>> cand;
  for (std::size_t i : missing) {
    const std::int64_t c0[3] = {cell_index(p.pos[i], 0), cell_index(p.pos[i], 1),
                                cell_index(p.pos[i], 2)};
    // Grow a cube of cells around i until the sphere it surely covers holds kNeigh
    // other particles.  Edge cells reach out to infinity (outliers are clamped into
    // them), so only the cube's inner faces limit the covered radius.
    for (std::int64_t ring = 1;; ++ring) {
      cand.clear();
      double covered = std::numeric_limits<double>::infinity();
      std::int64_t lo_c[3], hi_c[3];
      for (int a = 0; a < 3; ++a) {
        lo_c[a] = std::max<std::int64_t>(0, c0[a] - ring);
        hi_c[a] = std::min(nc[a] - 1, c0[a] + ring);
        if (lo_c[a] > 0) covered = std::min(covered, p.pos[i][a] - (lo[a] + lo_c[a] * cw[a]));
        if (hi_c[a] < nc[a] - 1)
          covered = std::min(covered, lo[a] + (hi_c[a] + 1) * cw[a] - p.pos[i][a]);
      }
      for (std::int64_t x = lo_c[0]; x <= hi_c[0]; ++x)
        for (std::int64_t y = lo_c[1]; y <= hi_c[1]; ++y)
          for (std::int64_t z = lo_c[2]; z <= hi_c[2]; ++z) {
            const std::int64_t c = (x * nc[1] + y) * nc[2] + z;
            for (std::int64_t k = start[c]; k < start[c + 1]; ++k) {
              const std::size_t j = static_cast<std::size_t>(order[k]);
              if (j != i) cand.emplace_back(norm2(p.pos[j] - p.pos[i]), j);
            }
          }
      const bool whole = std::isinf(covered);
      if (cand.size() < kNeigh && !whole) continue;
      const std::size_t k = std::min(kNeigh, cand.size()) - 1;
      std::nth_element(cand.begin(), cand.begin() + k, cand.end());
      const double rk2 = cand[k].first;
      if (!whole && rk2 > covered * covered) continue;
      double rk = std::sqrt(rk2);
      if (!(rk > 0.0)) rk = cw_min;
      double msum = p.mass[i];
      for (std::size_t q = 0; q <= k; ++q) msum += p.mass[cand[q].second];
      const double rho = msum / (4.0 * kPi / 3.0 * rk * rk * rk);
      p.h[i] = initial_h_guess(p.mass[i], rho, hfact);
      break;
    }
    if (!(p.h[i] > 0.0) || !std::isfinite(p.h[i])) p.h[i] = cw_min;
  }
}

// Refuses (InputError naming the file, dataset, first bad row and its ID) a particle
// file with non-finite values, non-positive masses, negative (or, for an ideal gas, zero)
// internal energy, duplicate IDs, or a start time that is not finite or not before
// time.end.  Rows count from 0 in the file's order.
void check_file_particles(const std::string& path, const InitialConditions& ic, const Params& params) {
  // (MPI, a file read in slices: every rank checks its rows; the first bad row of the file,
  // the lowest rank's, is reported on every rank)
  const Comm comm = ic.total ? Comm::world() : Comm();
  const Particles& p = ic.particles;
  const std::size_t n = p.pos.size();
  auto text = [&](const std::string& dataset, std::size_t row, std::uint64_t id, const std::string& what) {
    std::ostringstream msg;
    msg << path << ": PartType0/" << dataset << " row " << row << " (ParticleID " << id << ") " << what;
    return msg.str();
  };
  auto finite3 = [](const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
  const bool ideal = params.get_string("eos.type") == "ideal";
  const double alpha_max = std::max(params.get_double("viscosity.alpha_max"), params.get_double("viscosity.alpha"));
  std::string bad;
  for (std::size_t i = 0; i < n && bad.empty(); ++i) {
    auto fail = [&](const char* dataset, const std::string& what) {
      if (bad.empty()) bad = text(dataset, ic.first + i, p.id[i], what);
    };
    if (!finite3(p.pos[i])) fail("Coordinates", "is not finite");
    if (!finite3(p.vel[i])) fail("Velocities", "is not finite");
    if (!std::isfinite(p.mass[i])) fail("Masses", "is not finite");
    if (!(p.mass[i] > 0)) fail("Masses", "is not positive");
    if (!std::isfinite(p.u[i])) fail("InternalEnergy", "is not finite");
    if (p.u[i] < 0 || (ideal && p.u[i] == 0))
      fail("InternalEnergy", std::string("is ") + (p.u[i] < 0 ? "negative" : "zero (an ideal gas needs u > 0)"));
    if (!std::isfinite(p.h[i])) fail("SmoothingLength", "is not finite");
    if (!std::isfinite(p.alpha[i])) fail("ViscosityAlpha", "is not finite");
    if (p.alpha[i] < 0 || p.alpha[i] > alpha_max) {
      std::ostringstream what;
      what << "= " << p.alpha[i] << " is outside [0, viscosity.alpha_max = " << alpha_max << "]";
      fail("ViscosityAlpha", what.str());
    }
  }
  if (bad.empty() && !ic.unread_defect.empty()) bad = path + ": " + ic.unread_defect;
  bad = comm.first_message(bad);
  if (!bad.empty()) params.fail("ic.file", bad);
  // Every rank's rows of a per-particle array, in rank order (MPI: the checks below see
  // the whole file; 8 + 24 bytes per particle, once).
  auto whole_file = [&](const auto& mine) {
    using T = typename std::decay_t<decltype(mine)>::value_type;
    if (comm.size() == 1) return mine;
    std::vector<long long> counts(comm.size());
    const long long n_mine = static_cast<long long>(n);
    comm.allgatherv_bytes(&n_mine, std::vector<long long>(comm.size(), 1), sizeof(long long), counts.data());
    std::size_t total = 0;
    for (long long c : counts) total += static_cast<std::size_t>(c);
    std::vector<T> all(total);
    comm.allgatherv_bytes(mine.data(), counts, sizeof(T), all.data());
    return all;
  };
  const std::vector<std::uint64_t> ids = whole_file(p.id);
  // Duplicate IDs (a file keeps its IDs unless every one is 0).
  const bool all_zero = std::none_of(ids.begin(), ids.end(), [](std::uint64_t id) { return id != 0; });
  if (!all_zero) {
    const std::size_t m = ids.size();
    std::vector<std::size_t> order(m);
    for (std::size_t i = 0; i < m; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return ids[a] != ids[b] ? ids[a] < ids[b] : a < b;
    });
    for (std::size_t k = 1; k < m; ++k)
      if (ids[order[k]] == ids[order[k - 1]])
        params.fail("ic.file", text("ParticleIDs", order[k], ids[order[k]],
                                    "repeats the ID of row " + std::to_string(order[k - 1])));
  }
  // Two particles at one position: their pair force is 0/0 (NaN at the first force
  // evaluation).
  {
    const std::vector<Vec3> pos = whole_file(p.pos);
    const std::size_t m = pos.size();
    std::vector<std::size_t> order(m);
    for (std::size_t i = 0; i < m; ++i) order[i] = i;
    auto key = [&](std::size_t a) { return std::make_tuple(pos[a].x, pos[a].y, pos[a].z, a); };
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
    for (std::size_t k = 1; k < m; ++k) {
      const Vec3 &a = pos[order[k - 1]], &b = pos[order[k]];
      if (a.x == b.x && a.y == b.y && a.z == b.z)
        params.fail("ic.file", text("Coordinates", order[k], ids[order[k]],
                                    "is at the position of row " + std::to_string(order[k - 1]) + " (ParticleID " +
                                        std::to_string(ids[order[k - 1]]) + ")"));
    }
  }
  const double t_end = params.get_double("time.end");
  if (!std::isfinite(ic.time)) params.fail("ic.file", path + ": Header/Time is not finite");
  // time.end = 0 with a file at t = 0 asks for the forces of the initial state only.
  if (ic.time >= t_end && !(ic.time == 0 && t_end == 0)) {
    std::ostringstream msg;
    msg << path << ": Header/Time = " << ic.time << " is not before time.end = " << t_end;
    params.fail("ic.file", msg.str());
  }
}

// Refuses a particle number whose arrays cannot fit in this machine's memory, before
// anything is allocated.  About 600 bytes a particle: the particle arrays (~240 B), the
// tree, neighbour work space and the integrator's half-step copies.
void check_memory_for(const Params& params) {
  const std::int64_t n = params.get_int("ic.particles");
  if (n <= 0) return;
  constexpr double kBytesPerParticle = 600.0;
  const double need = kBytesPerParticle * static_cast<double>(n);
  const double have = static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  if (have > 0 && need > have) {
    std::ostringstream msg;
    msg << "ic.particles = " << n << " needs about " << std::setprecision(3) << need / 1e9
        << " GB of memory (" << kBytesPerParticle << " bytes per particle); this machine has " << have / 1e9 << " GB";
    params.fail("ic.particles", msg.str());
  }
}

}  // namespace

double initial_h_guess(double mass, double density, double hfact) {
  return hfact * std::cbrt(mass / density);
}

double hfact_from_params(const Params& params) {
  const double hf = params.get_double("sph.hfact");
  if (hf > 0.0) return hf;
  return Kernel(params.get_string("sph.kernel")).default_hfact();
}

double u_from_pressure(const Params& params, double pressure, double density) {
  const double gamma = params.get_double("eos.gamma");
  if (gamma > 1.0) return pressure / ((gamma - 1.0) * density);
  if (params.get_string("eos.type") == "ideal")
    params.fail("eos.gamma", "an ideal gas needs gamma > 1");
  return 1.5 * pressure / density;
}

InitialConditions make_initial_conditions(const Params& params) {
  const std::string& gen = params.get_string("ic.generator");
  if (gen != "file") check_memory_for(params);
  InitialConditions ic;
  if (gen == "file") {
    const std::string& path = params.get_string("ic.file");
    if (path.empty()) params.fail("ic.file", "ic.generator = \"file\" needs a file name");
    // into code units; read in parallel by the ranks of an MPI run
    // (MPI: each rank keeps its slice of the rows; Simulation::start adopts it.  A file
    // without smoothing lengths is read whole: the first guess of h needs every particle.)
    ic = read_initial_conditions(path, run_units_from_params(params), Comm::world(), /*keep_slices=*/true);
    ic.particles.resize(ic.particles.pos.size());
    if (ic.total) {
      std::int64_t missing_h = std::any_of(ic.particles.h.begin(), ic.particles.h.end(),
                                           [](double h) { return !(h > 0.0) || !std::isfinite(h); }) ? 1 : 0;
      if (Comm::world().max(missing_h) != 0) {
        ic = read_initial_conditions(path, run_units_from_params(params), Comm::world(), /*keep_slices=*/false);
        ic.particles.resize(ic.particles.pos.size());
      }
    }
    check_file_particles(path, ic, params);
  } else if (gen == "sod") {
    ic = make_sod(params);
  } else if (gen == "sedov") {
    ic = make_sedov(params);
  } else if (gen == "uniform") {
    ic = make_uniform(params);
  } else if (gen == "evrard") {
    ic = make_evrard(params);
  } else if (gen == "polytrope") {
    ic = make_polytrope(params);
  } else if (gen == "turbulent_cloud") {
    ic = make_turbulent_cloud(params);
  } else {
    params.fail("ic.generator", "unknown generator '" + gen + "'");
  }

  Particles& p = ic.particles;
  const std::size_t n = p.pos.size();
  // (MPI, a file read in slices: decisions over every rank's particles)
  const Comm comm = ic.total ? Comm::world() : Comm();
  if ((ic.total ? ic.total : n) == 0) params.fail("ic.generator", "the initial conditions hold no particles");
  p.resize(n);  // every array the same length (keeps what the generator set)

  // Artificial viscosity: a generator or file that left alpha unset starts at
  // viscosity.alpha.
  std::int64_t alpha_set = std::all_of(p.alpha.begin(), p.alpha.end(), [](double a) { return a == 0.0; }) ? 0 : 1;
  if (comm.max(alpha_set) == 0) std::fill(p.alpha.begin(), p.alpha.end(), params.get_double("viscosity.alpha"));

  // IDs: a generator's 1..N unless it set every one (nonzero); a file's as they are (0
  // included), unless every one is 0 (a placeholder): then 1..N, said on stderr.
  if (gen == "file") {
    std::int64_t nonzero = std::any_of(p.id.begin(), p.id.end(), [](std::uint64_t id) { return id != 0; }) ? 1 : 0;
    if (comm.max(nonzero) == 0) {
      if (Comm::world().rank() == 0)
        std::fprintf(stderr, "emden: %s: every ParticleID is 0: the particles are numbered 1..N\n",
                     params.get_string("ic.file").c_str());
      for (std::size_t i = 0; i < n; ++i) p.id[i] = ic.first + i + 1;
    }
  } else {
    std::int64_t zero_id = std::any_of(p.id.begin(), p.id.end(), [](std::uint64_t id) { return id == 0; }) ? 1 : 0;
    if (comm.max(zero_id) != 0)
      for (std::size_t i = 0; i < n; ++i) p.id[i] = ic.first + i + 1;
  }

  std::string bad_mass;
  for (std::size_t i = 0; i < n && bad_mass.empty(); ++i)
    if (!(p.mass[i] > 0.0) || !std::isfinite(p.mass[i]))
      bad_mass = "particle " + std::to_string(ic.first + i) + " has a mass that is not positive";
  bad_mass = comm.first_message(bad_mass);
  if (!bad_mass.empty()) params.fail("ic.generator", bad_mass);

  guess_missing_h(p, ic.box, hfact_from_params(params));
  if (ic.box.periodic)
    for (std::size_t i = 0; i < n; ++i) p.pos[i] = ic.box.wrap(p.pos[i]);
  return ic;
}

}  // namespace emden
