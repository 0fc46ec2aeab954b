#include "integrate/simulation.hpp"
#include "io/restart.hpp"

#include <sys/resource.h>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "parallel/comm.hpp"
#include "util/signals.hpp"
#include <unistd.h>

namespace emden {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The folder that holds a file ("." for a bare name).
std::string folder_of(const std::string& file) {
  const fs::path parent = fs::path(file).parent_path();
  return parent.empty() ? "." : parent.string();
}

std::string numbered(const std::string& dir, const char* stem, std::int64_t k) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%04lld.hdf5", stem, static_cast<long long>(k));
  return (fs::path(dir) / buf).string();
}

// Relative slack when comparing simulation times with output times.
constexpr double kTimeEps = 1e-12;

// The first multiple of `interval` after time t (multiples, not accumulated sums, so that
// 10 x 0.1 lands on 1 exactly), clamped onto t_end when within rounding of it.
// The multiple k * interval as the double nearest its 15-digit decimal value, so that
// output times equal the same numbers written in a parameter file (3 x 0.1 is 0.3, not
// 0.30000000000000004): a run to time.end = 0.3 and a run to 0.5 then share the step
// that lands on 0.3, and a restart from the first continues as the second.
double decimal_multiple(double k, double interval) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.15g", k * interval);
  return std::strtod(buf, nullptr);
}

double next_multiple(double t, double interval, double t_end, double eps) {
  double k = std::floor(t / interval + eps) + 1.0;
  double next = decimal_multiple(k, interval);
  if (next <= t + eps * std::max(1.0, std::abs(t))) next = decimal_multiple(k + 1.0, interval);
  if (std::abs(next - t_end) <= eps * std::max(1.0, std::abs(t_end))) next = t_end;
  return next;
}

}  // namespace

Simulation::Simulation(const Params& params)
    : params_(params),
      kernel_(params.get_string("sph.kernel")),
      eos_(EquationOfState::from_params(params)),
      hydro_settings_(HydroSettings::from_params(params, kernel_)) {
  hydro_ = std::make_unique<Hydro>(kernel_, eos_, hydro_settings_);
  if (params_.get_bool("gravity.enabled")) {
    gravity_ = std::make_unique<Gravity>(kernel_, GravitySettings::from_params(params_));
    gravity_direct_ = params_.get_string("gravity.solver") == "direct";
    gravity_softening_ = params_.get_double("gravity.softening");
  }
  propagator_ = std::make_unique<Propagator>(kernel_, eos_, *hydro_, gravity_.get(), gravity_direct_, phase_s_);
  criteria_.courant = params_.get_double("time.courant");
  criteria_.force_factor = params_.get_double("time.force_factor");
  criteria_.energy_factor = params_.get_double("time.energy_factor");
  criteria_.eps_fixed = gravity_ ? gravity_softening_ : 0.0;
  criteria_.evolve_u = eos_.evolves_u();
  criteria_.dt_max = params_.get_double("time.dt_max");
  individual_ = params_.get_bool("time.individual_steps");
  block_.criteria = criteria_;
  block_.dt_min = params_.get_double("time.dt_min");
  const double limiter = params_.get_double("time.limiter_factor");
  if (limiter > 0 && limiter < 1) params_.fail("time.limiter_factor", "must be 0 (off) or at least 1");
  block_.limiter_levels = limiter > 0 ? static_cast<int>(std::floor(std::log2(limiter))) : -1;
  t_end_ = params_.get_double("time.end");
  out_dir_ = params_.get_string("output.dir");
  const std::int64_t threads = params_.get_int("run.threads");
  if (threads > 0) omp_set_num_threads(static_cast<int>(threads));
}

void Simulation::start(InitialConditions ic) {
  p_ = std::move(ic.particles);
  if (ic.total) domain_.adopt_slice(ic.total);  // (MPI: an IC file read in slices)
  domain_.set_box(ic.box);
  time_ = ic.time;
  if (gravity_ && domain_.box().periodic)
    params_.fail("gravity.enabled", "self-gravity with periodic boundaries is not supported yet");
  if (domain_.global_count() == 0) params_.fail("ic.generator", "the initial conditions hold no particles");
  check_neighbour_number();
  // The generators start every particle at viscosity.alpha; without a switch it stays there.
  if (hydro_settings_.viscosity_switch == ViscositySwitch::None)
    std::fill(p_.alpha.begin(), p_.alpha.end(), hydro_settings_.alpha);
  // MPI: each rank keeps its share; the first force evaluation sorts them along the Morton
  // curve and moves each to the rank of its piece (Domain::distribute).
  domain_.keep_slice();
  step_ = 0;
  dt_prev_ = 0.0;
  compute_forces(0.0);
  if (ic.relax.time > 0) relax(ic.relax);
  dt_next_ = timestep();
  if (individual_) init_block_steps();
  const double snap_dt = params_.get_double("output.snapshot_interval");
  const double ckpt_dt = params_.get_double("output.checkpoint_interval");
  next_snapshot_ = snap_dt > 0 ? next_multiple(time_, snap_dt, t_end_, 1e-9) : t_end_;
  next_checkpoint_ = ckpt_dt > 0 ? next_multiple(time_, ckpt_dt, t_end_, 1e-9) : INFINITY;
  next_energy_ = time_;
  snapshot_index_ = 0;
  checkpoint_index_ = 0;
  particle_updates_ = 0;
  e_lost_ = 0.0;
  e_tot0_ = energies().tot;
  check_initial_state();
}

void Simulation::check_run_outputs() const {
  // With block steps the first step must be above the time line's tick over the first
  // segment (2^-48 of it), which ends at the first output time or, with an energy
  // interval, at the first energy row after the one at the start.  (A step below
  // time.dt_min is a time-step collapse of the first step: exit 1, as any later one.)
  double target = next_output_time();
  const double energy_dt = params_.get_double("output.energy_interval");
  if (energy_dt > 0) target = std::min(target, next_multiple(time_, energy_dt, t_end_, 1e-9));
  const double segment = target - time_;
  if (individual_ && dt_next_ < segment / static_cast<double>(BlockTimeline::kSpan)) {
    std::ostringstream msg;
    msg << "the first time step " << dt_next_ << " is below the resolution " << segment / static_cast<double>(BlockTimeline::kSpan)
        << " of the integer time line over the first output interval (" << segment
        << "): set a shorter output.snapshot_interval or output.energy_interval";
    params_.fail(params_.origin("output.snapshot_interval") != "default" ? "output.snapshot_interval" : "time.end",
                 msg.str());
  }
  // A bounded number of outputs (a run that would write more files or rows than any disk holds).
  constexpr double kMaxOutputs = 1e7;
  for (const char* key : {"output.snapshot_interval", "output.checkpoint_interval", "output.energy_interval"}) {
    const double dt = params_.get_double(key);
    const double count = dt > 0 ? (t_end_ - time_) / dt : 0.0;
    if (count > kMaxOutputs) {
      std::ostringstream msg;
      msg << "(time.end - start) / " << key << " = " << count << " outputs, more than " << kMaxOutputs
          << ": set a longer interval or an earlier time.end";
      params_.fail(key, msg.str());
    }
  }
}

