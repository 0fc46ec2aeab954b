// The HDF5 layout that snapshots, initial-condition files and restart files share (SPEC.md,
// "Snapshot layout"): Header, Units, Parameters, Code and the PartType0 datasets, the last
// generated from the particle field registry (particles/particles.hpp).
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include <hdf5.h>

#include "io/hdf5_util.hpp"
#include "io/snapshot.hpp"
#include "particles/particles.hpp"

namespace emden::io_detail {

// The HDF5 file and memory types of a field's element type (Vec3: N x 3 doubles).
template <class T> struct FileType;
template <> struct FileType<double> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
};
template <> struct FileType<Vec3> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
};
template <> struct FileType<std::uint64_t> {
  static hid_t file() { return H5T_STD_U64LE; }
  static hid_t mem() { return H5T_NATIVE_UINT64; }
};
template <> struct FileType<std::int64_t> {
  static hid_t file() { return H5T_STD_I64LE; }
  static hid_t mem() { return H5T_NATIVE_INT64; }
};
template <> struct FileType<int> {
  static hid_t file() { return H5T_STD_I32LE; }
  static hid_t mem() { return H5T_NATIVE_INT; }
};

// Shape of a per-particle dataset of n rows holding elements of type T.
template <class T>
std::vector<hsize_t> field_dims(std::size_t n) {
  return field_components<T>() == 3 ? std::vector<hsize_t>{n, 3} : std::vector<hsize_t>{n};
}

// This writer's rows [first, last) of n (all of them for one writer), and its first row of
// a per-particle array.
inline std::pair<std::size_t, std::size_t> own_rows(std::size_t n, const h5::Writers& w) {
  return w.collective() ? std::make_pair(w.row_begin, w.row_end) : std::make_pair(std::size_t{0}, n);
}
template <class T>
const T* first_row(const std::vector<T>& a, const h5::Writers& w) {
  return a.data() + (own_rows(a.size(), w).first - w.held_from);
}
// The number of rows of the file's per-particle datasets.
inline std::size_t total_rows(const Particles& p, const h5::Writers& w) { return w.total ? w.total : p.size(); }

// Whether a snapshot with this meta holds field f as a PartType0 dataset.
inline bool in_snapshot(const FieldInfo& f, const SnapshotMeta& meta) {
  return f.has(kSnapshot) && (meta.gravity || !f.has(kGravityOnly));
}

// Throws std::runtime_error for particle arrays of unequal length and for meta that no
// reader could use (non-positive support ratio, units or periodic extent).
void check_meta(const Particles& p, const SnapshotMeta& meta);

// Writes Header, Units, Parameters, Code and PartType0 into file.  extras: the keys for
// other readers in Parameters (snapshots and IC files, not restart files).
void write_layout(hid_t file, const Particles& p, const SnapshotMeta& meta, bool extras, const h5::Writers& w);

// Bytes of write_layout's per-particle datasets (for the free-space check).
double snapshot_data_bytes(const Particles& p, const SnapshotMeta& meta, const h5::Writers& w);

}  // namespace emden::io_detail
