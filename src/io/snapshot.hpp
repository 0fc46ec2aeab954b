// Snapshots, initial-condition files and restart files (HDF5, GADGET-4-like layout).
//
// The layout is fixed by SPEC.md ("Snapshot layout"):
//   /Header      Time, NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord (6 x uint32,
//                gas in slot 0; N = Total + 2^32 HighWord), MassTable (6 x 0.0),
//                NumFilesPerSnapshot = 1, BoxSize, Dimension = 3, Redshift = 0, Omega0 = 0,
//                OmegaLambda = 0, HubbleParam = 1, Flag_DoublePrecision = 1,
//                Kernel (string), KernelSupportRatio (zeta = support radius / h),
//                BoxMin, BoxMax (3 doubles each, periodic boxes only)
//                Flag_Entropy_ICs = 0 (u, not entropy: SWIFT requires the attribute)
//   /Units       UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s, UnitTime_in_s,
//                UnitEnergy_in_cgs, and the same units under SWIFT's names ("Unit length in
//                cgs (U_L)", "... mass ... (U_M)", "... time ... (U_t)", "... current ... (U_I)"
//                = 1, "... temperature ... (U_T)" = 1): SWIFT reads these from any IC file
//                that has a Units group and stops if they are missing.
//   /Parameters  one attribute per resolved parameter, named by its key: float -> double,
//                integer -> int64, bool -> int32 (0/1), string -> string (unquoted);
//                snapshots (not restart files) add GADGET-4's non-cosmological keys, which
//                pynbody reads from a non-empty Parameters group: Omega0 = 0,
//                OmegaLambda = 0, HubbleParam = 1, BoxSize, ComovingIntegrationOn = 0,
//                Time_GYR (Time in Gyr), UnitLength_in_cm, UnitMass_in_g,
//                UnitVelocity_in_cm_per_s (the same values as Header and Units).
//   /Code        Version, GitRevision, Compiler, BuildFlags
//   /PartType0   Coordinates, Velocities, Masses, ParticleIDs (uint64), InternalEnergy,
//                Density, SmoothingLength (= zeta h), Pressure, Acceleration, and with
//                gravity Potential and GravityAcceleration; each with attributes
//                Description, Units and GADGET-4's a_scaling, h_scaling, length_scaling,
//                mass_scaling, velocity_scaling, to_cgs, and the OWLS/GADGET-3 unit
//                attributes that pynbody's GADGET-HDF reader parses: VarDescription (e.g.
//                "U_M U_L^-3 (code units)"), CGSConversionFactor (= to_cgs),
//                aexp-scale-exponent = h-scale-exponent = 0.
// Initial-condition files (SnapshotMeta::initial_conditions, `emden ic`) with open
// boundaries are written for SWIFT, which needs every particle inside [0, BoxSize)^3:
// positions shifted by Header/CoordinateShift into a cube of side BoxSize (particle extent
// plus the largest kernel support on each side), with Header/Periodic = 0 so that emden
// reads the file back as open boundaries at the original positions.
// A run's snapshots named snapshot_NNNN.hdf5 get an XDMF file beside them (io/xdmf.hpp).
// Restart files add /Restart: every field of EMDEN_PARTICLE_FIELDS bit-exact under its C++ name, each
// with a Checksum attribute (FNV-1a 64 of its bytes), and attributes time, dt (double),
// step (int64), run_id (string), every clock (double) and counter (int64), and
// StateChecksum over those; read_restart refuses a file whose checksums do not match.
//
// Every file is written to "<path>.tmp", flushed to disk and renamed over <path>, so a
// crash never leaves a partial file and an existing file is replaced only by a complete one.
// The MPI build's ranks write snapshots and restart files together (parallel HDF5,
// collective MPI-IO transfers of each rank's rows): the same layout and data.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "io/file_writers.hpp"
#include "sph/particles.hpp"
#include "util/box.hpp"

