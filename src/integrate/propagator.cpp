#include "integrate/propagator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <cstdlib>

#include "integrate/limiter.hpp"
#include "util/exact_sum.hpp"
#include "util/errors.hpp"

namespace emden {

std::string negative_u_report(const Particles& p, const std::vector<std::size_t>& neg) {
  // A negative u means the step was too long for the expansion (pdV) rate: no floor is
  // applied (it would create energy); the run stops.  time.energy_factor limits such steps.
  std::ostringstream msg;
  msg << "negative internal energy in " << neg.size() << " particles (u = " << p.u[neg[0]]
      << " for the first); set time.energy_factor (e.g. 0.3) to limit the step by u / |du/dt|; first IDs:";
  for (std::size_t k = 0; k < std::min<std::size_t>(neg.size(), 5); ++k) msg << " " << p.id[neg[k]];
  return msg.str();
}

void throw_if_negative_u(const Particles& p, const Comm& comm) {
  std::vector<std::size_t> neg;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.u[i] < 0) neg.push_back(i);
  // (distributed: the report of the lowest rank that has one, on every rank)
  const std::string msg = comm.first_message(neg.empty() ? std::string() : negative_u_report(p, neg));
  if (!msg.empty()) throw RunFailure(msg);
}

void Propagator::check_support_fits_box(const Domain& d) const {
  // The minimum-image convention counts each neighbour once only while the kernel
  // support is below half the box side.  (MPI: the largest h over every rank's own
  // particles, the first in particle order among equals: the same report on any K.)
  const Particles& p = d.particles();
  const Vec3 L = d.box().size();
  const double half = 0.5 * std::min({L.x, L.y, L.z});
  const std::size_t n = d.own();
  std::size_t worst = 0;
  for (std::size_t i = 1; i < n; ++i)
    if (p.h[i] > p.h[worst]) worst = i;
  double mine[2] = {n ? p.h[worst] : -1.0, n ? static_cast<double>(p.id[worst]) : 0.0};
  const Comm& comm = d.comm();
  std::vector<double> all(2 * comm.size());
  comm.allgatherv(mine, std::vector<long long>(comm.size(), 2), all.data());
  double h = -1.0, id = 0.0;
  for (int r = 0; r < comm.size(); ++r)
    if (all[2 * r] > h) h = all[2 * r], id = all[2 * r + 1];
  if (h >= 0 && kernel_.support() * h >= half) {
    std::ostringstream msg;
    msg << "particle " << static_cast<std::uint64_t>(id) << " has kernel support " << kernel_.support() * h
        << " >= half the periodic box side " << half << ": use a wider box or more particles";
    throw RunFailure(msg.str());
  }
}

void Propagator::check_density(const DensityStats& stats) const {
  if (stats.unconverged == 0) return;
  // An h that did not converge within sph.h_max_iterations is not kept silently.
  std::ostringstream msg;
  msg << "the h-density solve did not converge for " << stats.unconverged << " particles (sph.h_max_iterations = "
      << hydro_.settings().h_max_iterations << ", sph.h_tolerance = " << hydro_.settings().h_tolerance
      << "); first IDs:";
  for (std::uint64_t id : stats.unconverged_ids) msg << " " << id;
  throw RunFailure(msg.str());
}

std::vector<std::size_t> Propagator::forces(Domain& d, double dt_prev, DensityStats& stats) const {
  std::vector<std::size_t> order;
  {
    PhaseTimer t(phases_, "tree");
    hydro_.release_buffers();  // the force records are dead here: not beside the sort's buffers
    order = d.sync(kernel_.support());
  }
  compute_forces(d, nullptr, 0, dt_prev, stats);
  d.drop_halo();
  return order;
}

