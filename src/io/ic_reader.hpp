// Initial-condition files: GADGET-style HDF5 (emden's snapshots, GADGET-2/3/4, SWIFT,
// Phantom's HDF5 output) read into particles.  The datasets it requires and reads are the
// registry's fields flagged kIcRequired and kIcRead (particles/particles.hpp).
#pragma once

#include <string>

#include "io/snapshot.hpp"
#include "particles/initial_state.hpp"
#include "parallel/comm.hpp"

namespace emden {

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

}  // namespace emden
