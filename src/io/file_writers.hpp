// Who writes a snapshot or restart file: one process, or every rank of an MPI run
// together with parallel HDF5 (MPI-IO, collective transfers).
//
// With collective writers every rank makes the same HDF5 calls with the same metadata
// (groups, attributes, dataset shapes) and writes its own rows [row_begin, row_end) of each
// per-particle dataset; the file holds the same layout and data as one process writes, so every
// reader (and a serial build) reads it unchanged.  Rows are split evenly over the ranks
// (every rank holds every particle: README, "Running on several processes").
#pragma once

#include <cstddef>

#include "parallel/comm.hpp"

namespace emden {

struct FileWriters {
  Comm comm;  // the writing ranks (one process by default)
  std::size_t row_begin = 0, row_end = 0;  // this rank's rows (collective writers only)
  bool collective() const { return comm.size() > 1; }
  bool root() const { return comm.root(); }  // writes the run folder's other files (XDMF), renames
};

// All ranks of comm writing rows of n particles, rank r rows [n r / K, n (r + 1) / K).
inline FileWriters file_writers(const Comm& comm, std::size_t n) {
  FileWriters w;
  w.comm = comm;
  const auto K = static_cast<unsigned long long>(comm.size());
  const auto r = static_cast<unsigned long long>(comm.rank());
  w.row_begin = static_cast<std::size_t>(n * r / K);
  w.row_end = static_cast<std::size_t>(n * (r + 1) / K);
  return w;
}

}  // namespace emden