namespace {
// The statistics of another density loop of the same step (a pass, a wake-up round) added.
void add_density_stats(DensityStats& st, const DensityStats& more) {
  st.iterations += more.iterations;
  st.bisections += more.bisections;
  st.max_iterations = std::max(st.max_iterations, more.max_iterations);
  st.solved += more.solved;
  st.neighbours += more.neighbours;
  st.unconverged += more.unconverged;
  st.mean_neighbours = st.solved ? static_cast<double>(st.neighbours) / static_cast<double>(st.solved) : 0.0;
}
// A later pass's statistics added to the first's; the first unconverged IDs in particle
// order (this rank's from both passes, merged by index), the pass's halo needs kept.
void merge_density_pass(DensityStats& st, DensityStats& more) {
  add_density_stats(st, more);
  std::vector<std::pair<int, std::uint64_t>> u;
  for (std::size_t k = 0; k < st.unconverged_ids.size(); ++k) u.emplace_back(st.unconverged_index[k], st.unconverged_ids[k]);
  for (std::size_t k = 0; k < more.unconverged_ids.size(); ++k)
    u.emplace_back(more.unconverged_index[k], more.unconverged_ids[k]);
  std::sort(u.begin(), u.end());
  st.unconverged_ids.clear();
  st.unconverged_index.clear();
  for (std::size_t k = 0; k < std::min<std::size_t>(5, u.size()); ++k)
    st.unconverged_index.push_back(u[k].first), st.unconverged_ids.push_back(u[k].second);
  st.absent_nodes.swap(more.absent_nodes);
  st.incomplete_groups.swap(more.incomplete_groups);
}
// The density loop's statistics summed over the ranks (each solved its own piece); the
// first unconverged IDs are the first ones in particle order, i.e. in rank order.
void reduce_density_stats(const Comm& comm, DensityStats& st) {
  if (comm.size() == 1) return;
  std::int64_t sums[5] = {st.iterations, st.bisections, st.unconverged, st.solved, st.neighbours};
  comm.allreduce_sum(sums, 5);
  st.iterations = sums[0];
  st.bisections = sums[1];
  st.unconverged = sums[2];
  st.solved = sums[3];
  st.neighbours = sums[4];
  st.max_iterations = static_cast<int>(comm.max(st.max_iterations));
  st.mean_neighbours = st.solved ? static_cast<double>(st.neighbours) / static_cast<double>(st.solved) : 0.0;
  if (st.unconverged == 0) return;
  // up to 5 IDs per rank, as two exact 32-bit halves each (-1: none)
  std::vector<double> mine(10, -1.0), all(10 * comm.size());
  for (std::size_t k = 0; k < std::min<std::size_t>(5, st.unconverged_ids.size()); ++k) {
    mine[2 * k] = static_cast<double>(st.unconverged_ids[k] >> 32);
    mine[2 * k + 1] = static_cast<double>(st.unconverged_ids[k] & 0xffffffffULL);
  }
  comm.allgatherv(mine.data(), std::vector<long long>(comm.size(), 10), all.data());
  st.unconverged_ids.clear();
  for (std::size_t k = 0; k + 1 < all.size() && st.unconverged_ids.size() < 5; k += 2)
    if (all[k] >= 0)
      st.unconverged_ids.push_back((static_cast<std::uint64_t>(all[k]) << 32) | static_cast<std::uint64_t>(all[k + 1]));
}

// What a halo particle brings (kHalo: what the density, gravity and force loops read of a
// neighbour) and what update_halo refreshes after the density loop and the viscosity switch
// (kDensityResult): flags of the field registry, particles/particles.hpp.
constexpr FieldSet kHaloFields = FieldSet::with(kHalo);
constexpr FieldSet kDensityResults = FieldSet::with(kDensityResult);

// The groups of `list` as a mask over the tree's groups.
std::vector<unsigned char> group_mask(const Octree& tree, const std::vector<int>& list) {
  std::vector<unsigned char> m(tree.groups().size(), 0);
  for (int g : list) m[g] = 1;
  return m;
}
}  // namespace

// The particles a force computation updates (all, or an ActiveSet whose steps end at ti),
// this rank's range of them, and the halo: fetch() brings the leaves a loop's walks met
// (collective) and extends the step arrays over the new halo particles (their active flags
// from their ti_end; nothing else of theirs is read).
class ForceScope {
 public:
  ForceScope(Domain& d, const ActiveSet* act, std::int64_t ti, PhaseSeconds& phases)
      : d_(d), ti_(ti), phases_(phases), has_act_(act != nullptr) {
    if (act) act_ = *act;
    range_ = d.range(active());
  }
  const ActiveSet* act() const { return has_act_ ? &act_ : nullptr; }
  const unsigned char* active() const { return has_act_ ? act_.active : nullptr; }
  const WorkRange& range() const { return range_; }
  // range() limited to the groups of `groups` (a loop's next pass).
  WorkRange again(const std::vector<unsigned char>& groups) const {
    WorkRange r = range_;
    r.only_groups = groups.data();
    return r;
  }
  void fetch(const std::vector<int>& nodes) {
    PhaseTimer tx(phases_, "exchange");
    d_.fetch_halo(nodes, kHaloFields);
    if (!has_act_) return;
    Particles& p = d_.particles();
    Domain::StepArrays& w = d_.step_arrays();
    const std::size_t n = p.size();
    w.active.resize(n);
    w.dt_own.resize(n, 0.0);
    for (std::size_t i = d_.own(); i < n; ++i) w.active[i] = p.ti_end[i] == ti_;
    act_.active = w.active.data();
    act_.dt = w.dt_own.data();
  }