std::string Simulation::user_physics_keys(std::string* blame) const {
  std::string list, from_file, from_set;
  int shown = 0;
  for (const auto& [key, literal] : params_.resolved()) {
    const std::string where = params_.origin(key);
    if (where == "default" || key.rfind("output.", 0) == 0 || key.rfind("run.", 0) == 0) continue;
    (where == "--set" ? from_set : from_file) = key;
    if (shown++ < 6) list += (list.empty() ? "" : ", ") + key + " = " + literal;
  }
  if (blame) *blame = !from_set.empty() ? from_set : (!from_file.empty() ? from_file : "ic.generator");
  return list.empty() ? "" : " (parameters set: " + list + (shown > 6 ? ", ..." : "") + ")";
}

void Simulation::check_initial_state() const {
  // (refused: named after the physics keys the user set)
  auto refuse = [&](const std::string& why) {
    std::string blame;
    const std::string keys = user_physics_keys(&blame);
    params_.fail(blame, why + keys);
  };
  // Every particle finite (the first report over the ranks).
  std::string mine;
  for (std::size_t i = 0; i < p_.size() && mine.empty(); ++i) {
    const char* what = !std::isfinite(norm2(p_.pos[i]))   ? "position"
                       : !std::isfinite(norm2(p_.vel[i])) ? "velocity"
                       : !std::isfinite(p_.u[i])          ? "internal energy"
                       : !std::isfinite(p_.rho[i])        ? "density"
                       : !std::isfinite(p_.h[i])          ? "smoothing length"
                       : !std::isfinite(p_.pressure[i])   ? "pressure"
                       : !std::isfinite(norm2(p_.acc[i])) ? "acceleration"
                                                          : nullptr;
    if (what) mine = std::string("particle ") + std::to_string(p_.id[i]) + " has a non-finite " + what;
  }
  const std::string bad = domain_.comm().first_message(mine);
  if (!bad.empty()) refuse("the initial state is not finite: " + bad);
  const Energies e = energies();
  if (!std::isfinite(e.tot) || !std::isfinite(e.kin) || !std::isfinite(e.pot) || !std::isfinite(e.therm))
    refuse("the initial energies are not finite");
  // Code units whose derived units (velocity, energy) stay finite and positive in cgs.
  const RunUnits u = run_units_from_params(params_);
  const double vel = u.length_cm / u.time_s, energy = u.mass_g * vel * vel;
  const std::pair<const char*, double> derived[] = {
      {"length", u.length_cm}, {"mass", u.mass_g}, {"time", u.time_s}, {"velocity", vel}, {"energy", energy}};
  for (const auto& [what, v] : derived)
    if (!(v > 0) || !std::isfinite(v)) {
      std::ostringstream msg;
      msg << "the code units give a " << what
          << " unit of " << v << " cgs, not a positive finite number (length " << u.length_cm << " cm, mass "
          << u.mass_g << " g, time " << u.time_s << " s)";
      // (the bad unit's own key where the user set it; a derived one's, the time unit that
      // makes G = 1 included: the first of them the user set)
      std::string own = std::string(what) == "length" ? "units.length_cm"
                        : std::string(what) == "mass" ? "units.mass_g"
                        : std::string(what) == "time" ? "units.time_s"
                                                      : "";
      if (!own.empty() && params_.origin(own) == "default") own.clear();
      const char* key = !own.empty()                                   ? own.c_str()
                        : params_.origin("units.length_cm") != "default" ? "units.length_cm"
                        : params_.origin("units.mass_g") != "default"    ? "units.mass_g"
                                                                         : "units.time_s";
      params_.fail(key, msg.str());
    }
}

void Simulation::check_neighbour_number() const {
  // h = hfact (m/rho)^(1/3) puts (4 pi / 3) (s hfact)^3 neighbours inside the kernel
  // support s h (s: the kernel's support ratio); with fewer particles h grows without bound.
  const double z = kernel_.support() * hydro_settings_.hfact;
  const double n_neigh = 4.0 * M_PI / 3.0 * z * z * z;
  if (static_cast<double>(domain_.global_count()) < n_neigh + 1.0) {
    std::ostringstream msg;
    msg << "the initial conditions hold " << domain_.global_count() << " particles, fewer than the kernel's neighbour number "
        << std::setprecision(3) << n_neigh << " + 1 (sph.kernel = " << kernel_.name() << ", sph.hfact = "
        << hydro_settings_.hfact << "): use more particles or a smaller sph.hfact";
    params_.fail(params_.get_string("ic.generator") == "file" ? "ic.file" : "ic.particles", msg.str());
  }
}

std::vector<std::size_t> Simulation::compute_forces(double dt_prev) {
  DensityStats ds;
  std::vector<std::size_t> order;
  try {
    order = propagator_->forces(domain_, dt_prev, ds);
  } catch (const RunFailure& e) {
    throw RunFailure(at_step() + e.what());
  }
  record_density_stats(ds, domain_.global_count());
  return order;
}

std::string Simulation::at_step() const {
  std::ostringstream msg;
  msg << "at step " << step_ << ", time " << time_ << ": ";
  return msg.str();
}

void Simulation::record_density_stats(const DensityStats& ds, std::size_t solved) {
  h_iterations_ += ds.iterations;
  h_bisections_ += ds.bisections;
  neighbours_sum_ += ds.mean_neighbours * static_cast<double>(solved);
  density_solved_ += static_cast<std::int64_t>(solved);
  ++density_calls_;
}

void Simulation::init_block_steps() {
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i) {
    p_.ti_begin[i] = p_.ti_end[i] = 0;
    p_.time_bin[i] = 0;
    p_.dt_allowed[i] = criteria_.capped(criteria_.particle(p_, i));
  }
  timeline_ = BlockTimeline();
}

