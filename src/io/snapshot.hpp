// Snapshots and initial-condition files written by emden (HDF5, GADGET-4-like layout).
//
// The layout is fixed by SPEC.md ("Snapshot layout"):
//   /Header      Time, NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord (6 x uint32,
//                gas in slot 0; N = Total + 2^32 HighWord), MassTable (6 x 0.0),
//                NumFilesPerSnapshot = 1, BoxSize, Dimension = 3, Redshift = 0, Omega0 = 0,
//                OmegaLambda = 0, HubbleParam = 1, Flag_DoublePrecision = 1,
//                Kernel (string), KernelSupportRatio (support radius / h),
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
//                Density, SmoothingLength (= support ratio times h), Pressure, Acceleration, and with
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
// The PartType0 datasets are the registry's fields flagged kSnapshot (particles/particles.hpp),
// with their names, units and descriptions; io/layout.hpp writes them.
// A run's snapshots named snapshot_NNNN.hdf5 get an XDMF file beside them (io/xdmf.hpp),
// and the snapshot an /Xdmf/Connectivity dataset (0..N-1) for its Polyvertex topology.
// Restart files (io/restart.hpp) add /Restart; initial-condition files are read by
// io/ic_reader.hpp.  Every file is written atomically (io/atomic_write.hpp).
// The MPI build's ranks write snapshots and restart files together (parallel HDF5,
// collective MPI-IO transfers of each rank's rows): the same layout and data.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "io/file_writers.hpp"
#include "particles/particles.hpp"
#include "util/box.hpp"
#include "util/params.hpp"

namespace emden {

// cgs values of the code units; velocity unit = length / time.
struct RunUnits {
  double length_cm = 1.0, mass_g = 1.0, time_s = 1.0;
};

struct SnapshotMeta {
  double time = 0;
  std::string kernel_name;     // e.g. "cubic"
  double kernel_support = 2;   // ratio support radius / h
  Box box;                     // BoxSize = box.hi.x - box.lo.x if periodic, else 0
  RunUnits units;
  bool gravity = false;        // write Potential and GravityAcceleration
  std::vector<std::pair<std::string, std::string>> parameters;  // key -> TOML literal
  // An initial-condition file for other codes (`emden ic`): open boundaries are written
  // shifted into a box (see above), and no XDMF file is written.
  bool initial_conditions = false;
  // A run's snapshot with an XDMF file beside it: /Xdmf/Connectivity holds 0..N-1 (uint32,
  // uint64 from 2^32 particles), the Polyvertex topology ParaView's Xdmf3 readers need to
  // make every particle a cell.  Set by write_snapshot.
  bool xdmf = false;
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

}  // namespace emden
