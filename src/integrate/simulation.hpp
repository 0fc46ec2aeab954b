// A run: particles, parameters, tree, physics modules and clocks in one object (no global
// state), so the same code can later run one domain per MPI rank.
//
// Time integration is kick-drift-kick leapfrog (e.g. Springel 2005, eq. 21) with a global
// time step from the Courant (signal-velocity) and force criteria, shortened so that every
// requested output time is hit exactly.  Velocity-dependent forces (viscosity,
// conductivity) are evaluated with velocities and energies predicted to the end of the step.
#pragma once

#include <array>
#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "domain/domain.hpp"
#include "gravity/gravity.hpp"
#include "integrate/block_steps.hpp"
#include "integrate/propagator.hpp"
#include "integrate/timestep.hpp"
#include "ics/initial_conditions.hpp"
#include "io/run_folder.hpp"
#include "io/snapshot.hpp"
#include "sph/eos.hpp"
#include "sph/hydro.hpp"
#include "sph/kernel.hpp"
#include "particles/particles.hpp"
#include "util/box.hpp"
#include "util/errors.hpp"
#include "util/params.hpp"
#include "util/phase_timer.hpp"

namespace emden {

struct Energies {
  double kin = 0, therm = 0, pot = 0, tot = 0;
  Vec3 momentum, angular_momentum;
};

class Simulation {
 public:
  explicit Simulation(const Params& params);

  // A fresh run: refuses (InputError) an output folder that holds another run's files unless
  // output.overwrite, before any work (run() checks again when it takes the folder's lock).
  void check_output_folder_is_free() const;
  // Start from initial conditions at their time (computes the forces of t = 0).
  void start(InitialConditions ic);
  // Continue from a restart file written by write_checkpoint(), however it was written
  // (timer, signal, end of run).  Only reads and checks: InputError if the file is
  // corrupt, if the physics parameters differ from the file's (every key except those
  // in restart_changeable_keys()), or if time.end is not after the restart time.  Without
  // `--set output.dir` the run continues in the folder that holds the file.
  void restart(const std::string& file);

  // Runs to time.end writing every output; returns the exit status (0, or 128+N after
  // a signal once a checkpoint is written).  Takes the output folder's lock first and
  // refuses (InputError) a folder holding another run's files unless output.overwrite.
  // Throws RunFailure / InputError.
  int run();

  // |dE/E| above which the run warns once on stderr (and summary.json's energy_warning is
  // true): ten times the validation runs' worst block-step error.
  static constexpr double kEnergyWarning = 1e-2;

  // Keys that may differ between a restart file and the parameters that continue it.
  static const std::vector<std::string>& restart_changeable_keys();

  // One KDK step of size dt (the caller picks dt); exposed for tests.
  void step(double dt);
  // One block step (time.individual_steps) to the next synchronisation point, in the
  // current segment of the integer time line (begun to `segment_end` if none is open);
  // returns the number of particles updated.  run() drives it; exposed for tests.
  std::size_t block_step();
  const BlockTimeline& timeline() const { return timeline_; }
  void begin_segment(double segment_end) { timeline_.begin(time_, segment_end); }
  // Tree, density, switches, gravity and forces at the current positions.  Returns the
  // reordering the tree applied to the particles (empty: none), for arrays held outside p.
  std::vector<std::size_t> compute_forces(double dt_prev);
  // Largest stable step from the current state (Courant, force and energy criteria).
  double timestep() const;

  Energies energies() const;
  // Viscous and conductive heating discarded so far by a non-evolving EOS (0 for an ideal
  // gas): E_tot + energy_lost() is what the discrete equations conserve.
  double energy_lost() const { return e_lost_; }
  Particles& particles() { return p_; }
  const Particles& particles() const { return p_; }
  const Box& box() const { return domain_.box(); }
  const Domain& domain() const { return domain_; }
  double time() const { return time_; }
  std::int64_t steps() const { return step_; }
  const Params& params() const { return params_; }
  const Kernel& kernel() const { return kernel_; }

  // Output helpers (also used by `emden ic`).
  SnapshotMeta snapshot_meta() const;
  void write_snapshot_file(const std::string& path) const;