double Simulation::next_output_time() const {
  double target = std::min(next_snapshot_, t_end_);
  if (std::isfinite(next_checkpoint_)) target = std::min(target, next_checkpoint_);
  return target;
}

double Simulation::next_sync_target() const {
  const double target = next_output_time();
  return params_.get_double("output.energy_interval") > 0 ? std::min(target, next_energy_) : target;
}

std::size_t Simulation::block_step() {
  DensityStats ds;
  BlockStepReport r;
  try {
    r = propagator_->block_step(domain_, timeline_, block_, ds);
  } catch (const RunFailure& e) {
    throw RunFailure(at_step() + e.what());
  }
  record_density_stats(ds, r.active + r.woken);
  e_lost_ += r.energy_lost;
  time_ = r.time;  // the segment's end exactly when the step closed it
  dt_prev_ = r.dt_sync;
  dt_shortest_ = r.dt_min_step;
  ++step_;
  particle_updates_ += static_cast<std::int64_t>(r.active + r.woken);
  return r.active + r.woken;  // (all N: every particle is synchronised at this time)
}

void Simulation::relax(const Relaxation& rx) {
  if (!eos_.evolves_u()) params_.fail("ic.relax_time", "relaxation needs eos.type = \"ideal\"");
  // (p_.size() read afresh each time: on several ranks a tree rebuild moves particles)
  const double gm1 = eos_.gamma - 1.0;
  auto hold_entropy = [&]() {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      p_.u[i] = rx.K * std::pow(p_.rho[i], rx.Gamma - 1.0) / gm1;
      p_.pressure[i] = eos_.pressure(p_.rho[i], p_.u[i]);
      p_.cs[i] = eos_.sound_speed(p_.rho[i], p_.u[i]);
    }
  };
  hold_entropy();
  compute_forces(0.0);
  double t = 0.0;
  std::int64_t steps = 0;
  const double interval = params_.get_double("output.progress_interval");
  const Clock::time_point relax_start = Clock::now();
  Clock::time_point last_line = relax_start;
  std::fprintf(stderr, "emden: relaxing the initial conditions for t = %g (fixed entropy, damped velocities)\n", rx.time);
  while (t < rx.time * (1 - 1e-12)) {
    const double dt = std::min(timestep(), rx.time - t);
    step(dt);
    t += dt;
    ++steps;
    if (interval <= 0 || seconds_since(last_line) >= interval) {
      last_line = Clock::now();
      const double wall = seconds_since(relax_start);
      std::fprintf(stderr, "emden: relaxing: t = %.4g / %.4g  step %lld  dt %.3e  ETA %.0f s\n", t, rx.time,
                   static_cast<long long>(steps), dt, t > 0 ? wall * (rx.time - t) / t : 0.0);
    }
    const double damp = std::exp(-rx.damping * dt);
    for (std::size_t i = 0; i < p_.size(); ++i) p_.vel[i] *= damp;
    hold_entropy();
    check_finite();
  }
  // Start the real run: velocities, energy factor, fresh clocks and forces.
  for (std::size_t i = 0; i < p_.size(); ++i) {
    const Vec3& x = p_.pos[i];
    p_.vel[i] = rx.omega * Vec3(-x.y, x.x, 0.0) + (rx.velocity_scale / rx.radius) * x;
    p_.u[i] *= rx.energy_factor;
    p_.alpha[i] = hydro_settings_.alpha;
  }
  std::fprintf(stderr, "emden: relaxed the initial conditions for t = %g in %lld steps\n", rx.time,
               static_cast<long long>(steps));
  time_ = 0.0;
  step_ = 0;
  particle_updates_ = 0;
  dt_prev_ = 0.0;
  compute_forces(0.0);
}

double Simulation::timestep() const {
  double dt = INFINITY;
  const std::size_t n = p_.size();
  const TimestepCriteria& c = criteria_;
#pragma omp parallel for reduction(min : dt) schedule(static)
  for (std::size_t i = 0; i < n; ++i) dt = std::min(dt, c.particle(p_, i));
  domain_.comm().allreduce_min(&dt, 1);
  return c.capped(dt);
}

double Simulation::heating_rate() const {
  // An exact sum (ExactSum): the same bits for any number of threads and ranks.
  ExactSum h;
  for (std::size_t i = 0; i < p_.size(); ++i) h += p_.mass[i] * p_.dudt[i];
  domain_.comm().allreduce_sum(&h, 1);
  return h.value();
}

void Simulation::step(double dt) {
  // A non-evolving EOS discards the viscous and conductive heating: count it in E_lost
  // (trapezoidal over the step, as the kicks would have applied it to u).
  const bool count_lost = !eos_.evolves_u();
  const double heat0 = count_lost ? heating_rate() : 0.0;
  DensityStats ds;
  try {
    propagator_->step(domain_, dt, ds);
  } catch (const RunFailure& e) {
    throw RunFailure(at_step() + e.what());
  }
  record_density_stats(ds, domain_.global_count());
  if (count_lost) e_lost_ += 0.5 * dt * (heat0 + heating_rate());
  time_ += dt;
  dt_prev_ = dt;
  dt_shortest_ = dt;
  ++step_;
  particle_updates_ += static_cast<std::int64_t>(domain_.global_count());
}

double Simulation::relative_energy_error(const Energies& e) const {
  // E_tot + E_lost is what the discrete equations conserve (E_lost = 0 for an ideal gas).
  return e_tot0_ != 0 ? (e.tot + e_lost_ - e_tot0_) / std::abs(e_tot0_) : 0.0;
}

Energies Simulation::energies() const {
  Energies e;
  // Exact sums (ExactSum) of each particle's terms: the same bits for any number of threads
  // and ranks (the ranks add their accumulators' integer digits).
  ExactSum s[9];
  for (std::size_t i = 0; i < p_.size(); ++i) {
    const double m = p_.mass[i];
    s[0] += 0.5 * m * norm2(p_.vel[i]);
    s[1] += m * p_.u[i];
    s[2] += 0.5 * m * p_.potential[i];
    const Vec3 mv = m * p_.vel[i], L = m * cross(p_.pos[i], p_.vel[i]);
    s[3] += mv.x, s[4] += mv.y, s[5] += mv.z;
    s[6] += L.x, s[7] += L.y, s[8] += L.z;
  }
  domain_.comm().allreduce_sum(s, 9);
  e.kin = s[0].value();
  e.therm = s[1].value();
  e.pot = s[2].value();
  e.momentum = Vec3(s[3].value(), s[4].value(), s[5].value());
  e.angular_momentum = Vec3(s[6].value(), s[7].value(), s[8].value());
  if (!gravity_) e.pot = 0.0;
  e.tot = e.kin + e.therm + e.pot;
  return e;
}

