// Block (individual) time steps: the integer time line, the limiter and wake-up, and whole
// runs that must conserve, agree with the global step, be independent of the thread count
// and restart bitwise from any synchronisation point; and time.individual_steps = false
// must reproduce the global-step integrator of before block steps, bit for bit.
#include <gtest/gtest.h>
#include <omp.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "ics/initial_conditions.hpp"
#include "integrate/block_steps.hpp"
#include "integrate/simulation.hpp"
#include "io/snapshot.hpp"
#include "io/restart.hpp"
#include "io/ic_reader.hpp"
#include "test_files.hpp"
#include "test_setups.hpp"

using namespace emden;
namespace fs = std::filesystem;

namespace {

using emden_test::emden_bin;
using emden_test::slurp;
using emden_test::TempDir;

int run_emden(const std::string& args, const std::string& err_file) {
  return emden_test::shell_status(emden_bin() + " " + args + " >/dev/null 2>" + err_file);
}

// `emden ARGS` exits 0; a failure shows the exit status and the run's stderr.
::testing::AssertionResult emden_succeeds(const std::string& args, const std::string& err_file) {
  const int status = run_emden(args, err_file);
  if (status == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "exit status " << status << "\n" << slurp(err_file);
}

// ARGS with output.dir set to DIR (a TOML string).
std::string into(const std::string& args, const std::string& dir) {
  return args + " --set output.dir='\"" + dir + "\"'";
}

// Columns of energy.txt (rows after the header).
std::vector<std::vector<double>> energy_rows(const std::string& file) {
  std::ifstream in(file);
  std::string line;
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::vector<double> r;
    double x;
    while (ss >> x) r.push_back(x);
    rows.push_back(r);
  }
  return rows;
}

Params evrard_params(int n, bool individual) {
  Params p = emden_test::evrard_params(n);
  p.set("time.end", 0.6);
  p.set("time.individual_steps", individual);
  return p;
}

// Every array of two particle sets has the same bits.
void expect_same_bits(const Particles& a, const Particles& b) {
  ASSERT_EQ(a.size(), b.size());
  std::vector<std::string> differ;
  a.for_each_field([&](const FieldInfo& fa, const auto& x) {
    b.for_each_field([&](const FieldInfo& fb, const auto& y) {
      if constexpr (std::is_same_v<decltype(x), decltype(y)>) {
        if (fa.id == fb.id && std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) != 0)
          differ.push_back(fa.name);
      }
    });
  });
  EXPECT_TRUE(differ.empty()) << "fields differ: " << ::testing::PrintToString(differ);
}

}  // namespace

// ------------------------------------------------------------------ the integer time line

TEST(BlockTimeline, BinsArePowersOfTwoWithinTheAllowedStep) {
  BlockTimeline tl;
  tl.begin(0.3, 0.4);
  const double tick = tl.tick();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int k = 0; k < 2000; ++k) {
    const double dt = tick * std::pow(2.0, 55.0 * U(rng) - 2.0);
    const int b = tl.bin_for(dt);
    if (dt < tick) {
      EXPECT_EQ(b, -1);
      continue;
    }
    ASSERT_GE(b, 0);
    ASSERT_LE(b, BlockTimeline::kMaxBin);
    EXPECT_LE(std::ldexp(tick, b), dt) << dt;
    if (b < BlockTimeline::kMaxBin) {
      EXPECT_GT(std::ldexp(tick, b + 1), dt) << dt;
    }
  }
  EXPECT_EQ(tl.bin_for(1e300), BlockTimeline::kMaxBin);
  // The segment's end is its end time exactly, whatever the rounding of t0 + (t1 - t0).
  EXPECT_EQ(tl.time_of(BlockTimeline::kSpan), 0.4);
  EXPECT_EQ(tl.time_of(0), 0.3);
}