 private:
  Domain& d_;
  std::int64_t ti_;
  PhaseSeconds& phases_;
  bool has_act_;
  ActiveSet act_;
  WorkRange range_;
};

void Propagator::compute_forces(Domain& d, const ActiveSet* act, std::int64_t ti, double dt_prev,
                                DensityStats& stats) const {
  ForceScope scope(d, act, ti, phases_);
  density_stage(d, scope, dt_prev, stats);
  switch_stage(d, scope.act(), dt_prev, stats);
  gravity_stage(d, scope);
  hydro_forces_stage(d, scope);
  if (d.distributed()) {
    PhaseTimer t(phases_, "exchange");
    double work = 0.0;  // this rank's measured compute of the step (Domain::add_work)
    for (std::size_t i = 0; i < d.own(); ++i)
      if (!scope.active() || scope.active()[i]) work += d.cost()[i];
    d.add_work(work);
  }
}

// Density and h.  On a distributed tree in passes: a group whose walks meet a leaf this rank
// does not hold is solved again, from the values it started with, once the halo holds it.
void Propagator::density_stage(Domain& d, ForceScope& scope, double dt_prev, DensityStats& stats) const {
  PhaseTimer t(phases_, "density");
  Particles& p = d.particles();
  const Comm& comm = d.comm();
  const double dt = scope.act() ? 0.0 : dt_prev;
  if (!d.distributed()) {
    stats = hydro_.density(p, d.tree(), dt, scope.act(), scope.range());
    return;
  }
  const std::size_t own = d.own();
  const std::vector<double> h0(p.h.begin(), p.h.begin() + own), divv0(p.divv.begin(), p.divv.begin() + own),
      u0(p.u.begin(), p.u.begin() + own);
  stats = hydro_.density(p, d.tree(), dt, scope.act(), scope.range());
  for (int pass = 1; comm.any(!stats.incomplete_groups.empty()); ++pass) {
    if (pass > 8) throw std::logic_error("density: the halo is still incomplete after 8 passes");
    scope.fetch(stats.absent_nodes);
    const std::vector<unsigned char> mask = group_mask(d.tree(), stats.incomplete_groups);
    for (int g : stats.incomplete_groups) {
      const TreeNode& nd = d.tree().nodes()[d.tree().groups()[g]];
      for (int i = nd.begin; i < nd.begin + nd.count; ++i) p.h[i] = h0[i], p.divv[i] = divv0[i], p.u[i] = u0[i];
    }
    DensityStats more = hydro_.density(p, d.tree(), dt, scope.act(), scope.again(mask));
    merge_density_pass(stats, more);
  }
}

// The density's checks (over every rank) and the viscosity switch; on a distributed domain
// the results go to the halo copies and the tree's boxes follow the new h.
void Propagator::switch_stage(Domain& d, const ActiveSet* act, double dt_prev, DensityStats& stats) const {
  if (d.distributed()) {
    PhaseTimer t(phases_, "exchange");
    reduce_density_stats(d.comm(), stats);
  }
  {
    PhaseTimer t(phases_, "density");
    check_density(stats);
    if (d.box().periodic) check_support_fits_box(d);
    hydro_.update_viscosity_switch(d.particles(), act ? 0.0 : dt_prev, act);
  }
  if (d.distributed()) {
    PhaseTimer t(phases_, "exchange");
    d.update_halo(kDensityResults);
    d.refit_distributed(kernel_.support());  // with every rank's new h
  }
}

// Self-gravity (or none: zero).  Distributed: the moments of every leaf from its owner, then
// the leaves the walks open fetched before the evaluation.
void Propagator::gravity_stage(Domain& d, ForceScope& scope) const {
  PhaseTimer t(phases_, "gravity");
  Particles& p = d.particles();
  const unsigned char* active = scope.active();
  if (!gravity_) {
    for (std::size_t i = 0; i < d.own(); ++i)
      if (!active || active[i]) p.acc_grav[i] = Vec3(), p.potential[i] = 0.0;
    return;
  }
  if (!d.distributed()) {
    if (direct_) gravity_->compute_direct(p, active);
    else gravity_->compute(p, d.tree(), active);
    return;
  }
  if (direct_) {  // every particle is a source: the whole tree as halo
    scope.fetch({0});
    const std::vector<int> sources = d.local_in_global_order();
    gravity_->compute_direct(p, scope.active(), scope.range(), &sources);
    return;
  }
  gravity_->prepare_distributed(p, d.tree(), d.own_leaf_begin(), d.own_leaf_end(),
                                [&](std::vector<double>& per_leaf, int per) {
                                  d.allgather_leaf_values(per_leaf, per, Comm::kGravity);
                                });
  scope.fetch(gravity_->absent_nodes(p, d.tree(), active, scope.range()));
  gravity_->evaluate_distributed(p, d.tree(), scope.active(), scope.range());
}