void Simulation::check_finite() const {
  std::vector<std::size_t> bad, negative_u;
  const bool evolve_u = eos_.evolves_u();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    const bool ok = std::isfinite(norm2(p_.pos[i])) && std::isfinite(norm2(p_.vel[i])) &&
                    std::isfinite(p_.u[i]) && std::isfinite(p_.h[i]) && std::isfinite(norm2(p_.acc[i]));
    if (!ok) bad.push_back(i);
    else if (evolve_u && p_.u[i] < 0) negative_u.push_back(i);
  }
  auto first_ids = [&](const std::vector<std::size_t>& v, std::ostringstream& msg) {
    for (std::size_t k = 0; k < std::min<std::size_t>(v.size(), 5); ++k) msg << " " << p_.id[v[k]];
  };
  std::string mine;  // (MPI: the report of the lowest rank that has one, on every rank)
  if (!bad.empty()) {
    std::ostringstream msg;
    msg << "non-finite values at step " << step_ << ", time " << time_ << " in " << bad.size()
        << " particles; first IDs:";
    first_ids(bad, msg);
    mine = msg.str();
  } else if (!negative_u.empty()) {
    mine = at_step() + negative_u_report(p_, negative_u);
  }
  const std::string msg = domain_.comm().first_message(mine);
  if (!msg.empty()) throw RunFailure(msg);
}

void Simulation::throw_negative_u(const std::vector<std::size_t>& neg) const {
  throw RunFailure(at_step() + negative_u_report(p_, neg));
}

SnapshotMeta Simulation::snapshot_meta() const {
  SnapshotMeta m;
  m.time = time_;
  m.kernel_name = kernel_.name();
  m.kernel_support = kernel_.support();
  m.box = domain_.box();
  m.units = run_units_from_params(params_);
  m.gravity = static_cast<bool>(gravity_);
  m.parameters = params_.resolved();
  return m;
}

void Simulation::write_snapshot_file(const std::string& path) const {
  // Every rank: the MPI build's ranks write the file together (io/file_writers.hpp), each
  // its rows (a distributed domain: the rows of its own particles).
  if (domain_.distributed()) {  // each rank its own rows
    write_snapshot(path, p_, snapshot_meta(),
                   local_file_writers(domain_.comm(), domain_.global_first(), domain_.own(), domain_.global_count()));
    return;
  }
  write_snapshot(path, p_, snapshot_meta(), file_writers(domain_.comm(), p_.size()));
}

void Simulation::write_snapshot_numbered() {
  PhaseTimer t(phase_s_, "io");
  hydro_->release_buffers();
  write_snapshot_file(numbered(out_dir_, "snapshot", snapshot_index_));
  ++snapshot_index_;
}

void Simulation::write_checkpoint() {
  PhaseTimer t(phase_s_, "io");
  hydro_->release_buffers();
  RestartState st;
  st.time = time_;
  st.dt = dt_next_;
  st.step = step_;
  st.run_id = run_id_;
  // Every clock holds the *next* output time, so that a file written at an output time
  // (the checkpoint timer included) continues from it.
  st.clocks = {{"dt_prev", dt_prev_}, {"next_snapshot", next_snapshot_}, {"next_checkpoint", next_checkpoint_},
               {"next_energy", next_energy_}, {"e_tot0", e_tot0_}, {"e_rel_max", e_rel_max_}, {"e_lost", e_lost_}};
  st.counters = {{"snapshot_index", snapshot_index_}, {"checkpoint_index", checkpoint_index_ + 1},
                 {"particle_updates", particle_updates_}};
  // (the run's totals for summary.json: its processes' wall time, the h statistics)
  double wall = wall_before_ + seconds_since(life_start_);
  domain_.comm().allreduce_max(&wall, 1);  // (every rank writes the same attribute of the collective file)
  st.clocks["wall_s"] = wall;
  st.clocks["h_neighbours_sum"] = neighbours_sum_;
  st.counters["runs"] = runs_before_ + 1;
  st.counters["h_iterations"] = h_iterations_;
  st.counters["h_bisections"] = h_bisections_;
  st.counters["h_density_calls"] = density_calls_;
  st.counters["h_density_solved"] = density_solved_;
  if (individual_) {
    // The integer time line and the tree the run has (rebuilt from the stored keys).
    const Octree& tree = domain_.tree();
    st.clocks["block_t0"] = timeline_.t0;
    st.clocks["block_t1"] = timeline_.t1;
    st.counters["block_open"] = timeline_.open ? 1 : 0;
    st.counters["block_ti"] = timeline_.ti;
    st.counters["block_updates_since_build"] = timeline_.active_since_build;
    st.counters["tree_built"] = tree.empty() ? 0 : 1;
    st.clocks["tree_cx"] = tree.root_center().x;
    st.clocks["tree_cy"] = tree.root_center().y;
    st.clocks["tree_cz"] = tree.root_center().z;
    st.clocks["tree_half"] = tree.root_half();
  }
  const std::string path = numbered(out_dir_, "restart", checkpoint_index_);
  if (domain_.distributed()) {  // each rank its own rows
    write_restart(path, p_, snapshot_meta(), st,
                  local_file_writers(domain_.comm(), domain_.global_first(), domain_.own(), domain_.global_count()));
  } else {
    write_restart(path, p_, snapshot_meta(), st, file_writers(domain_.comm(), p_.size()));
  }
  // Keep the newest two restart files of this run.
  on_root(domain_.comm(), [&] {
    if (folder_) folder_->prune_restart_files_below(checkpoint_index_ - 1);
  });
  ++checkpoint_index_;
  last_checkpoint_step_ = step_;
  last_checkpoint_wall_ = Clock::now();
}

const std::vector<std::string>& Simulation::restart_changeable_keys() {
  static const std::vector<std::string> keys = {
      "time.end", "time.max_steps", "output.dir", "output.snapshot_interval", "output.checkpoint_interval",
      "output.energy_interval", "output.progress_interval", "output.overwrite", "output.checkpoint_wall_interval",
      "run.threads", "ic.file"};
  return keys;
}

