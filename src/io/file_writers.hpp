// Who writes a snapshot or restart file: one process, or every rank of an MPI run
// together with parallel HDF5 (MPI-IO, collective transfers).
//
// With collective writers every rank makes the same HDF5 calls with the same metadata
// (groups, attributes, dataset shapes) and writes its own rows [row_begin, row_end) of each
// per-particle dataset; the file holds the same layout and data as one process writes, so every
// reader (and a serial build) reads it unchanged.  Rows are split evenly over the ranks
// (every rank holds every particle: docs/mpi.md).
#pragma once

#include <cstddef>
#include <tuple>
#include <utility>

#include "parallel/comm.hpp"

namespace emden {

struct FileWriters {
  Comm comm;  // the writing ranks (one process by default)
  std::size_t row_begin = 0, row_end = 0;  // this rank's rows (collective writers only)
  // Distributed state (Domain::distributed): the particles given hold only this rank's rows
  // [row_begin, row_end) of `total` (held_from = row_begin); otherwise every row (0, 0).
  std::size_t held_from = 0, total = 0;
  bool collective() const { return comm.size() > 1; }
  bool root() const { return comm.root(); }  // writes the run folder's other files (XDMF), renames
};

// Rank r of K's share of n rows, [n r / K, n (r + 1) / K): contiguous, in rank order, sizes
// differing by at most one (the rows a rank writes, and the slice it reads).
inline std::pair<std::size_t, std::size_t> rank_rows(std::size_t n, int r, int K) {
  const auto k = static_cast<unsigned long long>(K), q = static_cast<unsigned long long>(r);
  return {static_cast<std::size_t>(n * q / k), static_cast<std::size_t>(n * (q + 1) / k)};
}

// All ranks of comm writing the rows each holds: rows [first, first + own) of total.
inline FileWriters local_file_writers(const Comm& comm, std::size_t first, std::size_t own, std::size_t total) {
  FileWriters w;
  w.comm = comm;
  w.row_begin = first;
  w.row_end = first + own;
  w.held_from = first;
  w.total = total;
  return w;
}

// All ranks of comm writing rows of n particles, each its rank_rows.
inline FileWriters file_writers(const Comm& comm, std::size_t n) {
  FileWriters w;
  w.comm = comm;
  std::tie(w.row_begin, w.row_end) = rank_rows(n, comm.rank(), comm.size());
  return w;
}

}  // namespace emden