TEST(BlockTimeline, AStepEndsOnAMultipleOfItsLengthWithinItsLength) {
  // From any tick k, a step of bin b ends on the next multiple of 2^b: k + 2^b where k is a
  // multiple, the shorter remainder where it is not; the segment's end is a multiple of
  // every bin.
  EXPECT_EQ(BlockTimeline::step_end(0, 5), 32);
  EXPECT_EQ(BlockTimeline::step_end(32, 5), 64);
  EXPECT_EQ(BlockTimeline::step_end(40, 5), 64);
  EXPECT_EQ(BlockTimeline::step_end(12, 0), 13);
  EXPECT_EQ(BlockTimeline::step_end(BlockTimeline::kSpan - 1, BlockTimeline::kMaxBin), BlockTimeline::kSpan);
  std::mt19937_64 rng(5);
  for (int t = 0; t < 5000; ++t) {
    const int b = static_cast<int>(rng() % (BlockTimeline::kMaxBin + 1));
    const std::int64_t k = static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(BlockTimeline::kSpan));
    const std::int64_t e = BlockTimeline::step_end(k, b);
    EXPECT_EQ(e % (std::int64_t(1) << b), 0);
    EXPECT_GT(e, k);
    EXPECT_LE(e - k, std::int64_t(1) << b);
    EXPECT_LE(e, BlockTimeline::kSpan);
  }
}

// ------------------------------------------------------------------ the limiter

namespace {
// After a block step (a synchronisation point), the limiter on the new steps: for every
// pair of neighbours (r < zeta max(h_i, h_j), as the force loop's pairs) of which one, i,
// has just been given a new step (its step ends here; time_bin holds its new bin), the other
// steps at most 2^levels times longer or shorter, whether its step is new too or is in
// progress.  Returns the number of violating pairs.
std::size_t limiter_violations(const Simulation& sim, int levels) {
  const Particles& p = sim.particles();
  const std::int64_t ti = sim.timeline().ti;
  const double zeta = sim.kernel().support();
  std::size_t bad = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.ti_end[i] != ti) continue;
    for (std::size_t j = 0; j < p.size(); ++j) {
      if (j == i || (p.ti_end[j] == ti && j < i)) continue;  // (each new-new pair once)
      const double r = norm(sim.box().separation(p.pos[i], p.pos[j]));
      if (r >= zeta * std::max(p.h[i], p.h[j])) continue;
      if (std::abs(p.time_bin[j] - p.time_bin[i]) > levels) ++bad;
    }
  }
  return bad;
}

Params sedov_params(double limiter) {
  Params p;
  p.set("ic.generator", std::string("sedov"));
  p.set("ic.particles", std::int64_t(4096));
  p.set("time.end", 0.05);
  p.set("time.limiter_factor", limiter);
  p.set("time.courant", 0.2);  // (as params/sedov.toml)
  return p;
}

// The shock radius of a blast centred in the unit box: the centre of the shell (of 64 in
// r < 0.5) with the largest mass-weighted mean SPH density (as analysis/sedov.py).
double shock_radius(const Particles& p) {
  const int nb = 64;
  const double w = 0.5 / nb;
  std::vector<double> mr(nb, 0.0), m(nb, 0.0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const int k = static_cast<int>(norm(p.pos[i] - Vec3(0.5, 0.5, 0.5)) / w);
    if (k < nb) mr[k] += p.mass[i] * p.rho[i], m[k] += p.mass[i];
  }
  int best = 0;
  for (int k = 0; k < nb; ++k)
    if (m[k] > 0 && mr[k] / m[k] > mr[best] / std::max(m[best], 1e-300)) best = k;
  return (best + 0.5) * w;
}
}  // namespace

TEST(BlockLimiter, NewStepsKeepWithinTheFactorOfEveryNeighboursStep) {
  // A Sedov blast into a cold medium (Saitoh & Makino 2009): the hot centre takes steps
  // thousands of times shorter than the cold gas around it.  After every synchronisation
  // point no new step differs from a neighbour's (new or in progress) by more than the
  // limiter factor 4, and cold neighbours were woken up (their steps cut short); without
  // the limiter many pairs violate it (so the check bites) and the blast is wrong: the
  // shock lags the Sedov-Taylor radius R = 1.15167 (E t^2 / rho)^(1/5) (1.7% at this N
  // with the limiter, 11% without) and energy is lost (0.82 of E left).
  auto run = [](double limiter, std::size_t& bad, double& radius, double& energy) {
    Params params = sedov_params(limiter);
    Simulation sim(params);
    sim.start(make_initial_conditions(params));
    bad = 0;
    while (true) {
      if (!sim.timeline().open) sim.begin_segment(params.get_double("time.end"));
      sim.block_step();
      if (!sim.timeline().open) break;
      bad += limiter_violations(sim, 2);
    }
    radius = shock_radius(sim.particles());
    const Energies e = sim.energies();
    energy = e.kin + e.therm;
  };
  std::size_t bad = 0;
  double r = 0, e = 0;
  const double R = 1.15167 * std::pow(0.05 * 0.05, 0.2);
  run(4.0, bad, r, e);
  EXPECT_EQ(bad, 0u);
  EXPECT_LT(std::abs(r / R - 1.0), 0.05) << r << " against " << R;
  EXPECT_NEAR(e, 1.0, 2e-3);
  run(0.0, bad, r, e);
  EXPECT_GT(bad, 100u);
  EXPECT_GT(std::abs(r / R - 1.0), 0.08) << r << " against " << R;
  EXPECT_LT(e, 0.95);
}

