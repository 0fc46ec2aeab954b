// The complete list of run-time parameters, their types, defaults and units.
// Adding a key here makes it readable from TOML, settable with --set, listed by
// `emden --list-params` (the manual's parameter reference, docs/parameters.md) and stored in every snapshot.
#include "util/params.hpp"

namespace emden {

namespace {
using T = ParamType;
const std::vector<std::string> kKernels = {"cubic", "quartic", "quintic",
                                           "wendland_c2", "wendland_c4", "wendland_c6"};
}  // namespace

const std::vector<ParamSpec>& param_schema() {
  static const std::vector<ParamSpec> schema = {
      // ---------------------------------------------------------------- ic
      {"ic.generator", T::String, "\"sod\"", "", "initial conditions: file, sod, sedov, evrard, polytrope, turbulent_cloud, uniform",
       {"file", "sod", "sedov", "evrard", "polytrope", "turbulent_cloud", "uniform"}},
      {"ic.file", T::String, "\"\"", "", "HDF5 (GADGET-style) file read when ic.generator = \"file\""},
      {"ic.particles", T::Int, "0", "-", "target number of gas particles (0: the generator's own resolution key)", {}, 0, 1e12},
      {"ic.seed", T::Int, "42", "-", "random seed of a generator (same seed, same file)", {}, 0, 9.2e18},
      {"ic.lattice", T::String, "\"fcc\"", "", "base particle arrangement: cubic, fcc (close packed) or glass (relaxed)",
       {"cubic", "fcc", "glass"}},
      {"ic.glass_steps", T::Int, "60", "-", "relaxation iterations when ic.lattice = \"glass\"", {}, 1, 1e6},
      {"ic.mass", T::Float, "1.0", "code mass", "total mass of a sphere (evrard, polytrope, turbulent_cloud)", {}, 1e-300, 1e300},
      {"ic.radius", T::Float, "1.0", "code length", "radius of a sphere (evrard, polytrope, turbulent_cloud)", {}, 1e-300, 1e300},
      {"ic.u0", T::Float, "0.05", "code energy/mass", "specific internal energy of the Evrard sphere (in G M / R)", {}, 0, 1e300},
      // Sod shock tube
      {"ic.spacing", T::Float, "0.0078125", "code length", "sod: lattice spacing of the left (dense) state; ignored if ic.particles > 0", {}, 1e-300, 1e300},
      {"ic.cross_section", T::Int, "12", "-", "sod: tube width and depth in left-state spacings", {}, 2, 1e6},
      {"ic.tube_length", T::Float, "2.0", "code length", "sod: periodic tube length along x, centred on the interface at x = 0", {}, 1e-300, 1e300},
      {"ic.rho_left", T::Float, "1.0", "code density", "sod: left density", {}, 1e-300, 1e300},
      {"ic.p_left", T::Float, "1.0", "code pressure", "sod: left pressure", {}, 0, 1e300},
      {"ic.v_left", T::Float, "0.0", "code velocity", "sod: left x-velocity"},
      {"ic.rho_right", T::Float, "0.125", "code density", "sod: right density", {}, 1e-300, 1e300},
      {"ic.p_right", T::Float, "0.1", "code pressure", "sod: right pressure", {}, 0, 1e300},
      {"ic.v_right", T::Float, "0.0", "code velocity", "sod: right x-velocity"},
      // Sedov-Taylor blast
      {"ic.box_size", T::Float, "1.0", "code length", "sedov/uniform: side of the periodic cube [0, L)^3", {}, 1e-300, 1e300},
      {"ic.rho", T::Float, "1.0", "code density", "sedov/uniform: background density", {}, 1e-300, 1e300},
      {"ic.pressure", T::Float, "1e-6", "code pressure", "sedov/uniform: background pressure", {}, 0, 1e300},
      {"ic.blast_energy", T::Float, "1.0", "code energy", "sedov: energy deposited at the centre", {}, 0, 1e300},
      {"ic.blast_neighbours", T::Int, "50", "-", "sedov: particles that share the blast energy (kernel weighted)", {}, 1, 1e9},
      // Polytrope
      {"ic.polytrope_index", T::Float, "1.5", "-", "polytrope: Lane-Emden index n (0 <= n < 5)", {}, 0, 4.999},
      {"ic.energy_factor", T::Float, "1.0", "-", "polytrope: factor applied to u at t = 0 (the collapse file uses 0.2)", {}, 0, 1e300},
      {"ic.omega", T::Float, "0.0", "1/code time", "polytrope: rigid rotation rate about z", {}, -1e300, 1e300},
      {"ic.velocity_scale", T::Float, "0.0", "code velocity", "polytrope: homologous radial velocity v = scale * r/R"},
      {"ic.relax_time", T::Float, "0.0", "code time", "polytrope: damped relaxation run with fixed entropy before t = 0 (0: none)", {}, 0, 1e300},
      {"ic.relax_damping", T::Float, "3.0", "-", "polytrope: velocity damping rate in the relaxation run, per dynamical time sqrt(R^3/GM): v *= exp(-rate dt)", {}, 0, 1e300},
      // Turbulent cloud
      {"ic.turb_slope", T::Float, "4.0", "-", "turbulent_cloud: velocity power spectrum P(k) ~ k^-n", {}, -1e300, 1e300},
      {"ic.turb_mode", T::String, "\"mixed\"", "", "turbulent_cloud: solenoidal, compressive or mixed (natural mixture)",
       {"mixed", "solenoidal", "compressive"}},
      {"ic.turb_grid", T::Int, "64", "-", "turbulent_cloud: FFT grid cells per side", {}, 8, 4096},
      {"ic.virial_ratio", T::Float, "1.0", "-", "turbulent_cloud: E_kin / |E_pot| after scaling the velocities", {}, 0, 1e300},
      {"ic.temperature_cs", T::Float, "0.1", "code velocity", "turbulent_cloud: isothermal sound speed used for u of an ideal gas (other EOSs: eos.cs; a different value here is refused)", {}, 0, 1e300},

      // ---------------------------------------------------------------- time
      {"time.end", T::Float, "0.2", "code time", "end time", {}, 0, 1e300},
      {"time.courant", T::Float, "0.3", "-", "Courant factor C in dt = C h / v_sig (the collapse files params/evrard.toml and polytrope_collapse.toml set 0.6)", {}, 1e-6, 10},
      {"time.force_factor", T::Float, "0.25", "-", "force factor in dt = f sqrt(h / |a|) (the collapse files set 0.06)", {}, 1e-6, 10},
      {"time.energy_factor", T::Float, "0.0", "-", "limit dt = f u / |du/dt| when du/dt < 0 (0: off)", {}, 0, 10},
      {"time.dt_max", T::Float, "0.0", "code time", "largest allowed step (0: no limit)", {}, 0, 1e300},
      {"time.dt_min", T::Float, "1e-12", "code time", "a step below this aborts the run (time step collapse)", {}, 0, 1e300},
      {"time.max_steps", T::Int, "0", "-", "stop after this many steps (0: no limit)", {}, 0, 1e18},
      {"time.individual_steps", T::Bool, "true", "", "hierarchical power-of-two block time steps on an integer time line (each particle its own step); false: one global step for all particles"},
      {"time.limiter_factor", T::Float, "2.0", "-", "block steps: no step longer than this factor times any neighbour's new or current step; neighbours in the middle of longer steps are woken up at once (Saitoh & Makino 2009; Durier & Dalla Vecchia 2012); rounded down to a power of two, 0: off", {}, 0, 1e6},

      // ---------------------------------------------------------------- output
      {"output.dir", T::String, "\"runs/out\"", "", "folder for every file the run writes (created if missing)"},
      {"output.snapshot_interval", T::Float, "0.1", "code time", "simulation time between snapshots (0: first and last only)", {}, 0, 1e300},
      {"output.checkpoint_interval", T::Float, "0.0", "code time", "simulation time between restart files (0: only at the end and on a signal)", {}, 0, 1e300},
      {"output.checkpoint_wall_interval", T::Float, "1800.0", "wall s", "wall-clock seconds between restart files, besides output.checkpoint_interval (0: none by the clock), so that a run killed by a scheduler's time limit loses at most this much", {}, 0, 1e300},
      {"output.energy_interval", T::Float, "0.0", "code time", "simulation time between energy.txt rows (0: every step; with block time steps every synchronisation point of all particles)", {}, 0, 1e300},
      {"output.overwrite", T::Bool, "false", "", "replace the files of another run found in output.dir (otherwise the run refuses the folder); also --overwrite"},
      {"output.progress_interval", T::Float, "2.0", "wall s", "seconds between progress lines on stderr (0: every step)", {}, 0, 1e300},

      // ---------------------------------------------------------------- sph
      {"sph.kernel", T::String, "\"cubic\"", "", "smoothing kernel: cubic (M4), quartic (M5), quintic (M6), wendland_c2, wendland_c4, wendland_c6", kKernels},
      {"sph.hfact", T::Float, "0.0", "-", "h = hfact (m/rho)^(1/3); 0 picks the kernel's default (cubic 1.2, quartic 1.2, quintic 1.0, C2 1.3, C4 1.5, C6 1.6)", {}, 0, 10},
      {"sph.h_tolerance", T::Float, "1e-4", "-", "relative tolerance of the h-rho solve (at most 1e-4)", {}, 1e-15, 1e-4},
      {"sph.h_max_iterations", T::Int, "30", "-", "most h-rho evaluations per particle (Newton-Raphson, bisection once bracketed); a particle not converged by then stops the run (exit 1)", {}, 1, 1000},

      // ---------------------------------------------------------------- viscosity
      {"viscosity.switch", T::String, "\"cullen_dehnen\"", "", "artificial-viscosity switch: none (fixed alpha), morris_monaghan or cullen_dehnen",
       {"none", "morris_monaghan", "cullen_dehnen"}},
      {"viscosity.alpha", T::Float, "1.0", "-", "alpha with switch = none; initial alpha otherwise", {}, 0, 10},
      {"viscosity.alpha_min", T::Float, "0.0", "-", "floor of the time-dependent alpha", {}, 0, 10},
      {"viscosity.alpha_max", T::Float, "1.0", "-", "ceiling of the time-dependent alpha", {}, 0, 10},
      {"viscosity.beta", T::Float, "2.0", "-", "quadratic (beta) term: v_sig = c_i + c_j - beta w_ij", {}, 0, 10},
      {"viscosity.decay", T::Float, "0.1", "-", "decay constant l of the switch: alpha relaxes on tau = h / (l c_s) (Morris & Monaghan 1997; Cullen & Dehnen 2010)", {}, 1e-6, 10},
      {"viscosity.balsara", T::Bool, "false", "", "multiply the viscosity by the Balsara (1995) shear limiter"},

      // ---------------------------------------------------------------- conductivity
      {"conductivity.enabled", T::Bool, "true", "", "artificial thermal conductivity (Price 2008)"},
      {"conductivity.alpha_u", T::Float, "1.0", "-", "conductivity coefficient", {}, 0, 10},
      {"conductivity.signal", T::String, "\"pressure\"", "", "signal speed: pressure (Price 2008, no gravity) or velocity (Wadsley et al. 2008; safe with gravity)",
       {"pressure", "velocity"}},

      // ---------------------------------------------------------------- eos
      {"eos.type", T::String, "\"ideal\"", "", "equation of state: ideal (P = (gamma-1) rho u), isothermal, polytropic (P = K rho^gamma), barotropic",
       {"ideal", "isothermal", "polytropic", "barotropic"}},
      {"eos.gamma", T::Float, "1.4", "-", "adiabatic index", {}, 1.0, 100},
      {"eos.K", T::Float, "1.0", "code units", "polytropic constant in P = K rho^gamma", {}, 0, 1e300},
      {"eos.cs", T::Float, "1.0", "code velocity", "isothermal (and barotropic low-density) sound speed", {}, 0, 1e300},
      {"eos.rho_crit", T::Float, "1e300", "code density", "barotropic: density above which P ~ rho^gamma_hi", {}, 0, 1e300},
      {"eos.gamma_hi", T::Float, "1.4", "-", "barotropic: index above rho_crit", {}, 1.0, 100},

      // ---------------------------------------------------------------- gravity
      {"gravity.enabled", T::Bool, "false", "", "self-gravity on or off"},
      {"gravity.solver", T::String, "\"tree\"", "", "tree (Barnes-Hut, see gravity.multipole_order) or direct (O(N^2) summation, for testing)", {"tree", "direct"}},
      {"gravity.theta", T::Float, "0.5", "-", "tree opening angle of the geometric criterion (the relative criterion's on the first call)", {}, 0, 2},
      {"gravity.criterion", T::String, "\"relative\"", "", "opening criterion: relative (a node is used if G M l^2 / d^4 <= error_tolerance times the previous acceleration, GADGET style; theta on the first call) or geometric (l / d < theta)",
       {"geometric", "relative"}},
      {"gravity.multipole_order", T::Int, "3", "-", "tree nodes act through multipoles up to this order: 2 quadrupole, 3 octupole", {}, 2, 3},
      {"gravity.error_tolerance", T::Float, "0.002", "-", "relative criterion: accepted force error as a fraction of the previous acceleration", {}, 0, 1},
      {"gravity.softening", T::Float, "0.0", "code length", "fixed softening length; 0 means adaptive softening with eps = h", {}, 0, 1e300},
      {"gravity.G", T::Float, "1.0", "code units", "gravitational constant in code units", {}, 0, 1e300},

      // ---------------------------------------------------------------- units
      {"units.length_cm", T::Float, "6.957e10", "cm", "code length in cm (default: solar radius)", {}, 1e-300, 1e300},
      {"units.mass_g", T::Float, "1.98841e33", "g", "code mass in g (default: solar mass)", {}, 1e-300, 1e300},
      {"units.time_s", T::Float, "0.0", "s", "code time in s (0: derived so that G = 1)", {}, 0, 1e300},

      // ---------------------------------------------------------------- run
      {"run.threads", T::Int, "0", "-", "OpenMP threads (0: OMP_NUM_THREADS or all cores)", {}, 0, 4096},
  };
  return schema;
}

const ParamSpec* find_param_spec(const std::string& key) {
  for (const auto& s : param_schema())
    if (s.key == key) return &s;
  return nullptr;
}

}  // namespace emden
