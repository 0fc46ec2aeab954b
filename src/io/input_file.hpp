// Reading HDF5 input files (initial conditions and restart files): opening with clear
// errors, datasets of checked shape read whole or as one rank's rows, the periodic box of
// a Header, and the gathering of the ranks' slices.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <hdf5.h>

#include "io/file_writers.hpp"
#include "io/hdf5_util.hpp"
#include "parallel/comm.hpp"
#include "util/box.hpp"
#include "util/vec3.hpp"

namespace emden::io_detail {

// Throws InputError "<path>: <why>".
[[noreturn]] void input_fail(const std::string& path, const std::string& why);

// Opens path read-only; InputError naming it if it is missing, a directory, unreadable or
// not HDF5.
h5::Id open_input(const std::string& path);

constexpr std::size_t kAnyN = static_cast<std::size_t>(-1);

// Rows [first, second) of a dataset (a rank's slice); kAllRows: every row.
using Rows = std::pair<std::size_t, std::size_t>;
inline constexpr Rows kAllRows{0, static_cast<std::size_t>(-1)};

// Reads dataset `name` of group g converted to mem_type into resize(n), requiring shape
// (n,) for cols = 1 or (n, cols) otherwise; n == kAnyN on entry: take n from the dataset.
void read_array(hid_t g, const std::string& group, const std::string& name, std::size_t& n, int cols,
                hid_t mem_type, const std::function<void*(std::size_t)>& resize, const Rows& rows = kAllRows);

inline void read_vec(hid_t g, const std::string& group, const std::string& name, std::size_t& n,
                     std::vector<Vec3>& out, const Rows& rows = kAllRows) {
  read_array(g, group, name, n, 3, H5T_NATIVE_DOUBLE,
             [&](std::size_t m) -> void* { out.assign(m, Vec3{}); return out.data(); }, rows);
}

template <class T>
void read_col(hid_t g, const std::string& group, const std::string& name, std::size_t& n, hid_t mem_type,
              std::vector<T>& out, const Rows& rows = kAllRows) {
  read_array(g, group, name, n, 1, mem_type,
             [&](std::size_t m) -> void* { out.assign(m, T{}); return out.data(); }, rows);
}

// Header/BoxSize (> 0: periodic), BoxMin and BoxMax into box; throws h5::Error for a box
// that is negative, infinite or ambiguous.
void read_box(hid_t hdr, Box& box);

// Rank r's slice [n r / K, n (r + 1) / K) of an array of n: all n of them, in order, on
// every rank, bit for bit.
template <class T>
void gather_slices(std::vector<T>& a, std::size_t n, const Comm& comm) {
  std::vector<long long> counts(static_cast<std::size_t>(comm.size()));
  for (int r = 0; r < comm.size(); ++r) {
    const Rows s = rank_rows(n, r, comm.size());
    counts[static_cast<std::size_t>(r)] = static_cast<long long>(s.second - s.first);
  }
  std::vector<T> all(n);
  // (a copy of comm: its byte counter is the run's step exchanges only, summary.json's
  // exchange_bytes_received)
  const Comm c = comm;
  c.allgatherv_bytes(a.data(), counts, sizeof(T), all.data());
  a.swap(all);
}

// Runs read() on every rank; an E thrown on any rank (a read error of one slice) is thrown
// on every rank, with the lowest failing rank's message, before anything collective
// follows.  One process: read() runs as it is.
template <class E, class F>
void read_on_every_rank(const Comm& comm, F&& read) {
  if (comm.size() == 1) {
    read();
    return;
  }
  std::string err;
  try {
    read();
  } catch (const E& e) {
    err = e.what();
  }
  err = comm.first_message(err);
  if (!err.empty()) throw E(err);
}

}  // namespace emden::io_detail