void Simulation::check_restart_parameters(const std::string& file,
                                          const std::map<std::string, std::string>& was) const {
  const auto& free_keys = restart_changeable_keys();
  std::ostringstream diff;
  int ndiff = 0;
  for (const auto& [key, now] : params_.resolved()) {
    if (std::find(free_keys.begin(), free_keys.end(), key) != free_keys.end()) continue;
    const auto it = was.find(key);
    if (it == was.end()) continue;  // a key newer than the file
    if (it->second == now) continue;
    std::string where = params_.origin(key);
    diff << (ndiff++ ? "; " : "") << key << " = " << now << " (" << where << ") but " << it->second
         << " in the file";
  }
  if (ndiff)
    throw InputError(file + ": the parameters differ from the run's physics: " + diff.str() +
                     "; a restart continues the same run (only time.end, time.max_steps, output.*, run.threads "
                     "and ic.file may change)");
}

void Simulation::restart(const std::string& file) {
  SnapshotMeta meta;
  RestartState st;
  std::size_t total = 0;  // (MPI: each rank reads and keeps its slice of the rows)
  read_restart(file, p_, meta, st, domain_.comm(), /*keep_slices=*/domain_.comm().size() > 1, &total);
  domain_.adopt_slice(total);
  const std::map<std::string, std::string> was(meta.parameters.begin(), meta.parameters.end());
  check_restart_parameters(file, was);
  domain_.set_box(meta.box);
  if (gravity_ && domain_.box().periodic)
    params_.fail("gravity.enabled", "self-gravity with periodic boundaries is not supported yet");
  time_ = st.time;
  dt_next_ = st.dt;
  step_ = st.step;
  run_id_ = st.run_id;
  restart_file_ = file;
  auto clock = [&](const char* k) {
    auto it = st.clocks.find(k);
    if (it == st.clocks.end()) throw InputError(file + ": restart file lacks clock '" + std::string(k) + "'");
    return it->second;
  };
  auto counter = [&](const char* k) {
    auto it = st.counters.find(k);
    if (it == st.counters.end()) throw InputError(file + ": restart file lacks counter '" + std::string(k) + "'");
    return it->second;
  };
  dt_prev_ = clock("dt_prev");
  next_snapshot_ = clock("next_snapshot");
  next_checkpoint_ = clock("next_checkpoint");
  next_energy_ = clock("next_energy");
  e_tot0_ = clock("e_tot0");
  e_rel_max_ = st.clocks.count("e_rel_max") ? st.clocks.at("e_rel_max") : 0.0;
  e_lost_ = st.clocks.count("e_lost") ? st.clocks.at("e_lost") : 0.0;
  snapshot_index_ = counter("snapshot_index");
  checkpoint_index_ = counter("checkpoint_index");
  particle_updates_ = counter("particle_updates");
  auto saved = [&](const char* k) { return st.counters.count(k) ? st.counters.at(k) : 0; };  // (older files: 0)
  wall_before_ = st.clocks.count("wall_s") ? st.clocks.at("wall_s") : 0.0;
  neighbours_sum_ = st.clocks.count("h_neighbours_sum") ? st.clocks.at("h_neighbours_sum") : 0.0;
  runs_before_ = saved("runs");
  h_iterations_ = saved("h_iterations");
  h_bisections_ = saved("h_bisections");
  density_calls_ = saved("h_density_calls");
  density_solved_ = saved("h_density_solved");
  check_neighbour_number();

  const double t_scale = std::max(std::abs(t_end_), 1e-300);
  if (individual_) {
    if (!st.counters.count("block_open"))
      throw InputError(file + ": restart file has no block time-step state (written with time.individual_steps = false?)");
    timeline_.open = counter("block_open") != 0;
    timeline_.t0 = clock("block_t0");
    timeline_.t1 = clock("block_t1");
    timeline_.ti = counter("block_ti");
    timeline_.active_since_build = counter("block_updates_since_build");
    const Vec3 root(clock("tree_cx"), clock("tree_cy"), clock("tree_cz"));
    if (counter("tree_built") && domain_.comm().size() > 1) {
      domain_.distribute_from_keys(kernel_.support(), root, clock("tree_half"));
    } else if (counter("tree_built")) {
      domain_.tree().rebuild_from_keys(p_, domain_.box(), kernel_.support(), root, clock("tree_half"));
    }
  }
  domain_.keep_slice();  // (no-op: the file was read in slices, or is distributed already)
  if (!(t_end_ > time_ + kTimeEps * t_scale)) {
    std::ostringstream msg;
    msg << "time.end = " << t_end_ << " is not after the time of the restart file " << file << " (t = "
        << std::setprecision(17) << time_ << "): nothing to run";
    params_.fail("time.end", msg.str());
  }
  // Output clocks: a changed interval or end time takes effect from the restart time;
  // unchanged ones keep the stored clocks (bitwise continuation).
  auto changed = [&](const char* key) {
    const auto it = was.find(key);
    return it == was.end() || it->second != render_value(params_.value(key));
  };
  const bool end_changed = changed("time.end");
  const double snap_dt = params_.get_double("output.snapshot_interval");
  const double ckpt_dt = params_.get_double("output.checkpoint_interval");
  const double energy_dt = params_.get_double("output.energy_interval");
  const double eps = kTimeEps * t_scale;
  if (end_changed || changed("output.snapshot_interval") || !(next_snapshot_ > time_ + eps))
    next_snapshot_ = snap_dt > 0 ? next_multiple(time_, snap_dt, t_end_, 1e-9) : t_end_;
  if (end_changed || changed("output.checkpoint_interval") || !(next_checkpoint_ > time_ + eps))
    next_checkpoint_ = ckpt_dt > 0 ? next_multiple(time_, ckpt_dt, t_end_, 1e-9) : INFINITY;
  if (end_changed || changed("output.energy_interval") || !(next_energy_ > time_ + eps))
    next_energy_ = energy_dt > 0 ? next_multiple(time_, energy_dt, t_end_, 1e-9) : time_;
  if (individual_ && timeline_.open && next_sync_target() < timeline_.t1 - eps) {
    std::ostringstream msg;
    msg << file << " was written between synchronisation points (t = " << std::setprecision(17) << time_
        << "); its particles are synchronised next at t = " << timeline_.t1
        << ": time.end and the output intervals may only change what comes after that";
    params_.fail(params_.origin("time.end") == "--set" ? "time.end" : "output.snapshot_interval", msg.str());
  }
  // Without --set output.dir, continue in the folder that holds the file.
  if (params_.origin("output.dir") != "--set") out_dir_ = folder_of(file);
}

