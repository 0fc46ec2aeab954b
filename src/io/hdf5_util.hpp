// Thin RAII layer over the HDF5 C API used by the snapshot and restart code.
//
// Every HDF5 call goes through check_id()/check_err(), which turn a failure into an
// h5::Error carrying the innermost message of HDF5's error stack; HDF5's own printing
// of the stack to stderr is switched off (quiet()).  Internal to src/io (and main, which
// calls init_library() first).
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/file_writers.hpp"

namespace emden::h5 {

// An HDF5 call failed; what() is "<what>: <HDF5's most specific message>".
struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// A failure of a collective call that every rank has agreed on (thrown on every rank alike,
// with the failing rank's reason); the file may be left open on some ranks.
struct AgreedError : Error {
  using Error::Error;
};

// Switches HDF5's exit handler off, so that a file whose write failed (ENOSPC, EFBIG) does
// not crash the process at exit; idempotent.  Effective only before any other HDF5 call:
// it runs at load time and main calls it first.  Had the library started before it,
// create_file falls back to assembling files in memory (the core driver).
void init_library();

// Switch off HDF5's automatic printing of its error stack (idempotent, cheap).
void quiet();

// The innermost description on the current HDF5 error stack ("" if none); clears it.
std::string take_error_message();

[[noreturn]] void fail(const std::string& what);
hid_t check_id(hid_t id, const std::string& what);
herr_t check_err(herr_t status, const std::string& what);

// Owns one HDF5 identifier (file, group, dataset, dataspace, datatype, attribute or
// property list) and closes it with the matching H5?close.
class Id {
 public:
  Id() = default;
  explicit Id(hid_t id) : id_(id) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  Id(Id&& o) noexcept : id_(o.id_) { o.id_ = -1; }
  Id& operator=(Id&& o) noexcept {
    if (this != &o) { reset(); id_ = o.id_; o.id_ = -1; }
    return *this;
  }
  ~Id() { reset(); }

  hid_t get() const { return id_; }
  operator hid_t() const { return id_; }  // NOLINT: pass straight to H5 calls
  bool valid() const { return id_ >= 0; }
  void reset() noexcept;
  // Gives the identifier up unclosed (a collective file whose write failed: see
  // write_atomically in atomic_write.cpp).
  hid_t release() noexcept {
    const hid_t id = id_;
    id_ = -1;
    return id;
  }
  // Close now and report a failure (H5Fclose flushes: its errors matter).
  void close(const std::string& what);

 private:
  hid_t id_ = -1;
};

// ---- who writes a file (io/file_writers.hpp)
// Collective writers: the outcome of every collective data write and of the close is
// agreed among the ranks, so that a failure on one rank (ENOSPC at one MPI-IO aggregator)
// makes all fail together at the same call instead of leaving the others waiting.
using Writers = FileWriters;
// The error of the lowest rank that has one ("" if none has), on every rank; err itself
// for one writer.
std::string first_error(const std::string& err, const Writers& w);

// ---- files and groups
// Truncates; strong close degree.  Collective writers: the MPI-IO driver on MPI_COMM_WORLD.
Id create_file(const std::string& path, const Writers& w = {});
Id open_file_readonly(const std::string& path);
Id create_group(hid_t loc, const std::string& name, bool track_order = false);
Id open_group(hid_t loc, const std::string& name);
bool has_link(hid_t loc, const std::string& name);   // direct child of loc
bool is_group(hid_t loc, const std::string& name);
bool has_attr(hid_t loc, const std::string& name);
std::vector<std::string> child_names(hid_t loc);    // direct children of a group

// ---- attributes (written with little-endian file types)
void write_attr_double(hid_t loc, const std::string& name, double v);
void write_attr_doubles(hid_t loc, const std::string& name, const std::vector<double>& v);
void write_attr_i64(hid_t loc, const std::string& name, std::int64_t v);
void write_attr_i32(hid_t loc, const std::string& name, std::int32_t v);
void write_attr_u32s(hid_t loc, const std::string& name, const std::vector<std::uint32_t>& v);
void write_attr_string(hid_t loc, const std::string& name, const std::string& s);  // fixed-length

// Readers convert from any numeric stored type (HDF5 conversion); arrays of any length.
std::vector<double> read_attr_doubles(hid_t loc, const std::string& name);
double read_attr_double(hid_t loc, const std::string& name);  // first element
std::vector<std::int64_t> read_attr_i64s(hid_t loc, const std::string& name);
std::string read_attr_string(hid_t loc, const std::string& name);  // fixed or variable length

enum class AttrKind { Integer, Float, String, Other };
struct AttrInfo {
  std::string name;
  AttrKind kind;
  std::size_t size;  // bytes of one element in the file type
  hsize_t count;     // number of elements
};
// Attributes of loc, in creation order where tracked, else by name.
std::vector<AttrInfo> list_attrs(hid_t loc);

// ---- datasets
// Creates and writes a contiguous dataset of shape dims; returns it for attributes.
Id write_dataset(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type,
                 const void* data, const std::vector<hsize_t>& dims);
// The same for a per-particle dataset (dims[0] rows): `rows` points at this rank's first
// row, row w.row_begin (row 0 for one writer, which writes all dims[0] rows).
Id write_rows(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type,
              const void* rows, const std::vector<hsize_t>& dims, const Writers& w);
// Reads rows [begin, end) of a dataset of shape (N,) or (N, cols) into data.
void read_rows(hid_t dset, hid_t mem_type, std::size_t begin, std::size_t end, void* data);
// Shape of a dataset (empty for a scalar) and whether its type is an integer or float.
std::vector<hsize_t> dataset_shape(hid_t dset);
bool dataset_is_numeric(hid_t dset);
// Reads the whole dataset, converting to mem_type.
void read_dataset(hid_t dset, hid_t mem_type, void* data);

}  // namespace emden::h5