namespace emden {

// cgs values of the code units; velocity unit = length / time.
struct RunUnits {
  double length_cm = 1.0, mass_g = 1.0, time_s = 1.0;
};

struct SnapshotMeta {
  double time = 0;
  std::string kernel_name;     // e.g. "cubic"
  double kernel_support = 2;   // ratio support radius / h (zeta)
  Box box;                     // BoxSize = box.hi.x - box.lo.x if periodic, else 0
  RunUnits units;
  bool gravity = false;        // write Potential and GravityAcceleration
  std::vector<std::pair<std::string, std::string>> parameters;  // key -> TOML literal
  // An initial-condition file for other codes (`emden ic`): open boundaries are written
  // shifted into a box (see above), and no XDMF file is written.
  bool initial_conditions = false;
};

// The run's code units in cgs from units.length_cm, units.mass_g and units.time_s (0: the
// time unit that makes G = 1 for the given length and mass units).
RunUnits run_units_from_params(const Params& params);

// Writes a snapshot (or initial-condition file) atomically.  Throws std::runtime_error
// naming the path on any failure (inconsistent array sizes, HDF5 errors, rename);
// the temporary file is removed and an existing <path> is left untouched.  With
// collective writers (io/file_writers.hpp) every rank calls it with the same particles
// and meta; all return, or all throw the same message.
void write_snapshot(const std::string& path, const Particles& p, const SnapshotMeta& meta,
                    const FileWriters& w = {});

// Reads a GADGET-style HDF5 file (ours or another code's): PartType0 Coordinates (N x 3),
// Velocities (N x 3), InternalEnergy (N), and Masses (N) or Header/MassTable[0];
// ParticleIDs if present (else 1..N); SmoothingLength if present, divided by
// Header/KernelSupportRatio to give h when the file states it (else h = 0: the caller
// guesses); Header/Time (else 0).  Header/BoxSize > 0 means a periodic box [0, BoxSize)^3,
// or [BoxMin, BoxMax) where those attributes are present.  Float32 or integer datasets are
// converted to double.  alpha is left 0 (the caller sets its initial value).
// Throws InputError naming the file and the reason for missing/unreadable/non-HDF5 files,
// particles of types other than 0, missing datasets, wrong shapes, multi-file snapshots
// and files without particles.
// A file with Header/Periodic = 0 is open boundaries (emden ic's files for SWIFT), and
// Header/CoordinateShift, where present, is subtracted from the positions.
// This form reads the values as they are stored (no unit conversion).
InitialConditions read_initial_conditions(const std::string& path);

// The same, converting into the run's code units: the file's units come from its Units
// group (GADGET-4/emden names UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s or
// UnitTime_in_s; or SWIFT's "Unit length in cgs (U_L)", "Unit mass in cgs (U_M)", "Unit
// time in cgs (U_t)"), else from UnitLength_in_cm/UnitMass_in_g/UnitVelocity_in_cm_per_s
// attributes of Header (GADGET-2/3) or Parameters (GADGET-4).  Positions, smoothing
// lengths, box, velocities, masses, u and the time are converted when those units differ
// from run_units (relative difference > 1e-12; a note goes to stderr); a file without
// units is read as code units.  Throws InputError for incomplete or non-positive units
// and for cosmological files (Parameters/ComovingIntegrationOn = 1 or Redshift > 0).
InitialConditions read_initial_conditions(const std::string& path, const RunUnits& run_units);

// The same read in parallel by the ranks of comm: each reads a contiguous slice of the
// rows, then every rank receives every slice (every rank holds every particle), so the
// result is bitwise what one process reads.  A failure on any rank is thrown on all, with
// the message of the lowest failing rank.
InitialConditions read_initial_conditions(const std::string& path, const RunUnits& run_units, const Comm& comm,
                                          bool keep_slices = false);

// Everything besides the particles needed to continue a run bitwise identically.
struct RestartState {
  double time = 0, dt = 0;
  std::int64_t step = 0;
  std::string run_id;                            // identity of the run (output folder ownership)
  std::map<std::string, double> clocks;          // next output times, reference energy, ...
  std::map<std::string, std::int64_t> counters;  // snapshot index, particle updates, ...
};

// Writes a restart file atomically (snapshot layout plus /Restart).  Clock and counter
// names must be distinct, non-empty and not "time", "dt" or "step" (std::runtime_error).
void write_restart(const std::string& path, const Particles& p, const SnapshotMeta& meta,
                   const RestartState& st, const FileWriters& w = {});

// Reads a restart file written by write_restart: every Particles array bit-exact, the
// state, and meta (time, kernel, box, units, gravity, and parameters recovered as TOML
// literals from /Parameters, in the order written).  Throws InputError naming the file.
// The ranks of comm read it in parallel (each a slice of every field, then all of them),
// the same bits on every rank; a failure on any rank is thrown on all.  keep_slices: each
// rank keeps only its slice, rows [N r / K, N (r + 1) / K) (the checksums verified along
// the ranks), and *total receives N.
void read_restart(const std::string& path, Particles& p, SnapshotMeta& meta, RestartState& st,
                  const Comm& comm = Comm(), bool keep_slices = false, std::size_t* total = nullptr);
// Only the run's parameters of a restart file (key -> TOML literal), without its particles
// (`emden run --restart FILE` takes them as its parameters).  Throws InputError naming the file.
std::vector<std::pair<std::string, std::string>> read_restart_parameters(const std::string& path,
                                                                         const Comm& comm = Comm());

}  // namespace emden