// ------------------------------------------------------------------ whole runs

TEST(BlockSteps, ThreadCountIndependentBitForBit) {
  auto run = [](int threads) {
    omp_set_num_threads(threads);
    Params params = evrard_params(1500, true);
    Simulation sim(params);
    sim.start(make_initial_conditions(params));
    for (int s = 0; s < 40; ++s) {
      if (!sim.timeline().open) sim.begin_segment(0.6);
      sim.block_step();
    }
    return sim.particles();
  };
  const Particles a = run(1), b = run(2);
  omp_set_num_threads(2);
  expect_same_bits(a, b);
}

TEST(BlockSteps, EvrardConservesEnergyAndAgreesWithTheGlobalStep) {
  // Evrard collapse, N = 2000, to t = 0.6 (into the collapse).  Block steps update each
  // particle on its own criteria: far fewer updates, energy conserved within 1e-3 of
  // |E_tot| (the time-integration error of the long steps of the envelope; 5e-4
  // measured), and the energies within 1.5e-3 |E_pot| of the global-step run's.
  const TempDir tmp("emden_block");
  // The built-in step factors (C = 0.3, f = 0.25), under which the steps differ most between
  // particles: params/evrard.toml's own (C = 0.6, f = 0.06) make the force criterion decide
  // nearly every step of the infall at this N, nearly the same for every particle, so block
  // steps then take more updates than one global step (79 629 against 65 736 to t = 0.6).
  const std::string common =
      "run params/evrard.toml --set ic.particles=2000 --set time.end=0.6 --set run.threads=2 "
      "--set time.courant=0.3 --set time.force_factor=0.25";
  ASSERT_TRUE(emden_succeeds(into(common, tmp.file("block")), tmp.file("e1")));
  ASSERT_TRUE(emden_succeeds(into(common + " --set time.individual_steps=false", tmp.file("global")), tmp.file("e2")));
  const auto b = energy_rows(tmp.file("block/energy.txt")), g = energy_rows(tmp.file("global/energy.txt"));
  ASSERT_GE(b.size(), 3u);
  const std::vector<double>& b1 = b.back();
  const std::vector<double>& g1 = g.back();
  ASSERT_EQ(b1[0], 0.6);
  ASSERT_EQ(g1[0], 0.6);
  double max_err = 0;
  for (const auto& r : b) max_err = std::max(max_err, std::abs(r[13]));
  EXPECT_LT(max_err, 1e-3);
  // (the leapfrog's truncation error, far above round-off: below 1e-6 the column would not
  // be measuring the integration)
  EXPECT_GT(max_err, 1e-6);
  // Both runs are second-order integrations of the same equations, each within 1e-3 |E_tot|
  // (|E_tot| = 0.7 |E_pot| here) of energy conservation: their kinetic, thermal and
  // potential energies differ by about the sum of the two errors, 1.5e-3 |E_pot|
  // (5e-4 measured).
  const double epot = std::abs(g1[5]);
  for (int c : {3, 4, 5}) EXPECT_LT(std::abs(b1[c] - g1[c]), 1.5e-3 * epot) << "column " << c;
  // Updates: the summaries' particle_updates.
  auto updates = [](const std::string& summary) {
    const std::string s = slurp(summary);
    const auto k = s.find("\"particle_updates\": ");
    return std::atof(s.c_str() + k + 20);
  };
  EXPECT_LT(updates(tmp.file("block/summary.json")), 0.6 * updates(tmp.file("global/summary.json")));
}

