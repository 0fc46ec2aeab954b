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

void Comm::allreduce_sum(ExactSum* sums, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  const int D = ExactSum::digit_count();
  std::vector<std::int64_t> d(n * D);
  std::vector<double> nf(n), all(n * size_);
  for (std::size_t k = 0; k < n; ++k) {
    sums[k].normalize();
    std::memcpy(d.data() + k * D, sums[k].digits(), D * sizeof(std::int64_t));
    nf[k] = sums[k].nonfinite();
  }
  allreduce_sum(d.data(), d.size());
  allgatherv(nf.data(), std::vector<long long>(size_, static_cast<long long>(n)), all.data());
  for (std::size_t k = 0; k < n; ++k) {
    std::memcpy(sums[k].digits(), d.data() + k * D, D * sizeof(std::int64_t));
    sums[k].normalize();
    double s = 0.0;  // (inf and nan only: in rank order)
    for (int r = 0; r < size_; ++r) s += all[r * n + k];
    sums[k].nonfinite() = s;
  }
}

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
void Comm::allreduce_min(double* data, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  check(MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD), "MPI_Allreduce");
}
void Comm::allreduce_max(double* data, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  check(MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD), "MPI_Allreduce");
}
void Comm::allreduce_min(std::int64_t* data, std::size_t n) const {
  if (size_ == 1 || n == 0) return;
  check(MPI_Allreduce(MPI_IN_PLACE, data, static_cast<int>(n), MPI_INT64_T, MPI_MIN, MPI_COMM_WORLD), "MPI_Allreduce");
}
void Comm::alltoallv_bytes(const std::vector<std::vector<unsigned char>>& send,
                           std::vector<std::vector<unsigned char>>& recv, Traffic kind) const {
  recv.assign(size_, {});
  if (size_ == 1) {
    recv[0] = send[0];
    return;
  }
  std::vector<long long> scount(size_), rcount(size_);
  for (int r = 0; r < size_; ++r) scount[r] = static_cast<long long>(send[r].size());
  check(MPI_Alltoall(scount.data(), 1, MPI_LONG_LONG, rcount.data(), 1, MPI_LONG_LONG, MPI_COMM_WORLD),
        "MPI_Alltoall");
  std::vector<int> sc(size_), sd(size_), rc(size_), rd(size_);
  std::vector<unsigned char> sbuf, rbuf;
  long long so = 0, ro = 0;
  for (int r = 0; r < size_; ++r) {
    if (scount[r] > INT_MAX || rcount[r] > INT_MAX || so > INT_MAX || ro > INT_MAX)
      throw std::runtime_error("alltoallv: message over 2^31 bytes");
    sc[r] = static_cast<int>(scount[r]);
    sd[r] = static_cast<int>(so);
    rc[r] = static_cast<int>(rcount[r]);
    rd[r] = static_cast<int>(ro);
    so += scount[r];
    ro += rcount[r];
  }
  sbuf.resize(static_cast<std::size_t>(so));
  for (int r = 0; r < size_; ++r)
    if (sc[r]) std::memcpy(sbuf.data() + sd[r], send[r].data(), send[r].size());
  rbuf.resize(static_cast<std::size_t>(ro));
  check(MPI_Alltoallv(sbuf.data(), sc.data(), sd.data(), MPI_BYTE, rbuf.data(), rc.data(), rd.data(), MPI_BYTE,
                      MPI_COMM_WORLD),
        "MPI_Alltoallv");
  for (int r = 0; r < size_; ++r) {
    recv[r].assign(rbuf.begin() + rd[r], rbuf.begin() + rd[r] + rc[r]);
    if (r != rank_) sent_[kind] += static_cast<double>(sc[r]);
  }
  bytes_received_ += static_cast<double>(ro - rcount[rank_]);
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
void Comm::send_u64(std::uint64_t v, int dest) const {
  check(MPI_Send(&v, 1, MPI_UINT64_T, dest, 77, MPI_COMM_WORLD), "MPI_Send");
}
std::uint64_t Comm::recv_u64(int src) const {
  std::uint64_t v = 0;
  check(MPI_Recv(&v, 1, MPI_UINT64_T, src, 77, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "MPI_Recv");
  return v;
}
std::uint64_t Comm::broadcast_u64(std::uint64_t v, int root) const {
  if (size_ > 1) check(MPI_Bcast(&v, 1, MPI_UINT64_T, root, MPI_COMM_WORLD), "MPI_Bcast");
  return v;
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
void Comm::allreduce_min(double*, std::size_t) const {}
void Comm::allreduce_max(double*, std::size_t) const {}
void Comm::allreduce_min(std::int64_t*, std::size_t) const {}
void Comm::alltoallv_bytes(const std::vector<std::vector<unsigned char>>& send,
                           std::vector<std::vector<unsigned char>>& recv, Traffic) const {
  recv.assign(1, send[0]);
}
void Comm::allreduce_max(std::int64_t*, std::size_t) const {}
void Comm::broadcast(std::string&, int) const {}
std::string Comm::first_message(const std::string& mine) const { return mine; }
void Comm::broadcast(int&) const {}
void Comm::barrier() const {}
void Comm::send_u64(std::uint64_t, int) const {}
std::uint64_t Comm::recv_u64(int) const { return 0; }
std::uint64_t Comm::broadcast_u64(std::uint64_t v, int) const { return v; }

#endif

}  // namespace emden