namespace {
constexpr const char* kEnergyHeader =
    "# time step dt E_kin E_therm E_pot E_tot px py pz Lx Ly Lz dE_rel alpha_max E_lost";
}  // namespace

void Simulation::open_energy_file(bool append) {
  on_root(domain_.comm(), [&] {  // rank 0 writes the text files (HDF5 files: every rank together)
    energy_log_.open((fs::path(out_dir_) / "energy.txt").string(), kEnergyHeader, append);
  });
}

void Simulation::write_energy_row() {
  PhaseTimer t(phase_s_, "io");
  const Energies e = energies();
  double alpha_max = 0;
  for (double a : p_.alpha) alpha_max = std::max(alpha_max, a);
  domain_.comm().allreduce_max(&alpha_max, 1);
  const double rel = relative_energy_error(e);
  // Once, where the error first passes kEnergyWarning (a restart that had passed it already
  // does not warn again): the run goes on, but its steps are too long for the problem.
  if (std::abs(rel) > kEnergyWarning && !(e_rel_max_ > kEnergyWarning))
    on_root(domain_.comm(), [&] {
      std::fprintf(stderr,
                   "emden: warning: at t = %.6g the energy error |dE/E| = %.3g exceeds %.3g: the steps are too long "
                   "for this problem (lower time.courant or time.force_factor)\n",
                   time_, std::abs(rel), kEnergyWarning);
    });
  e_rel_max_ = std::max(e_rel_max_, std::abs(rel));
  std::ostringstream out;
  out << std::setprecision(16) << time_ << " " << step_ << " " << std::setprecision(10) << dt_prev_ << " "
      << std::setprecision(16) << e.kin << " " << e.therm << " " << e.pot << " " << e.tot << " "
      << e.momentum.x << " " << e.momentum.y << " " << e.momentum.z << " " << e.angular_momentum.x << " "
      << e.angular_momentum.y << " " << e.angular_momentum.z << " " << std::setprecision(6) << rel << " "
      << alpha_max << " " << std::setprecision(16) << e_lost_;
  on_root(domain_.comm(), [&] { energy_log_.write_line(out.str()); });
}

void Simulation::write_summary() const {
  const Energies e = energies();  // (collective: before rank 0 alone writes)
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  peak_rss_max_ = domain_.comm().max(static_cast<std::int64_t>(ru.ru_maxrss) * 1024);  // (bytes, the largest rank's)
  {  // the resident set now (the run's state, without the start's transients), the largest rank's
    long pages = 0, resident = 0;
    if (FILE* f = std::fopen("/proc/self/statm", "r")) {
      if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
      std::fclose(f);
    }
    rss_end_max_ = domain_.comm().max(static_cast<std::int64_t>(resident) * sysconf(_SC_PAGESIZE));
  }
  // bytes sent by rank 0 (each rank sends about as much), by kind
  const Comm& c = domain_.comm();
  const double sent[5] = {c.sent_bytes(Comm::kHalo), c.sent_bytes(Comm::kTree), c.sent_bytes(Comm::kMigration),
                          c.sent_bytes(Comm::kResults), c.sent_bytes(Comm::kGravity)};
  on_root(domain_.comm(), [&] { write_summary_file(e, sent); });
}

void Simulation::write_summary_file(const Energies& e, const double sent[5]) const {
  const double wall_this = seconds_since(life_start_), wall_steps = seconds_since(wall_start_);
  const fs::path path = fs::path(out_dir_) / "summary.json";
  const fs::path tmp = path.string() + ".tmp";
  // A measured number to 10 significant digits, as this file has always given them (a whole
  // number without ".0"); JSON has no NaN or infinity: such values are written as null.
  auto num = [](double v) -> nlohmann::ordered_json {
    if (!std::isfinite(v)) return nullptr;
    char text[32];
    std::snprintf(text, sizeof text, "%.10g", v);
    const double rounded = std::strtod(text, nullptr);
    if (std::abs(rounded) < 9007199254740992.0 && rounded == std::trunc(rounded))  // (below 2^53: exact)
      return static_cast<std::int64_t>(rounded);
    return rounded;
  };
  // (ordered: the keys in the order below, which readers of the file have seen)
  nlohmann::ordered_json j;
  j["steps"] = step_;
  j["time"] = num(time_);
  j["particles"] = domain_.global_count();
  j["wall_s"] = num(wall_before_ + wall_this);
  j["wall_s_this_run"] = num(wall_this);
  j["runs"] = runs_before_ + 1;
  j["particle_updates"] = particle_updates_;
  j["updates_per_second"] = num(wall_steps > 0 ? (particle_updates_ - updates_at_start_) / wall_steps : 0.0);
  j["threads"] = omp_get_max_threads();
  j["ranks"] = domain_.comm().size();
  j["exchange_bytes_received"] = num(domain_.bytes_received());
  j["file_writers"] = domain_.comm().size();
  j["peak_rss_bytes_per_rank"] = peak_rss_max_;
  j["rss_bytes_at_end_per_rank"] = rss_end_max_;
  j["rebalances"] = domain_.rebalances();
  j["halo_bytes_sent"] = num(sent[0]);
  j["tree_bytes_sent"] = num(sent[1]);
  j["gravity_bytes_sent"] = num(sent[4]);
  j["migration_bytes_sent"] = num(sent[2]);
  j["gathered_bytes_sent"] = num(sent[3]);
  j["h_iterations_per_particle"] =
      num(density_solved_ ? static_cast<double>(h_iterations_) / static_cast<double>(density_solved_) : 0.0);
  j["h_bisections"] = h_bisections_;
  j["mean_neighbours"] = num(density_solved_ ? neighbours_sum_ / static_cast<double>(density_solved_) : 0.0);
  j["individual_steps"] = individual_;
  j["energy_rel_error_final"] = num(relative_energy_error(e));
  j["energy_rel_error_max"] = num(e_rel_max_);
  j["energy_warning"] = e_rel_max_ > kEnergyWarning;
  j["energy_warning_threshold"] = num(kEnergyWarning);
  j["run_id"] = run_id_;
  j["phases"] = nlohmann::ordered_json::object();
  for (const auto& [k, v] : phase_s_) j["phases"][k] = num(v);
  {
    std::ofstream out(tmp);
    out << j.dump(2) << "\n";
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw RunFailure(tmp.string() + ": cannot write");
    }
  }
  fs::rename(tmp, path);
}

