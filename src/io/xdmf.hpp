// XDMF descriptions of snapshots, so that ParaView and VisIt open a run directly.
//
// Beside every snapshot_NNNN.hdf5 that a run writes goes snapshot_NNNN.xmf: one XDMF 2
// "Uniform" grid of N points (Polyvertex topology, XYZ geometry from
// PartType0/Coordinates) with every PartType0 dataset as point data (Center="Node"):
// Density, SmoothingLength, InternalEnergy, Velocities (vector), Pressure, Masses,
// Acceleration (vector), ViscosityAlpha, ParticleIDs, and with gravity Potential and
// GravityAcceleration.  The heavy data stay in the HDF5 file, referenced by its file name
// relative to the .xmf ("snapshot_0003.hdf5:/PartType0/Density"), so a run folder can be
// moved or copied as a whole.  snapshots.xmf in the same folder is a temporal collection
// of every snapshot_NNNN.xmf there (rebuilt by scanning the folder after each snapshot).
// Both are written to "<name>.tmp" and renamed.
#pragma once

#include <cstddef>
#include <string>

namespace emden {

// True for ".../snapshot_<digits>.hdf5" (the names a run gives its snapshots).
bool is_run_snapshot_name(const std::string& path);

// The XDMF text for a snapshot file of n particles at this time (hdf5_name: the file name
// written into the DataItems, relative to the .xmf).
std::string snapshot_xdmf_text(const std::string& hdf5_name, std::size_t n, double time, bool gravity);

// Writes <snapshot without .hdf5>.xmf beside hdf5_path.  Throws std::runtime_error.
void write_snapshot_xdmf(const std::string& hdf5_path, std::size_t n, double time, bool gravity);

// Rebuilds <folder of hdf5_path>/snapshots.xmf from the snapshot_NNNN.xmf files there, in
// the order of NNNN.  Throws std::runtime_error.
void write_xdmf_series(const std::string& hdf5_path);

}  // namespace emden