TEST(BlockSteps, RestartFromBetweenSynchronisationPointsIsBitwise) {
  // time.max_steps stops the run between two synchronisation points of all particles (its
  // restart file holds a half-finished segment); continuing it must give the same bits as
  // the run that never stopped.
  const TempDir tmp("emden_block");
  const std::string common =
      "run params/evrard.toml --set ic.particles=1200 --set time.end=0.3 --set run.threads=2 "
      "--set output.snapshot_interval=0.15";
  ASSERT_TRUE(emden_succeeds(into(common, tmp.file("whole")), tmp.file("e1")));
  ASSERT_TRUE(emden_succeeds(into(common + " --set time.max_steps=7", tmp.file("split")), tmp.file("e2")));
  {
    Particles p;
    SnapshotMeta m;
    RestartState st;
    read_restart(tmp.file("split/restart_0000.hdf5"), p, m, st);
    ASSERT_EQ(st.counters.at("block_open"), 1) << "the stop should fall inside a segment";
    EXPECT_GT(st.counters.at("block_ti"), 0);
  }
  // Output times inside the half-finished segment cannot be honoured: refused, nothing touched.
  const std::string before = slurp(tmp.file("split/energy.txt"));
  EXPECT_EQ(run_emden(common + " --set output.snapshot_interval=0.01 --restart " + tmp.file("split/restart_0000.hdf5"),
                      tmp.file("e4")),
            2)
      << slurp(tmp.file("e4"));
  EXPECT_NE(slurp(tmp.file("e4")).find("between synchronisation points"), std::string::npos) << slurp(tmp.file("e4"));
  EXPECT_EQ(slurp(tmp.file("split/energy.txt")), before);
  ASSERT_TRUE(emden_succeeds(common + " --restart " + tmp.file("split/restart_0000.hdf5"), tmp.file("e3")));
  EXPECT_EQ(slurp(tmp.file("whole/energy.txt")), slurp(tmp.file("split/energy.txt")));
  for (const char* snap : {"snapshot_0001.hdf5", "snapshot_0002.hdf5"}) {
    InitialConditions x = read_initial_conditions(tmp.file("whole/" + std::string(snap)));
    InitialConditions y = read_initial_conditions(tmp.file("split/" + std::string(snap)));
    EXPECT_EQ(x.time, y.time);
    expect_same_bits(x.particles, y.particles);
  }
}

TEST(BlockSteps, GlobalStepReproducesTheIntegratorBeforeBlockStepsBitForBit) {
  // tests/reference/global_steps/commands.sh: energy.txt of four runs made before block
  // steps existed (commit 5528142; its sums made exact since, the trajectories unchanged:
  // commands.sh).  time.individual_steps = false must give the same bytes,
  // with that time's gravity defaults (geometric criterion, quadrupole nodes; since then
  // the relative criterion with octupoles) and time-step factors.
  const TempDir tmp("emden_block");
  const std::string ref = "tests/reference/global_steps/";
  ASSERT_TRUE(fs::exists(ref + "sod.energy.txt")) << "run from the repository root";
  const std::string old_gravity = " --set gravity.criterion='\"geometric\"' --set gravity.multipole_order=2";
  // (and, for the Evrard file, the time-step factors the references were made with; the
  // file sets courant = 0.6, force_factor = 0.06)
  const std::string old_steps = " --set time.courant=0.3 --set time.force_factor=0.25";
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"sod", "params/sod.toml --set ic.spacing=0.03125 --set time.end=0.05"},
      {"evr", "params/evrard.toml --set ic.particles=2000 --set time.end=0.6" + old_gravity + old_steps},
      {"sed", "params/sedov.toml --set ic.particles=3000 --set time.end=0.01 --set viscosity.switch='\"morris_monaghan\"'"},
      {"cloud", "params/turbulent_cloud.toml --set ic.particles=2000 --set time.end=0.02" + old_gravity},
  };
  for (const auto& [name, args] : runs) {
    const std::string out = tmp.file(name);
    ASSERT_TRUE(emden_succeeds(into("run " + args + " --set run.threads=2 --set time.individual_steps=false", out),
                               tmp.file("err")));
    EXPECT_EQ(slurp(out + "/energy.txt"), slurp(ref + name + ".energy.txt")) << name;
  }
}