// The SPH forces, in passes on a distributed tree as the density.
void Propagator::hydro_forces_stage(Domain& d, ForceScope& scope) const {
  PhaseTimer t(phases_, "forces");
  Particles& p = d.particles();
  HaloNeeds needs = hydro_.forces(p, d.tree(), scope.act(), scope.range());
  for (int pass = 1; d.distributed() && d.comm().any(!needs.incomplete_groups.empty()); ++pass) {
    if (pass > 8) throw std::logic_error("forces: the halo is still incomplete after 8 passes");
    scope.fetch(needs.absent_nodes);
    const std::vector<unsigned char> mask = group_mask(d.tree(), needs.incomplete_groups);
    needs = hydro_.forces(p, d.tree(), scope.act(), scope.again(mask));
  }
}

void Propagator::step(Domain& d, double dt, DensityStats& stats) const {
  Particles& p = d.particles();
  const std::size_t n = p.size();
  const bool evolve_u = eos_.evolves_u();
  const HydroSettings& hs = hydro_.settings();
  const bool mm = hs.viscosity_switch == ViscositySwitch::MorrisMonaghan;
  // (the half-step values in the particles' own fields, so that a tree rebuild, which
  // reorders them and on several ranks moves them between ranks, carries them along)
  std::vector<Vec3>& v_half = p.vel_half;
  std::vector<double>& u_half = p.u_half;
  {
    // Kick by dt/2 and drift by dt with the old accelerations.
    PhaseTimer t(phases_, "integrate");
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      v_half[i] = p.vel[i] + (0.5 * dt) * p.acc[i];
      u_half[i] = evolve_u ? p.u[i] + 0.5 * dt * p.dudt[i] : p.u[i];
      p.pos[i] += dt * v_half[i];
      // Predicted end-of-step values for the velocity-dependent terms.
      p.vel[i] = v_half[i] + (0.5 * dt) * p.acc[i];
      if (evolve_u) p.u[i] = u_half[i] + 0.5 * dt * p.dudt[i];
      if (mm) {
        p.alpha[i] += dt * p.dalpha_dt[i];
        p.alpha[i] = std::min(std::max(p.alpha[i], hs.alpha_min), hs.alpha_max);
      }
    }
  }
  // A predicted u below zero would give a negative pressure in the force loop.
  if (evolve_u) throw_if_negative_u(p, d.comm());
  // (the sync reorders the particles, their half-step values with them)
  forces(d, dt, stats);
  const std::size_t n1 = p.size();  // (distributed: the rebuild may have moved particles between ranks)
  {
    // Second kick by dt/2 with the new accelerations.
    PhaseTimer t(phases_, "integrate");
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n1; ++i) {
      p.vel[i] = v_half[i] + (0.5 * dt) * p.acc[i];
      if (evolve_u) {
        p.u[i] = u_half[i] + 0.5 * dt * p.dudt[i];
        p.pressure[i] = eos_.pressure(p.rho[i], p.u[i]);
        p.cs[i] = eos_.sound_speed(p.rho[i], p.u[i]);
      }
    }
  }
}

namespace {
// A new step's bin lowered to the limiter's cap, and dt_allowed with it (the next call opens
// the step from dt_allowed, and a restart file carries it).
void lower_bin(Particles& p, std::size_t i, int cap, double tick) {
  p.time_bin[i] = std::max(0, cap);
  p.dt_allowed[i] = std::min(p.dt_allowed[i], std::ldexp(tick, p.time_bin[i]));
}
}  // namespace