std::string Simulation::eta_text() {
  // The rate of simulated time over the last ~20 s of wall time (a collapse slows down
  // by orders of magnitude: the average since the start is no guide), and no ETA at all
  // while the step is still falling fast.
  const double wall = seconds_since(wall_start_);
  rate_samples_.push_back({wall, time_, dt_shortest_});
  while (rate_samples_.size() > 2 && rate_samples_[1][0] < wall - 20.0) rate_samples_.erase(rate_samples_.begin());
  if (rate_samples_.size() > 64) rate_samples_.erase(rate_samples_.begin());
  const auto& a = rate_samples_.front();
  const double dwall = wall - a[0], dsim = time_ - a[1];
  if (rate_samples_.size() < 2 || !(dwall > 0) || !(dsim > 0)) return "ETA unknown";
  if (dt_shortest_ < 0.5 * a[2]) return "ETA unknown (dt falling)";
  char buf[64];
  std::snprintf(buf, sizeof buf, "ETA %.0f s", (t_end_ - time_) * dwall / dsim);
  return buf;
}

void Simulation::progress_line(bool final_line) {
  const double interval = params_.get_double("output.progress_interval");
  if (!final_line && interval > 0 && seconds_since(last_progress_) < interval) return;
  last_progress_ = Clock::now();
  const double wall = seconds_since(wall_start_);
  const double rate = wall > 0 ? (particle_updates_ - updates_at_start_) / wall : 0.0;
  const std::string eta = final_line ? "(done)" : eta_text();
  std::fprintf(stderr, "emden: t = %.6g / %.6g  step %lld  dt %.3e  %.3g updates/s  %s\n", time_, t_end_,
               static_cast<long long>(step_), dt_shortest_, rate, eta.c_str());
}

void Simulation::print_end_summary(double wall_s) const {
  // (wall: this process, set-up and relaxation included, as the phases; the rate: its steps)
  const double rate = wall_s > 0 ? (particle_updates_ - updates_at_start_) / wall_s : 0.0;
  std::fprintf(stderr,
               "emden: finished t = %.6g: %lld steps, wall %.1f s (steps %.1f s), %.3g particle updates/s, max |dE/E| = "
               "%.2e\n",
               time_, static_cast<long long>(step_), seconds_since(life_start_), wall_s, rate, e_rel_max_);
  std::fprintf(stderr,
               "emden: %s holds snapshot_0000..%04lld.hdf5 (with .xmf), energy.txt, summary.json, newest "
               "restart_%04lld.hdf5\n",
               out_dir_.c_str(), static_cast<long long>(std::max<std::int64_t>(0, snapshot_index_ - 1)),
               static_cast<long long>(std::max<std::int64_t>(0, checkpoint_index_ - 1)));
}

namespace {
std::string folder_clash(const std::string& dir, const std::vector<std::string>& files) {
  std::ostringstream msg;
  msg << "folder '" << dir << "' holds another run's files (" << files.size() << ": " << files.front()
      << (files.size() > 1 ? ", ..." : "") << "); choose another output.dir, continue that run with --restart, "
      << "or replace its files with --overwrite (output.overwrite = true)";
  return msg.str();
}
}  // namespace

void Simulation::check_output_folder_is_free() const {
  if (params_.get_bool("output.overwrite")) return;
  std::string msg;
  on_root(domain_.comm(), [&] {
    const std::vector<std::string> files = RunFolder::run_files_in(out_dir_);
    if (!files.empty()) msg = folder_clash(out_dir_, files);
  });
  msg = domain_.comm().first_message(msg);
  if (!msg.empty()) params_.fail("output.dir", msg);
}

void Simulation::prepare_output_folder() {
  // Rank 0 checks, claims and cleans the folder; every rank learns the outcome and the id.
  on_root(domain_.comm(), [&] { prepare_output_folder_root(); });
  domain_.comm().broadcast(run_id_);
  int rewrite = rewrite_restart_row_ ? 1 : 0;
  domain_.comm().broadcast(rewrite);
  rewrite_restart_row_ = rewrite != 0;
}

void Simulation::prepare_output_folder_root() {
  try {
    folder_ = std::make_unique<RunFolder>(out_dir_);
  } catch (const InputError& e) {
    params_.fail("output.dir", e.what());
  }
  const std::vector<std::string> files = folder_->run_files();
  const bool overwrite = params_.get_bool("output.overwrite");
  bool ours = false;
  std::string others;  // (a restart refused: the run the folder's files belong to)
  if (!restart_file_.empty()) {
    // The folder belongs to this run if it last held this run's lock; without a lock that
    // names a run (a copied folder, a deleted lock), if the run ids its restart files and
    // summary.json state are this run's; a restart file without a run id, and a folder whose
    // files state none, belong to the folder the restart file lies in.
    std::error_code ec;
    const bool beside = fs::equivalent(folder_of(restart_file_), out_dir_, ec);
    if (run_id_.empty() || run_id_ == "unknown") {
      ours = beside;
    } else if (!folder_->previous_run_id().empty()) {
      ours = folder_->previous_run_id() == run_id_;
      others = folder_->previous_run_id();
    } else {
      const std::vector<std::string> ids = folder_->run_ids_in_files();
      ours = ids.empty() ? beside : std::all_of(ids.begin(), ids.end(), [&](const std::string& id) { return id == run_id_; });
      for (const std::string& id : ids)
        if (id != run_id_) others = id;
    }
  }
  if (!files.empty() && !ours) {
    if (!overwrite && !restart_file_.empty())
      params_.fail("output.dir", "folder '" + out_dir_ + "' holds the files of another run" +
                                     (others.empty() ? std::string() : " (run " + others + ")") + ", not of run " +
                                     run_id_ + " that " + restart_file_ +
                                     " continues; restart into that run's own folder or choose another output.dir");
    if (!overwrite) params_.fail("output.dir", folder_clash(out_dir_, files));
    folder_->remove_run_files();
  }
  if (run_id_.empty() || run_id_ == "unknown") run_id_ = new_run_id();
  folder_->claim(run_id_);
  if (!restart_file_.empty()) {
    // Re-run from the restart step: later energy rows and later restart files of this run go.
    folder_->remove_restart_files_from(checkpoint_index_);
    rewrite_restart_row_ = EnergyLog::trim_after_step((fs::path(out_dir_) / "energy.txt").string(), step_,
                                                      kEnergyHeader);
  }
}