namespace {
// The stirred box of the test below, run to t = 1 with Courant factor C; the density check
// after 80 steps (particles just updated, against a brute-force sum).
struct StirredRun {
  bool crossed = false;
  int checked = 0;
  double worst_rho = 0.0;          // the largest relative density difference
  double momentum_change = 0.0;    // |p(1) - p(0)| / sum m |v(0)|
  double kin_ratio = 0.0;          // E_kin(1) / E_kin(0)
  double t_end = 0.0;
};
StirredRun stirred_box(double courant) {
  Params params = emden_test::turbulent_box_params(1728);
  params.set("time.courant", courant);
  Simulation sim(params);
  InitialConditions ic = make_initial_conditions(params);
  emden_test::stir(ic.particles, 11, 2.0);
  sim.start(std::move(ic));
  const Energies e0 = sim.energies();
  double pscale = 0;
  for (std::size_t i = 0; i < sim.particles().size(); ++i) pscale += sim.particles().mass[i] * norm(sim.particles().vel[i]);
  StirredRun out;
  for (int s = 0; s < 80; ++s) {
    if (!sim.timeline().open) sim.begin_segment(1.0);
    sim.block_step();
    const Box& box = sim.box();
    for (const Vec3& x : sim.particles().pos)
      for (int k = 0; k < 3; ++k) out.crossed = out.crossed || x[k] < box.lo[k] || x[k] >= box.hi[k];
  }
  // Density of the particles just updated against brute force over minimum images.
  const Particles& p = sim.particles();
  const double zeta = sim.kernel().support();
  for (std::size_t i = 0; i < p.size() && out.checked < 40; ++i) {
    if (p.ti_end[i] != sim.timeline().ti) continue;
    double rho = 0;
    for (std::size_t j = 0; j < p.size(); ++j) {
      const double r = norm(sim.box().separation(p.pos[i], p.pos[j]));
      if (r < zeta * p.h[i]) rho += p.mass[j] * sim.kernel().w(r / p.h[i]) / (p.h[i] * p.h[i] * p.h[i]);
    }
    out.worst_rho = std::max(out.worst_rho, std::abs(rho - p.rho[i]) / rho);
    ++out.checked;
  }
  while (sim.timeline().open) sim.block_step();  // (energies need every particle at one time)
  const Energies e1 = sim.energies();
  out.momentum_change = norm(e1.momentum - e0.momentum) / pscale;
  out.kin_ratio = e1.kin / e0.kin;
  out.t_end = sim.time();
  return out;
}
}  // namespace

TEST(BlockSteps, StirredPeriodicBoxStaysConsistentBetweenTreeRebuilds) {
  // A periodic box with supersonic random velocities: particles cross the boundary
  // between tree rebuilds (refits keep the unwrapped positions).  The run must keep every
  // neighbour (density equal to a fresh brute-force sum), conserve momentum to the level of
  // the time-asymmetric kicks, and dissipate kinetic energy.
  const StirredRun a = stirred_box(0.3), b = stirred_box(0.15);
  EXPECT_TRUE(a.crossed) << "no particle left the box between rebuilds: the check is idle";
  EXPECT_GT(a.checked, 0);
  EXPECT_LT(a.worst_rho, 1e-12);
  ASSERT_EQ(a.t_end, 1.0);
  ASSERT_EQ(b.t_end, 1.0);
  // Block steps kick the two members of a pair at different times: momentum is conserved
  // to the time-integration error, not to round-off (round-off with one global step), so
  // the change must fall as the steps are shortened (at least as the first power of the
  // step: 0.36 measured for half the Courant factor, 1.2e-5 -> 4.4e-6), and at C = 0.3
  // stay a small fraction of sum m |v|.
  std::printf("momentum change / sum m abs(v): %.3e (C = 0.3), %.3e (C = 0.15)\n", a.momentum_change,
              b.momentum_change);
  EXPECT_LT(b.momentum_change, 0.6 * a.momentum_change);
  EXPECT_LT(a.momentum_change, 3e-5);
  // Velocity noise on the kernel scale (lambda ~ 2h ~ 0.17, v_rms = 2) is dissipated on
  // tau ~ lambda / v_rms ~ 0.08; even the slower decay of supersonic turbulence,
  // E ~ E0 / (1 + t / tau) (Mac Low et al. 1998), leaves at most 0.08 E0 at t = 1.
  EXPECT_LT(a.kin_ratio, 0.1);
}