void Propagator::limiter_caps(Domain& d, int levels) const {
  // The caps from the sources' walks, the halo's bins current, the leaves the walks meet
  // fetched (passes: the minima are idempotent), the halo's caps reduced into their owners'.
  Particles& p = d.particles();
  const Comm& comm = d.comm();
  const std::size_t own = d.own();
  Domain::StepArrays& w = d.step_arrays();
  d.update_halo({Field::time_bin});
  for (int pass = 0;; ++pass) {
    if (pass > 8) throw std::logic_error("limiter: the halo is still incomplete after 8 passes");
    const std::size_t held = p.size();
    w.cap.assign(held, std::numeric_limits<int>::max());
    w.source.resize(held, 0);
    WorkRange mine;  // (this rank's own particles)
    mine.end = own;
    const std::vector<int> absent =
        limiter_sweep(p, d.tree(), kernel_.support(), w.source.data(), p.time_bin.data(), levels, w.cap.data(), mine);
    if (!comm.any(!absent.empty())) break;
    PhaseTimer tx(phases_, "exchange");
    d.fetch_halo(absent, kHaloFields);
  }
  d.reduce_halo_min(w.cap);
}

void Propagator::limit_new_bins(Domain& d, int levels, double tick) const {
  // (every particle has a new bin: the limiter lowers bins only, until nothing changes)
  Particles& p = d.particles();
  const Comm& comm = d.comm();
  const std::size_t own = d.own();
  Domain::StepArrays& w = d.step_arrays();
  std::vector<unsigned char>& source = w.source;
  std::vector<int>& cap = w.cap;
  source.assign(own, 1);
  bool more = comm.any(own > 0);
  while (more) {
    limiter_caps(d, levels);
    std::fill(source.begin(), source.end(), 0);
    bool lowered = false;
    for (std::size_t i = 0; i < own; ++i)
      if (cap[i] < p.time_bin[i]) {
        lower_bin(p, i, cap[i], tick);
        source[i] = 1;
        lowered = true;
      }
    more = comm.any(lowered);
  }
  d.drop_halo();
}

namespace {
// v and u of particle i predicted to time t from its step's half-step values (the
// accelerations of its step's start act from the middle of its step).
void predict(Particles& p, const BlockTimeline& tl, std::size_t i, double t, bool evolve_u) {
  const double tb = tl.time_of(p.ti_begin[i]), te = tl.time_of(p.ti_end[i]);
  const double since_mid = t - (tb + 0.5 * (te - tb));
  p.vel[i] = p.vel_half[i] + since_mid * p.acc[i];
  if (evolve_u) p.u[i] = p.u_half[i] + since_mid * p.dudt[i];
}
}  // namespace

// A step that would have to be shorter than time.dt_min (or than the time line's tick) is a
// time-step collapse: the run stops, naming the five worst particles over every rank.
void Propagator::refuse_collapsed_steps(const Domain& d, const BlockTimeline& tl, const BlockSettings& bs) const {
  const Particles& p = d.particles();
  const Comm& comm = d.comm();
  const std::int64_t ti0 = tl.ti;
  std::vector<std::size_t> too_short;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.ti_end[i] == ti0 && (!(p.dt_allowed[i] >= bs.dt_min) || tl.bin_for(p.dt_allowed[i]) < 0))
      too_short.push_back(i);
  std::int64_t n_short = static_cast<std::int64_t>(too_short.size());
  comm.allreduce_sum(&n_short, 1);
  if (n_short == 0) return;
  std::partial_sort(too_short.begin(), too_short.begin() + std::min<std::size_t>(5, too_short.size()),
                    too_short.end(), [&](std::size_t a, std::size_t b) { return p.dt_allowed[a] < p.dt_allowed[b]; });
  // the 5 worst over every rank (dt, then ID: the same list for any number of ranks)
  std::vector<double> mine(10, std::numeric_limits<double>::infinity()), all(10 * comm.size());
  for (std::size_t k = 0; k < std::min<std::size_t>(5, too_short.size()); ++k) {
    mine[2 * k] = p.dt_allowed[too_short[k]];
    mine[2 * k + 1] = static_cast<double>(p.id[too_short[k]]);
  }
  comm.allgatherv(mine.data(), std::vector<long long>(comm.size(), 10), all.data());
  std::vector<std::pair<double, double>> worst;
  for (std::size_t k = 0; k + 1 < all.size(); k += 2)
    if (std::isfinite(all[k]) || all[k] != std::numeric_limits<double>::infinity()) worst.emplace_back(all[k], all[k + 1]);
  std::sort(worst.begin(), worst.end(), [](const auto& a, const auto& b) {
    return a.first < b.first || (!(b.first < a.first) && a.second < b.second);
  });
  std::ostringstream msg;
  msg << "time step collapse: " << n_short << " particles need a step below time.dt_min = " << bs.dt_min
      << " (or below the integer time line's resolution " << tl.tick() << "), the shortest dt = " << worst[0].first
      << "; worst IDs:";
  for (std::size_t k = 0; k < std::min<std::size_t>(5, worst.size()); ++k)
    msg << " " << static_cast<std::uint64_t>(worst[k].second);
  throw RunFailure(msg.str());
}