void Simulation::global_step(double dt_min) {
  const double t_scale = std::max(std::abs(t_end_), 1e-300);
  const double target = next_output_time();
  double dt = dt_next_;
  bool hits_target = false;
  if (time_ + dt >= target - kTimeEps * t_scale) {
    dt = target - time_;
    hits_target = true;
  } else if (time_ + 2 * dt > target) {
    dt = 0.5 * (target - time_);  // avoid a sliver step before the output time
  }
  if (!(dt >= dt_min)) {
    std::ostringstream msg;
    msg << "time step collapse at step " << step_ << ", time " << time_ << ": dt = " << dt << " < time.dt_min = " << dt_min;
    // Name the particles with the smallest Courant steps (over every rank).
    std::vector<std::size_t> idx(p_.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::partial_sort(idx.begin(), idx.begin() + std::min<std::size_t>(5, idx.size()), idx.end(),
                      [&](std::size_t a, std::size_t b) { return p_.h[a] / p_.vsig_max[a] < p_.h[b] / p_.vsig_max[b]; });
    const Comm& comm = domain_.comm();
    std::vector<double> mine(10, std::numeric_limits<double>::infinity()), all(10 * comm.size());
    for (std::size_t k = 0; k < std::min<std::size_t>(5, idx.size()); ++k) {
      mine[2 * k] = p_.h[idx[k]] / p_.vsig_max[idx[k]];
      mine[2 * k + 1] = static_cast<double>(p_.id[idx[k]]);
    }
    comm.allgatherv(mine.data(), std::vector<long long>(comm.size(), 10), all.data());
    std::vector<std::pair<double, double>> worst;
    for (std::size_t k = 0; k + 1 < all.size(); k += 2)
      if (all[k] != std::numeric_limits<double>::infinity()) worst.emplace_back(all[k], all[k + 1]);
    std::stable_sort(worst.begin(), worst.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    msg << "; worst IDs:";
    for (std::size_t k = 0; k < std::min<std::size_t>(5, worst.size()); ++k)
      msg << " " << static_cast<std::uint64_t>(worst[k].second);
    throw RunFailure(msg.str());
  }
  step(dt);
  if (hits_target) time_ = target;  // land exactly on the output time
  check_finite();
  dt_next_ = timestep();
}

int Simulation::run() {
  if (restart_file_.empty()) check_run_outputs();
  prepare_output_folder();
  // From here a signal is honoured at the end of a step with a checkpoint.
  defer_signals();
  wall_start_ = last_progress_ = Clock::now();
  sim_t_start_ = time_;
  updates_at_start_ = particle_updates_;
  const double snap_dt = params_.get_double("output.snapshot_interval");
  const double ckpt_dt = params_.get_double("output.checkpoint_interval");
  const double energy_dt = params_.get_double("output.energy_interval");
  const double dt_min = params_.get_double("time.dt_min");
  const std::int64_t max_steps = params_.get_int("time.max_steps");
  const double ckpt_wall = params_.get_double("output.checkpoint_wall_interval");
  last_checkpoint_wall_ = Clock::now();
  const bool fresh = restart_file_.empty();

  open_energy_file(!fresh);
  if (!fresh && rewrite_restart_row_) write_energy_row();  // (the restart step's row, cut short by a crash)
  if (fresh) {
    write_snapshot_numbered();
    write_energy_row();
    next_energy_ = energy_dt > 0 ? next_multiple(time_, energy_dt, t_end_, 1e-9) : time_;
  }
  const double t_scale = std::max(std::abs(t_end_), 1e-300);
  std::int64_t steps_this_run = 0;
  while (time_ < t_end_ - kTimeEps * t_scale) {
    if (max_steps > 0 && steps_this_run >= max_steps) break;
    // Energy rows, snapshots and restart files need every particle at the same time: with
    // block steps that is each segment's end (the output times) and any step that updated
    // every particle.
    bool synchronised = true;
    if (individual_) {
      if (!timeline_.open) timeline_.begin(time_, next_sync_target());
      synchronised = block_step() == domain_.global_count();
      ++steps_this_run;
      check_finite();
    } else {
      global_step(dt_min);
      ++steps_this_run;
    }

    const bool at_end = time_ >= t_end_ - kTimeEps * t_scale;
    // (a row at time.end too, where output.energy_interval does not divide it)
    if (synchronised && (energy_dt <= 0 || at_end || time_ >= next_energy_ - kTimeEps * t_scale)) {
      write_energy_row();
      if (energy_dt > 0) next_energy_ = next_multiple(time_, energy_dt, t_end_, 1e-9);
    }
    if (synchronised && (time_ >= next_snapshot_ - kTimeEps * t_scale || at_end)) {
      write_snapshot_numbered();
      next_snapshot_ = snap_dt > 0 ? next_multiple(time_, snap_dt, t_end_, 1e-9) : t_end_;
    }
    if (synchronised && std::isfinite(next_checkpoint_) && time_ >= next_checkpoint_ - kTimeEps * t_scale) {
      // Advance the clock first: the file must hold the next checkpoint time, not its own.
      next_checkpoint_ = next_multiple(time_, ckpt_dt, t_end_, 1e-9);
      write_checkpoint();
    }
    // A restart file every output.checkpoint_wall_interval of wall time, at the end of any
    // step (the restart file holds the time line, as a signal's does); a checkpoint changes
    // nothing of the run.  (The ranks' clocks differ: rank 0's decides, for all.)
    if (ckpt_wall > 0 && last_checkpoint_step_ != step_) {
      const std::int64_t due = domain_.comm().root() && seconds_since(last_checkpoint_wall_) >= ckpt_wall ? 1 : 0;
      if (domain_.comm().max(due)) write_checkpoint();
    }
    progress_line(false);
    // (the ranks agree on a signal, so that all stop at the same step)
    if (const int sig = static_cast<int>(domain_.comm().max(pending_signal()))) {
      if (last_checkpoint_step_ != step_) write_checkpoint();
      write_summary();
      on_root(domain_.comm(), [&] { energy_log_.close(); });
      const std::string ck = numbered(out_dir_, "restart", checkpoint_index_ - 1);
      std::fprintf(stderr,
                   "emden: signal %d at step %lld, time %.6g: checkpoint %s written, stopping; continue with: "
                   "emden run --restart %s\n",
                   sig, static_cast<long long>(step_), time_, ck.c_str(), ck.c_str());
      return 128 + sig;
    }
  }
  if (last_checkpoint_step_ != step_) write_checkpoint();
  progress_line(true);
  write_summary();
  on_root(domain_.comm(), [&] { energy_log_.close(); });
  print_end_summary(seconds_since(wall_start_));
  return 0;
}

}  // namespace emden
