#include "parallel/comm.hpp"

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#ifdef EMDEN_MPI
#include <mpi.h>
#endif

namespace emden {

#ifdef EMDEN_MPI

namespace {
void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw std::runtime_error(std::string("MPI error in ") + what);
}
}  // namespace

bool Comm::built_with_mpi() { return true; }

void Comm::init(int* argc, char*** argv) {
  int ready = 0;
  MPI_Initialized(&ready);
  if (!ready) check(MPI_Init(argc, argv), "MPI_Init");
}

void Comm::finalize() {
  int ready = 0, done = 0;
  MPI_Initialized(&ready);
  MPI_Finalized(&done);
  if (ready && !done) MPI_Finalize();
}

void Comm::abort_all(int status) {
  std::fflush(stdout);
  std::fflush(stderr);
  MPI_Abort(MPI_COMM_WORLD, status);
  std::exit(status);
}

Comm Comm::world() {
  Comm c;
  int ready = 0;
  MPI_Initialized(&ready);
  if (!ready) return c;  // unit tests and tools that never call init(): one process
  MPI_Comm_rank(MPI_COMM_WORLD, &c.rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &c.size_);
  return c;
}

void Comm::allgatherv(const double* mine, const std::vector<long long>& counts, double* all) const {
  allgatherv_bytes(mine, counts, sizeof(double), all);
}

void Comm::allgatherv_bytes(const void* mine, const std::vector<long long>& counts, std::size_t elem_bytes,
                            void* all) const {
  if (size_ == 1) {
    if (counts[0] > 0 && all != mine) std::memmove(all, mine, static_cast<std::size_t>(counts[0]) * elem_bytes);
    return;
  }
  std::vector<int> cnt(size_), disp(size_);
  long long off = 0;
  for (int r = 0; r < size_; ++r) {
    if (counts[r] > INT_MAX || off > INT_MAX) throw std::runtime_error("allgatherv: message over 2^31 elements");
    cnt[r] = static_cast<int>(counts[r]);
    disp[r] = static_cast<int>(off);
    off += counts[r];
  }
  bytes_received_ += static_cast<double>(off - counts[rank_]) * static_cast<double>(elem_bytes);
  MPI_Datatype elem;
  check(MPI_Type_contiguous(static_cast<int>(elem_bytes), MPI_BYTE, &elem), "MPI_Type_contiguous");
  check(MPI_Type_commit(&elem), "MPI_Type_commit");
  const int rc = MPI_Allgatherv(mine, cnt[rank_], elem, all, cnt.data(), disp.data(), elem, MPI_COMM_WORLD);
  MPI_Type_free(&elem);
  check(rc, "MPI_Allgatherv");
}

void Comm::allreduce_min(int* data, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  check(MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), MPI_INT, MPI_MIN, MPI_COMM_WORLD), "MPI_Allreduce");
}
void Comm::allreduce_sum(std::int64_t* data, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  check(MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD), "MPI_Allreduce");
}
void Comm::allreduce_max(std::int64_t* data, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  check(MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), MPI_INT64_T, MPI_MAX, MPI_COMM_WORLD), "MPI_Allreduce");
}
void Comm::broadcast(std::string& s, int root) const {
  if (size_ == 1) return;
  long long len = static_cast<long long>(s.size());
  check(MPI_Bcast(&len, 1, MPI_LONG_LONG, root, MPI_COMM_WORLD), "MPI_Bcast");
  s.resize(static_cast<std::size_t>(len));
  if (len > 0) check(MPI_Bcast(&s[0], static_cast<int>(len), MPI_CHAR, root, MPI_COMM_WORLD), "MPI_Bcast");
}
std::string Comm::first_message(const std::string& mine) const {
  if (size_ == 1) return mine;
  int who = mine.empty() ? INT_MAX : rank_;
  check(MPI_Allreduce(MPI_IN_PLACE, &who, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD), "MPI_Allreduce");
  if (who == INT_MAX) return "";
  std::string s = mine;
  broadcast(s, who);
  return s;
}
void Comm::broadcast(int& code) const {
  if (size_ == 1) return;
  check(MPI_Bcast(&code, 1, MPI_INT, 0, MPI_COMM_WORLD), "MPI_Bcast");
}
void Comm::barrier() const {
  if (size_ > 1) MPI_Barrier(MPI_COMM_WORLD);
}

#else  // one process

bool Comm::built_with_mpi() { return false; }
void Comm::init(int*, char***) {}
void Comm::finalize() {}
void Comm::abort_all(int status) { std::exit(status); }
Comm Comm::world() { return Comm(); }
void Comm::allgatherv(const double* mine, const std::vector<long long>& counts, double* all) const {
  allgatherv_bytes(mine, counts, sizeof(double), all);
}
void Comm::allgatherv_bytes(const void* mine, const std::vector<long long>& counts, std::size_t elem_bytes,
                            void* all) const {
  if (counts[0] > 0 && all != mine) std::memmove(all, mine, static_cast<std::size_t>(counts[0]) * elem_bytes);
}
void Comm::allreduce_min(int*, std::size_t) const {}
void Comm::allreduce_sum(std::int64_t*, std::size_t) const {}
void Comm::allreduce_max(std::int64_t*, std::size_t) const {}
void Comm::broadcast(std::string&, int) const {}
std::string Comm::first_message(const std::string& mine) const { return mine; }
void Comm::broadcast(int&) const {}
void Comm::barrier() const {}

#endif

}  // namespace emden