// Opens the steps that start at tl.ti: the longest power-of-two step within dt_allowed,
// ending on a multiple of itself (BlockTimeline::step_end), and the opening half kick.
void Propagator::open_steps(Domain& d, BlockTimeline& tl, const BlockSettings& bs, ExactSum& lost) const {
  PhaseTimer t(phases_, "integrate");
  Particles& p = d.particles();
  const long n = static_cast<long>(p.size());
  const bool evolve_u = eos_.evolves_u();
  const std::int64_t ti0 = tl.ti;
  const double t_start = tl.time_of(ti0);
  refuse_collapsed_steps(d, tl, bs);
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i)
    if (p.ti_end[i] == ti0) p.time_bin[i] = tl.bin_for(p.dt_allowed[i]);
  // At a segment's start every particle opens a step: their bins, from the criteria alone
  // where no step closed before (the run's start), go through the limiter, so that the
  // first synchronisation point does not wake up the whole cold gas around a hot spot.
  if (ti0 == 0 && bs.limiter_levels >= 0) limit_new_bins(d, bs.limiter_levels, tl.tick());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i) {
    if (p.ti_end[i] != ti0) continue;
    p.ti_begin[i] = ti0;
    p.ti_end[i] = BlockTimeline::step_end(ti0, p.time_bin[i]);
    const double dt = tl.time_of(p.ti_end[i]) - t_start;
    p.vel_half[i] = p.vel[i] + (0.5 * dt) * p.acc[i];
    p.u_half[i] = evolve_u ? p.u[i] + 0.5 * dt * p.dudt[i] : p.u[i];
  }
  if (!evolve_u)  // the heating the kick would have given u (serial: reproducible)
    for (long i = 0; i < n; ++i)
      if (p.ti_begin[i] == ti0) lost += p.mass[i] * p.dudt[i] * 0.5 * (tl.time_of(p.ti_end[i]) - t_start);
}

// Drifts every particle to ti1: positions with the half-step velocity (exact leapfrog for
// each particle's own step); velocities and u predicted with the accelerations of the
// step's start; for particles not updated at ti1 also h and rho (continuity:
// d ln rho/dt = -div v, d ln h/dt = div v / 3) and P, c_s from the EOS.
void Propagator::drift_to(Domain& d, const BlockTimeline& tl, std::int64_t ti1) const {
  PhaseTimer t(phases_, "integrate");
  Particles& p = d.particles();
  const long n = static_cast<long>(p.size());
  const bool evolve_u = eos_.evolves_u();
  const HydroSettings& hs = hydro_.settings();
  const bool mm = hs.viscosity_switch == ViscositySwitch::MorrisMonaghan;
  const double t1 = tl.time_of(ti1);
  const double dts = t1 - tl.time_of(tl.ti);
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i) {
    p.pos[i] += dts * p.vel_half[i];
    predict(p, tl, static_cast<std::size_t>(i), t1, evolve_u);
    if (p.h[i] > 0) p.h[i] *= std::min(1.25, std::max(0.8, std::exp(dts * p.divv[i] / 3.0)));
    if (p.ti_end[i] != ti1) {
      p.rho[i] *= std::exp(-dts * p.divv[i]);
      p.u[i] = eos_.internal_energy(p.rho[i], p.u[i]);
      p.pressure[i] = eos_.pressure(p.rho[i], p.u[i]);
      p.cs[i] = eos_.sound_speed(p.rho[i], p.u[i]);
    }
    if (mm) {
      p.alpha[i] += dts * p.dalpha_dt[i];
      p.alpha[i] = std::min(std::max(p.alpha[i], hs.alpha_min), hs.alpha_max);
    }
  }
}

// The tree for the particles due at ti1: rebuilt (Morton re-sort) once the active particles
// since the last build reach time.rebuild_fraction of N, else refitted (distributed: the
// pieces re-cut first if their work is unequal).
void Propagator::sync_tree(Domain& d, BlockTimeline& tl, const BlockSettings& bs, std::int64_t ti1,
                           BlockStepReport& rep) const {
  const Particles& p = d.particles();
  std::int64_t n_active = 0;
  for (std::size_t i = 0; i < p.size(); ++i) n_active += p.ti_end[i] == ti1;
  d.comm().allreduce_sum(&n_active, 1);
  rep.active = static_cast<std::size_t>(n_active);
  tl.active_since_build += n_active;
  PhaseTimer t(phases_, "tree");
  if (d.tree().empty() ||
      static_cast<double>(tl.active_since_build) >= bs.rebuild_fraction * static_cast<double>(d.global_count())) {
    hydro_.release_buffers();  // the force records are dead here: not beside the sort's buffers
    d.sync(kernel_.support());
    tl.active_since_build = 0;
    rep.rebuilt = true;
  } else if (!d.rebalance_if_needed(kernel_.support())) {
    d.refit_distributed(kernel_.support());
  }
}

