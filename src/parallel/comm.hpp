// The processes of a run and what they exchange (MPI when built with `make MPI=1`,
// EMDEN_MPI defined; otherwise one process and every call a no-op or a copy).
//
// emden's MPI design (docs/mpi.md): every rank holds every
// particle and builds the same octree from the same keys; the expensive loops (density
// and h, gravity, forces) are divided along the Morton curve into one contiguous piece per
// rank, and after each loop the ranks all-gather what the others computed.  Each
// particle's interaction set and summation order depend only on the tree, never on the
// division, so results are bitwise identical for any number of ranks (and threads).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "util/exact_sum.hpp"

namespace emden {

class Comm {
 public:
  // The world communicator of an initialised MPI (or one process without MPI).
  static Comm world();
  // MPI_Init / MPI_Finalize (no-ops without MPI).  init() before any other call.
  static void init(int* argc, char*** argv);
  static void finalize();
  // Ends every rank at once with `status` (MPI_Abort), for an error that only this rank may
  // have met (the others would wait for it in their next exchange); exit(status) without MPI.
  [[noreturn]] static void abort_all(int status);
  static bool built_with_mpi();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }

  // all[...] = the concatenation over ranks r = 0..size-1 of each rank's `mine`, of which
  // rank r contributes counts[r] doubles (known to every rank).
  void allgatherv(const double* mine, const std::vector<long long>& counts, double* all) const;
  // The same for elements of any type of elem_bytes bytes (counts in elements), moved bit
  // for bit.
  void allgatherv_bytes(const void* mine, const std::vector<long long>& counts, std::size_t elem_bytes,
                        void* all) const;
  void allreduce_min(int* data, std::size_t n) const;
  // Exact reductions of doubles (minima and maxima do not depend on the order).
  void allreduce_min(double* data, std::size_t n) const;
  void allreduce_max(double* data, std::size_t n) const;
  void allreduce_min(std::int64_t* data, std::size_t n) const;
  // Personalised exchange: send[r] goes to rank r; returns what each rank sent here (recv[r]
  // from rank r), bytes moved bit for bit.  Counted in sent_bytes(kind).
  enum Traffic { kHalo = 0, kTree = 1, kMigration = 2, kResults = 3, kGravity = 4, kTrafficKinds = 5 };
  void alltoallv_bytes(const std::vector<std::vector<unsigned char>>& send,
                       std::vector<std::vector<unsigned char>>& recv, Traffic kind) const;
  // Bytes this rank sent since the start, by kind (halos, tree data: keys and leaf boxes,
  // migration, gathered results, gravity: the leaves' moments).
  double sent_bytes(Traffic kind) const { return sent_[kind]; }
  void count_sent(Traffic kind, double bytes) const { sent_[kind] += bytes; }
  void allreduce_sum(std::int64_t* data, std::size_t n) const;
  void allreduce_max(std::int64_t* data, std::size_t n) const;
  // The exact sums of every rank's accumulators (integer sums of their digits), on every rank.
  void allreduce_sum(ExactSum* sums, std::size_t n) const;
  std::int64_t max(std::int64_t v) const {
    allreduce_max(&v, 1);
    return v;
  }
  // Whether `mine` holds on any rank (collective: a decision every rank takes alike).
  bool any(bool mine) const { return max(mine ? 1 : 0) != 0; }
  // Bytes of all-gathered data received by this rank since the start (for the benchmark).
  double bytes_received() const { return bytes_received_; }
  // Rank `root`'s value of `s` (rank 0's of `code`) on every rank.
  void broadcast(std::string& s, int root = 0) const;
  void broadcast(int& code) const;
  void barrier() const;
  // Point to point (a value passed along the ranks: the files' chained checksums).
  void send_u64(std::uint64_t v, int dest) const;
  std::uint64_t recv_u64(int src) const;
  std::uint64_t broadcast_u64(std::uint64_t v, int root) const;
  // The message of the lowest rank whose `mine` is not empty, on every rank ("" if every
  // rank's is): for failures one rank may meet alone, so that all stop together.
  std::string first_message(const std::string& mine) const;

 private:
  int rank_ = 0, size_ = 1;
  mutable double bytes_received_ = 0;
  mutable double sent_[kTrafficKinds] = {0, 0, 0, 0, 0};
};

// Runs `io` on rank 0 only (file writes), then gives every rank its outcome: an exception
// thrown there (RunFailure, InputError, other) is rethrown on every rank with its message,
// so all ranks stop together with the same exit status.
template <class F>
void on_root(const Comm& comm, F&& io);

}  // namespace emden

#include "parallel/comm_inl.hpp"
