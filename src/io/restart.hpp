// Restart files: the snapshot layout (io/layout.hpp) plus /Restart, which holds every
// field of the registry flagged kRestart (particles/particles.hpp) bit-exact under its C++ name,
// each with a Checksum attribute (FNV-1a 64 of its bytes), and attributes time, dt
// (double), step (int64), run_id (string), every clock (double) and counter (int64), and
// StateChecksum over those; read_restart refuses a file whose checksums do not match.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "io/snapshot.hpp"

namespace emden {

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