// Closes the steps of the particles of `which` at tl.ti: the second half kick with the new
// forces; the longest step the criteria allow for the next one, as a bin, kept in time_bin
// for the limiter.  ti_end stays: the next block step opens the new step.
void Propagator::close_steps(Domain& d, const BlockTimeline& tl, const BlockSettings& bs,
                             const std::vector<unsigned char>& which, ExactSum& lost) const {
  Particles& p = d.particles();
  const std::vector<double>& dt_own = d.step_arrays().dt_own;
  const bool evolve_u = eos_.evolves_u();
  const long n = static_cast<long>(d.own());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i) {
    if (!which[i]) continue;
    const double h_dt = 0.5 * dt_own[i];
    p.vel[i] = p.vel_half[i] + h_dt * p.acc[i];
    if (evolve_u) {
      p.u[i] = p.u_half[i] + h_dt * p.dudt[i];
      p.pressure[i] = eos_.pressure(p.rho[i], p.u[i]);
      p.cs[i] = eos_.sound_speed(p.rho[i], p.u[i]);
    }
    p.dt_allowed[i] = bs.criteria.capped(bs.criteria.particle(p, i));
    p.time_bin[i] = std::max(0, tl.bin_for(p.dt_allowed[i]));
  }
  // (A negative final u is reported by Simulation's check after every step, as for the
  // global step.)
  if (!evolve_u)
    for (long i = 0; i < n; ++i)
      if (which[i]) lost += p.mass[i] * p.dudt[i] * 0.5 * dt_own[i];
}

// The limiter on the new steps (limiter_sweep): the new bins lowered to within 2^levels of
// every neighbour's new or current bin, until nothing changes; a particle in the middle of a
// step that is too long for a neighbour's new step is woken up (Durier & Dalla Vecchia 2012,
// MNRAS 419, 465): its step ends here at ti1, its opening half kick is corrected to the step
// it took (and its drift with it, exact for a constant acceleration), it gets density and
// forces at ti1 and a new step, and is a source of the limiter in its turn.  Every decision
// that chooses a collective is taken globally.
std::size_t Propagator::limit_and_wake(Domain& d, const BlockTimeline& tl, const BlockSettings& bs, std::int64_t ti1,
                                       DensityStats& stats, ExactSum& lost) const {
  Particles& p = d.particles();
  const Comm& comm = d.comm();
  const bool evolve_u = eos_.evolves_u();
  const double tick = tl.tick(), t1 = tl.time_of(ti1);
  Domain::StepArrays& w = d.step_arrays();
  std::vector<unsigned char>& source = w.source;  // new bins to spread to the neighbours
  std::vector<int>& cap = w.cap;
  std::vector<unsigned char>& woken = w.woken;
  source.assign(w.active.begin(), w.active.end());
  const std::size_t own = d.own();
  std::size_t woken_total = 0;
  bool more = comm.any(std::find(source.begin(), source.begin() + own, 1) != source.begin() + own);
  while (more) {
    limiter_caps(d, bs.limiter_levels);
    // apply them: lower new bins (sources again), wake up those in the middle of a step
    woken.assign(own, 0);
    std::fill(source.begin(), source.end(), 0);
    bool lowered = false, any_woken = false;
    for (std::size_t i = 0; i < own; ++i) {
      if (cap[i] >= p.time_bin[i]) continue;
      if (p.ti_end[i] == ti1) {  // a new step: shorter
        lower_bin(p, i, cap[i], tick);
        source[i] = 1;
        lowered = true;
      } else {
        woken[i] = 1;
        any_woken = true;
      }
    }
    if (comm.any(any_woken)) {
      // the woken steps end at ti1: kick (and drift) corrected from the step they opened,
      // [tb, te], to [tb, t1]
      std::size_t nw = 0;
      for (std::size_t i = 0; i < own; ++i) {
        if (!woken[i]) continue;
        ++nw;
        const double tb = tl.time_of(p.ti_begin[i]), te = tl.time_of(p.ti_end[i]);
        const double shorten = cut_step_short(p, i, tb, te, t1, evolve_u);
        if (!evolve_u) lost += p.mass[i] * p.dudt[i] * shorten;
        p.ti_end[i] = ti1;
        predict(p, tl, i, t1, evolve_u);
        w.dt_own[i] = t1 - tb;
      }
      std::int64_t nw_all = static_cast<std::int64_t>(nw);
      comm.allreduce_sum(&nw_all, 1);
      woken_total += static_cast<std::size_t>(nw_all);
      {
        PhaseTimer tt(phases_, "tree");
        d.refit_distributed(kernel_.support());
        d.update_halo({Field::pos, Field::vel, Field::u, Field::ti_end, Field::time_bin});
      }
      // density, gravity and forces of the woken ones
      w.active.assign(p.size(), 0);
      std::copy(woken.begin(), woken.end(), w.active.begin());
      w.dt_own.resize(p.size(), 0.0);
      ActiveSet act;
      act.active = w.active.data();
      act.dt = w.dt_own.data();
      DensityStats round;
      compute_forces(d, &act, ti1, 0.0, round);
      add_density_stats(stats, round);
      woken.resize(p.size(), 0);
      close_steps(d, tl, bs, woken, lost);
      for (std::size_t i = 0; i < own; ++i)  // (within the cap that woke it)
        if (woken[i] && cap[i] < p.time_bin[i]) lower_bin(p, i, cap[i], tick);
      for (std::size_t i = 0; i < own; ++i)
        if (woken[i]) source[i] = 1;
    }
    more = comm.any(lowered || any_woken);
  }
  return woken_total;
}