 private:
  void prepare_output_folder();
  void prepare_output_folder_root();  // rank 0's part
  void check_neighbour_number() const;
  // The initial state (after the first forces) must be one the run can survive: finite
  // particles and energies and code units finite in cgs; else InputError (exit 2) naming
  // the keys the user set, before anything is written.
  void check_initial_state() const;
  // A fresh run's outputs: a first block step above the integer time line's resolution
  // over the first segment, and a bounded number of snapshots, restart files and energy
  // rows; else InputError (exit 2), before anything is written.
  void check_run_outputs() const;
  // The physics keys the user set (file or --set), for messages about the initial state,
  // and the one to name (the alphabetically last of those set with --set, else of those
  // set in the file).
  std::string user_physics_keys(std::string* blame) const;
  // stored: the restart file's parameters, key -> TOML literal.
  void check_restart_parameters(const std::string& file, const std::map<std::string, std::string>& stored) const;
  // (E_tot + E_lost - E_tot(0)) / |E_tot(0)|, the conserved total's relative change.
  double relative_energy_error(const Energies& e) const;
  void write_snapshot_numbered();
  void write_checkpoint();
  void write_energy_row();
  // summary.json: totals over the run and its restarts (wall_s, steps, particle_updates,
  // the h statistics), this process's wall_s_this_run and updates_per_second.
  void write_summary() const;
  void write_summary_file(const Energies& e, const double sent[5]) const;  // rank 0's part
  void progress_line(bool final_line);
  void check_finite() const;
  [[noreturn]] void throw_negative_u(const std::vector<std::size_t>& neg) const;
  std::string at_step() const;  // "at step N, time t: " for failure messages
  void record_density_stats(const DensityStats& ds, std::size_t solved);
  double heating_rate() const;  // sum of m du/dt
  void relax(const Relaxation& rx);
  void open_energy_file(bool append);
  std::string eta_text();
  void print_end_summary(double wall_s) const;
  // Block steps: every particle synchronised at the current time with dt_allowed from the
  // criteria (after the forces of a fresh start or a relaxation).
  void init_block_steps();
  // One global KDK step: dt_next_ shortened to land on the next output time; time step
  // collapse below dt_min is a RunFailure.  Computes dt_next_ for the step after.
  void global_step(double dt_min);
  // The next snapshot, restart file or time.end, whichever comes first.
  double next_output_time() const;
  // Block steps: the next time every particle must be synchronised at (the next output
  // time, or an earlier energy row when output.energy_interval > 0).
  double next_sync_target() const;

  Params params_;
  Kernel kernel_;
  EquationOfState eos_;
  HydroSettings hydro_settings_;
  std::unique_ptr<Hydro> hydro_;
  std::unique_ptr<Gravity> gravity_;
  bool gravity_direct_ = false;
  double gravity_softening_ = 0.0;
  // The particles, their box and the octree; p_ names the domain's particles.
  Domain domain_;
  Particles& p_ = domain_.particles();
  PhaseSeconds phase_s_;
  std::unique_ptr<Propagator> propagator_;
  TimestepCriteria criteria_;
  // block time steps (time.individual_steps)
  bool individual_ = true;
  BlockSettings block_;
  BlockTimeline timeline_;

  // clocks
  double time_ = 0.0, t_end_ = 0.0, dt_prev_ = 0.0, dt_next_ = 0.0;
  std::int64_t step_ = 0;
  double next_snapshot_ = 0.0, next_checkpoint_ = 0.0, next_energy_ = 0.0;
  std::int64_t snapshot_index_ = 0, checkpoint_index_ = 0;
  std::int64_t particle_updates_ = 0;
  double e_tot0_ = 0.0;
  double e_rel_max_ = 0.0;
  double e_lost_ = 0.0;     // heating discarded by a non-evolving EOS (energy.txt E_lost)  // max |E_tot - E_tot(0)| / |E_tot(0)| over the energy rows
  std::string out_dir_;
  std::string run_id_;            // identity of this run (restart files, output folder lock)
  std::string restart_file_;      // the file continued from ("" for a fresh run)
  std::int64_t last_checkpoint_step_ = -1;
  bool rewrite_restart_row_ = false;  // (a restart: energy.txt's row of its step was cut short)
  std::chrono::steady_clock::time_point last_checkpoint_wall_;  // (output.checkpoint_wall_interval)
  mutable std::int64_t peak_rss_max_ = 0;  // summary.json: the largest rank's peak RSS (bytes)
  mutable std::int64_t rss_end_max_ = 0;   // and its resident set at the end
  std::unique_ptr<RunFolder> folder_;  // lock and ownership of out_dir_, held while running
  EnergyLog energy_log_;
  // recent (wall s, simulation time, dt) samples for an honest ETA
  std::vector<std::array<double, 3>> rate_samples_;

  // timing
  std::chrono::steady_clock::time_point wall_start_, last_progress_;
  // This process's start (its wall time includes the set-up and any relaxation), and what
  // the run's earlier processes took (restart files carry it).
  std::chrono::steady_clock::time_point life_start_ = std::chrono::steady_clock::now();
  double wall_before_ = 0.0;
  std::int64_t runs_before_ = 0;
  double sim_t_start_ = 0.0;
  std::int64_t updates_at_start_ = 0;
  // density-solver diagnostics for summary.json
  std::int64_t h_iterations_ = 0, h_bisections_ = 0, density_calls_ = 0, density_solved_ = 0;
  double neighbours_sum_ = 0.0;  // sum over density calls of (mean neighbours x particles solved)
  double dt_shortest_ = 0.0;     // the shortest particle step of the last step (progress, ETA)
};

}  // namespace emden