// Block time steps (e.g. Springel 2005, MNRAS 364, 1105, section 4; SWIFT's time bins):
// open -> next sync point -> drift -> tree -> forces of the active -> close -> limiter and
// wake-ups -> the end of the segment.
BlockStepReport Propagator::block_step(Domain& d, BlockTimeline& tl, const BlockSettings& bs,
                                       DensityStats& stats) const {
  Particles& p = d.particles();
  const Comm& comm = d.comm();
  BlockStepReport rep;
  ExactSum lost;  // rep.energy_lost, the same bits for any number of ranks
  const double t_start = tl.time_of(tl.ti);

  open_steps(d, tl, bs, lost);

  // the next synchronisation point: the earliest end of a step
  std::int64_t ti1 = BlockTimeline::kSpan;
  int min_bin = BlockTimeline::kMaxBin;
  for (std::size_t i = 0; i < p.size(); ++i) {
    ti1 = std::min(ti1, p.ti_end[i]);
    min_bin = std::min(min_bin, p.time_bin[i]);
  }
  comm.allreduce_min(&ti1, 1);
  comm.allreduce_min(&min_bin, 1);
  rep.time = tl.time_of(ti1);
  rep.dt_sync = rep.time - t_start;
  rep.dt_min_step = std::ldexp(tl.tick(), min_bin);

  drift_to(d, tl, ti1);
  if (eos_.evolves_u()) throw_if_negative_u(p, comm);
  tl.ti = ti1;
  sync_tree(d, tl, bs, ti1, rep);

  // density, gravity and forces of the particles whose step ends at ti1 (the step arrays
  // are kept in the domain between steps: fresh arrays every step would page-fault anew)
  Domain::StepArrays& w = d.step_arrays();
  const std::size_t n = p.size();  // (distributed: a rebuild may have moved particles between ranks)
  w.active.resize(n);
  w.dt_own.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    w.active[i] = p.ti_end[i] == ti1;
    w.dt_own[i] = tl.time_of(p.ti_end[i]) - tl.time_of(p.ti_begin[i]);
  }
  ActiveSet act;
  act.active = w.active.data();
  act.dt = w.dt_own.data();
  compute_forces(d, &act, ti1, 0.0, stats);
  {
    PhaseTimer t(phases_, "integrate");
    close_steps(d, tl, bs, w.active, lost);
    if (bs.limiter_levels >= 0) rep.woken = limit_and_wake(d, tl, bs, ti1, stats, lost);
  }
  d.drop_halo();
  w.active.resize(d.own());
  w.dt_own.resize(d.own());
  comm.allreduce_sum(&lost, 1);
  rep.energy_lost = lost.value();

  // the end of the segment: every particle is synchronised there
  if (ti1 == BlockTimeline::kSpan) {
    std::fill(p.ti_begin.begin(), p.ti_begin.end(), 0);
    std::fill(p.ti_end.begin(), p.ti_end.end(), 0);
    tl.open = false;
    tl.ti = 0;
  }
  return rep;
}

}  // namespace emden
