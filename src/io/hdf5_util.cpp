#include "io/hdf5_util.hpp"

#include <algorithm>
#include <utility>

#ifdef EMDEN_MPI
#include <mpi.h>
#ifndef H5_HAVE_PARALLEL
#error "the MPI build needs parallel HDF5 (pkg-config hdf5-openmpi; the Makefile names it)"
#endif
#endif

namespace emden::h5 {

void quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

namespace {

herr_t walk_cb(unsigned /*n*/, const H5E_error2_t* e, void* data) {
  // Walking downward, the last entry visited is the innermost (most specific) one.
  auto* msgs = static_cast<std::vector<std::string>*>(data);
  if (e && e->desc && *e->desc) msgs->emplace_back(e->desc);
  return 0;
}

}  // namespace

std::string take_error_message() {
  std::vector<std::string> msgs;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, walk_cb, &msgs);
  H5Eclear2(H5E_DEFAULT);
  if (msgs.empty()) return "";
  // The innermost message is the most specific; the outermost names the operation.
  std::string s = msgs.back();
  if (msgs.size() > 1 && msgs.front() != s) s = msgs.front() + " (" + s + ")";
  // Error messages are one line: HDF5's low-level write errors embed a ctime() date with
  // its newline and a long dump of the write call; keep the errno text only.
  const std::size_t em = s.find("error message = '");
  if (em != std::string::npos) {
    const std::size_t b = em + 17, e = s.find('\'', b);
    std::size_t cut = std::min({s.find(", "), s.find("time = "), em});
    while (cut > 0 && (s[cut - 1] == ' ' || s[cut - 1] == ':' || s[cut - 1] == '(')) --cut;
    if (e != std::string::npos) s = s.substr(0, cut) + ": " + s.substr(b, e - b);
  }
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  if (std::count(s.begin(), s.end(), '(') > std::count(s.begin(), s.end(), ')')) s += ")";
  return s;
}

void fail(const std::string& what) {
  const std::string m = take_error_message();
  throw Error(m.empty() ? what : what + ": " + m);
}

hid_t check_id(hid_t id, const std::string& what) {
  if (id < 0) fail(what);
  return id;
}

herr_t check_err(herr_t status, const std::string& what) {
  if (status < 0) fail(what);
  return status;
}

namespace {
herr_t close_any(hid_t id) {
  switch (H5Iget_type(id)) {
    case H5I_FILE: return H5Fclose(id);
    case H5I_GROUP: return H5Gclose(id);
    case H5I_DATASET: return H5Dclose(id);
    case H5I_DATASPACE: return H5Sclose(id);
    case H5I_DATATYPE: return H5Tclose(id);
    case H5I_ATTR: return H5Aclose(id);
    case H5I_GENPROP_LST: return H5Pclose(id);
    default: return H5Idec_ref(id) < 0 ? -1 : 0;
  }
}
}  // namespace

void Id::reset() noexcept {
  if (id_ >= 0) {
    close_any(id_);
    H5Eclear2(H5E_DEFAULT);
    id_ = -1;
  }
}

void Id::close(const std::string& what) {
  if (id_ < 0) return;
  const hid_t id = id_;
  id_ = -1;
  check_err(close_any(id), what);
}

// ---------------------------------------------------------------- files and groups

namespace {
// HDF5's exit handler (H5_term_library) closes the files still open.  After a write that
// failed (ENOSPC, EFBIG), HDF5 1.10's sec2 driver leaves a file that can neither be closed
// (the close retries the failed flush) nor forgotten, and the exit handler then crashes in
// H5F__close_cb.  With the handler off, that file is simply left to the process's exit (its
// temporary name is unlinked by the caller).  H5dont_atexit works only before the library
// initialises, i.e. before any other HDF5 call.
bool exit_handler_off() {
  static const bool off = H5dont_atexit() >= 0;
  return off;
}
// Also at load time, so that every program linking this file (the unit tests, the
// benchmarks) has the handler off before its first HDF5 call.
[[maybe_unused]] const bool kExitHandlerOffAtLoad = exit_handler_off();
}  // namespace

void init_library() { (void)exit_handler_off(); }

std::string first_error(const std::string& err, const Writers& w) { return w.comm.first_message(err); }

Id create_file(const std::string& path, const Writers& w) {
  Id fapl(check_id(H5Pcreate(H5P_FILE_ACCESS), "H5Pcreate"));
  check_err(H5Pset_fclose_degree(fapl, H5F_CLOSE_STRONG), "H5Pset_fclose_degree");
  if (w.collective()) {
#ifdef H5_HAVE_PARALLEL
    check_err(H5Pset_fapl_mpio(fapl, MPI_COMM_WORLD, MPI_INFO_NULL), "H5Pset_fapl_mpio");
    // Metadata written by all ranks together at the close, not piecemeal by rank 0.
    check_err(H5Pset_coll_metadata_write(fapl, 1), "H5Pset_coll_metadata_write");
    const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
    const std::string err = first_error(f < 0 ? "cannot create HDF5 file: " + take_error_message() : "", w);
    // (A rank whose H5Fcreate succeeded while another's failed keeps its file open: it
    // cannot be closed alone; the caller stops every rank.)
    if (!err.empty()) throw AgreedError(err);
    return Id(f);
#else
    throw Error("collective HDF5 writes need the MPI build (parallel HDF5)");
#endif
  }
  // Written straight to disk (the default sec2 driver): no copy of the file in memory.
  // That needs HDF5's exit handler off (init_library); a program whose first HDF5 call
  // came before it (from another static initialiser) assembles its files in memory with the core
  // driver instead, whose failed close releases the file cleanly, at the cost of one
  // file's size of memory during the write.
  if (!exit_handler_off())
    check_err(H5Pset_fapl_core(fapl, 16 << 20, /*backing_store=*/1), "H5Pset_fapl_core");
  return Id(check_id(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl),
                     "cannot create HDF5 file"));
}

Id open_file_readonly(const std::string& path) {
  Id fapl(check_id(H5Pcreate(H5P_FILE_ACCESS), "H5Pcreate"));
  check_err(H5Pset_fclose_degree(fapl, H5F_CLOSE_STRONG), "H5Pset_fclose_degree");
  return Id(check_id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl), "cannot open HDF5 file"));
}

Id create_group(hid_t loc, const std::string& name, bool track_order) {
  Id gcpl(check_id(H5Pcreate(H5P_GROUP_CREATE), "H5Pcreate"));
  if (track_order)
    check_err(H5Pset_attr_creation_order(gcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
              "H5Pset_attr_creation_order");
  return Id(check_id(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, gcpl, H5P_DEFAULT),
                     "cannot create group '" + name + "'"));
}

Id open_group(hid_t loc, const std::string& name) {
  return Id(check_id(H5Gopen2(loc, name.c_str(), H5P_DEFAULT), "cannot open group '" + name + "'"));
}

bool has_link(hid_t loc, const std::string& name) {
  const htri_t r = H5Lexists(loc, name.c_str(), H5P_DEFAULT);
  if (r < 0) fail("cannot look up '" + name + "'");
  return r > 0;
}

bool is_group(hid_t loc, const std::string& name) {
  if (!has_link(loc, name)) return false;
  H5O_info_t info;
#if H5_VERSION_GE(1, 12, 0)
  check_err(H5Oget_info_by_name3(loc, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT),
            "cannot inspect '" + name + "'");
#else
  check_err(H5Oget_info_by_name2(loc, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT),
            "cannot inspect '" + name + "'");
#endif
  return info.type == H5O_TYPE_GROUP;
}

bool has_attr(hid_t loc, const std::string& name) {
  const htri_t r = H5Aexists(loc, name.c_str());
  if (r < 0) fail("cannot look up attribute '" + name + "'");
  return r > 0;
}

namespace {
herr_t link_name_cb(hid_t, const char* name, const H5L_info_t*, void* data) {
  static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  return 0;
}
}  // namespace

std::vector<std::string> child_names(hid_t loc) {
  std::vector<std::string> names;
  hsize_t idx = 0;
  check_err(H5Literate(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, link_name_cb, &names),
            "cannot list group members");
  return names;
}

// ---------------------------------------------------------------- attributes

namespace {

void write_attr(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type,
                const void* data, hsize_t n, bool scalar) {
  Id space(check_id(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr),
                    "H5Screate"));
  Id attr(check_id(H5Acreate2(loc, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT),
                   "cannot create attribute '" + name + "'"));
  check_err(H5Awrite(attr, mem_type, data), "cannot write attribute '" + name + "'");
  attr.close("cannot close attribute '" + name + "'");
}

Id open_attr(hid_t loc, const std::string& name) {
  return Id(check_id(H5Aopen(loc, name.c_str(), H5P_DEFAULT),
                     "cannot open attribute '" + name + "'"));
}

hssize_t attr_count(hid_t attr, const std::string& name) {
  Id space(check_id(H5Aget_space(attr), "H5Aget_space"));
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n < 0) fail("cannot size attribute '" + name + "'");
  return n;
}

void require_numeric_attr(hid_t attr, const std::string& name) {
  Id type(check_id(H5Aget_type(attr), "H5Aget_type"));
  const H5T_class_t c = H5Tget_class(type);
  if (c != H5T_INTEGER && c != H5T_FLOAT)
    throw Error("attribute '" + name + "' is not numeric");
}

}  // namespace

void write_attr_double(hid_t loc, const std::string& name, double v) {
  write_attr(loc, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &v, 1, true);
}

void write_attr_doubles(hid_t loc, const std::string& name, const std::vector<double>& v) {
  write_attr(loc, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.data(), v.size(), false);
}

void write_attr_i64(hid_t loc, const std::string& name, std::int64_t v) {
  write_attr(loc, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &v, 1, true);
}

void write_attr_i32(hid_t loc, const std::string& name, std::int32_t v) {
  write_attr(loc, name, H5T_STD_I32LE, H5T_NATIVE_INT32, &v, 1, true);
}

void write_attr_u32s(hid_t loc, const std::string& name, const std::vector<std::uint32_t>& v) {
  write_attr(loc, name, H5T_STD_U32LE, H5T_NATIVE_UINT32, v.data(), v.size(), false);
}

void write_attr_string(hid_t loc, const std::string& name, const std::string& s) {
  // Fixed-length, null-terminated (as GADGET-4 and SWIFT write their strings).
  Id type(check_id(H5Tcopy(H5T_C_S1), "H5Tcopy"));
  check_err(H5Tset_size(type, s.size() + 1), "H5Tset_size");
  check_err(H5Tset_strpad(type, H5T_STR_NULLTERM), "H5Tset_strpad");
  check_err(H5Tset_cset(type, H5T_CSET_UTF8), "H5Tset_cset");
  write_attr(loc, name, type, type, s.c_str(), 1, true);
}

std::vector<double> read_attr_doubles(hid_t loc, const std::string& name) {
  Id attr = open_attr(loc, name);
  require_numeric_attr(attr, name);
  std::vector<double> v(static_cast<std::size_t>(attr_count(attr, name)));
  if (!v.empty())
    check_err(H5Aread(attr, H5T_NATIVE_DOUBLE, v.data()), "cannot read attribute '" + name + "'");
  return v;
}

double read_attr_double(hid_t loc, const std::string& name) {
  const std::vector<double> v = read_attr_doubles(loc, name);
  if (v.empty()) throw Error("attribute '" + name + "' is empty");
  return v[0];
}

std::vector<std::int64_t> read_attr_i64s(hid_t loc, const std::string& name) {
  Id attr = open_attr(loc, name);
  require_numeric_attr(attr, name);
  std::vector<std::int64_t> v(static_cast<std::size_t>(attr_count(attr, name)));
  if (!v.empty())
    check_err(H5Aread(attr, H5T_NATIVE_INT64, v.data()), "cannot read attribute '" + name + "'");
  return v;
}

std::string read_attr_string(hid_t loc, const std::string& name) {
  Id attr = open_attr(loc, name);
  Id ftype(check_id(H5Aget_type(attr), "H5Aget_type"));
  if (H5Tget_class(ftype) != H5T_STRING) throw Error("attribute '" + name + "' is not a string");
  if (attr_count(attr, name) != 1) throw Error("attribute '" + name + "' is not a single string");
  const htri_t vlen = H5Tis_variable_str(ftype);
  if (vlen < 0) fail("H5Tis_variable_str");
  if (vlen > 0) {
    Id mtype(check_id(H5Tcopy(H5T_C_S1), "H5Tcopy"));
    check_err(H5Tset_size(mtype, H5T_VARIABLE), "H5Tset_size");
    check_err(H5Tset_cset(mtype, H5Tget_cset(ftype)), "H5Tset_cset");
    char* p = nullptr;
    check_err(H5Aread(attr, mtype, &p), "cannot read attribute '" + name + "'");
    std::string s = p ? p : "";
    Id space(check_id(H5Aget_space(attr), "H5Aget_space"));
#if H5_VERSION_GE(1, 12, 0)
    H5Treclaim(mtype, space, H5P_DEFAULT, &p);
#else
    H5Dvlen_reclaim(mtype, space, H5P_DEFAULT, &p);
#endif
    return s;
  }
  const std::size_t n = H5Tget_size(ftype);
  if (n == 0) fail("H5Tget_size");
  std::vector<char> buf(n + 1, '\0');
  check_err(H5Aread(attr, ftype, buf.data()), "cannot read attribute '" + name + "'");
  std::string s(buf.data(), n);
  const std::size_t end = s.find('\0');
  if (end != std::string::npos) s.resize(end);
  // Space-padded Fortran-style strings: drop trailing blanks.
  if (H5Tget_strpad(ftype) == H5T_STR_SPACEPAD) {
    const std::size_t last = s.find_last_not_of(' ');
    s.resize(last == std::string::npos ? 0 : last + 1);
  }
  return s;
}

namespace {
herr_t attr_cb(hid_t loc, const char* name, const H5A_info_t*, void* data) {
  auto* out = static_cast<std::vector<AttrInfo>*>(data);
  const hid_t attr = H5Aopen(loc, name, H5P_DEFAULT);
  if (attr < 0) return -1;
  AttrInfo info{name, AttrKind::Other, 0, 0};
  const hid_t type = H5Aget_type(attr);
  const hid_t space = H5Aget_space(attr);
  herr_t rc = 0;
  if (type < 0 || space < 0) {
    rc = -1;
  } else {
    switch (H5Tget_class(type)) {
      case H5T_INTEGER: info.kind = AttrKind::Integer; break;
      case H5T_FLOAT: info.kind = AttrKind::Float; break;
      case H5T_STRING: info.kind = AttrKind::String; break;
      default: info.kind = AttrKind::Other; break;
    }
    info.size = H5Tget_size(type);
    const hssize_t n = H5Sget_simple_extent_npoints(space);
    info.count = n < 0 ? 0 : static_cast<hsize_t>(n);
    out->push_back(info);
  }
  if (space >= 0) H5Sclose(space);
  if (type >= 0) H5Tclose(type);
  H5Aclose(attr);
  return rc;
}
}  // namespace

std::vector<AttrInfo> list_attrs(hid_t loc) {
  std::vector<AttrInfo> out;
  hsize_t idx = 0;
  if (H5Aiterate2(loc, H5_INDEX_CRT_ORDER, H5_ITER_INC, &idx, attr_cb, &out) < 0) {
    // Creation order not tracked (or an attribute could not be inspected): by name.
    H5Eclear2(H5E_DEFAULT);
    out.clear();
    idx = 0;
    check_err(H5Aiterate2(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, attr_cb, &out),
              "cannot list attributes");
  }
  return out;
}

// ---------------------------------------------------------------- datasets

Id write_dataset(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type,
                 const void* data, const std::vector<hsize_t>& dims) {
  Id space(check_id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                    "cannot create dataspace for '" + name + "'"));
  Id dset(check_id(H5Dcreate2(loc, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT),
                   "cannot create dataset '" + name + "'"));
  hsize_t total = 1;
  for (hsize_t d : dims) total *= d;
  if (total > 0)
    check_err(H5Dwrite(dset, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
              "cannot write dataset '" + name + "'");
  return dset;
}

std::vector<hsize_t> dataset_shape(hid_t dset) {
  Id space(check_id(H5Dget_space(dset), "H5Dget_space"));
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) fail("H5Sget_simple_extent_ndims");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) check_err(H5Sget_simple_extent_dims(space, dims.data(), nullptr), "H5Sget_simple_extent_dims");
  return dims;
}

bool dataset_is_numeric(hid_t dset) {
  Id type(check_id(H5Dget_type(dset), "H5Dget_type"));
  const H5T_class_t c = H5Tget_class(type);
  return c == H5T_INTEGER || c == H5T_FLOAT;
}

void read_dataset(hid_t dset, hid_t mem_type, void* data) {
  check_err(H5Dread(dset, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "cannot read dataset");
}

namespace {
// The file space of dims with rows [begin, begin + count) selected, and the matching
// memory space.
std::pair<Id, Id> row_spaces(const std::vector<hsize_t>& dims, hsize_t begin, hsize_t count, const std::string& name) {
  Id file_space(check_id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                         "cannot create dataspace for '" + name + "'"));
  std::vector<hsize_t> start(dims.size(), 0), cnt(dims);
  start[0] = begin;
  cnt[0] = count;
  if (count > 0)
    check_err(H5Sselect_hyperslab(file_space, H5S_SELECT_SET, start.data(), nullptr, cnt.data(), nullptr),
              "cannot select rows of '" + name + "'");
  else
    check_err(H5Sselect_none(file_space), "H5Sselect_none");
  std::vector<hsize_t> mdims(cnt);
  if (count == 0) mdims[0] = 1;  // a dataspace of size 0 is not allowed: select none of it
  Id mem_space(check_id(H5Screate_simple(static_cast<int>(mdims.size()), mdims.data(), nullptr),
                        "cannot create dataspace for '" + name + "'"));
  if (count == 0) check_err(H5Sselect_none(mem_space), "H5Sselect_none");
  return {std::move(file_space), std::move(mem_space)};
}
}  // namespace

Id write_rows(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type, const void* rows,
              const std::vector<hsize_t>& dims, const Writers& w) {
  if (!w.collective()) return write_dataset(loc, name, file_type, mem_type, rows, dims);
#ifdef H5_HAVE_PARALLEL
  Id space(check_id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                    "cannot create dataspace for '" + name + "'"));
  // Storage allocated at creation (parallel HDF5 requires it for contiguous datasets).
  Id dcpl(check_id(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate"));
  check_err(H5Pset_alloc_time(dcpl, H5D_ALLOC_TIME_EARLY), "H5Pset_alloc_time");
  check_err(H5Pset_fill_time(dcpl, H5D_FILL_TIME_NEVER), "H5Pset_fill_time");
  Id dset(check_id(H5Dcreate2(loc, name.c_str(), file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                   "cannot create dataset '" + name + "'"));
  if (dims[0] > 0) {
    auto [file_space, mem_space] = row_spaces(dims, w.row_begin, w.row_end - w.row_begin, name);
    Id dxpl(check_id(H5Pcreate(H5P_DATASET_XFER), "H5Pcreate"));
    check_err(H5Pset_dxpl_mpio(dxpl, H5FD_MPIO_COLLECTIVE), "H5Pset_dxpl_mpio");
    const herr_t rc = H5Dwrite(dset, mem_type, mem_space, file_space, dxpl, rows);
    const std::string mine = rc < 0 ? "cannot write dataset '" + name + "': " + take_error_message() : "";
    const std::string err = first_error(mine, w);  // the failing rank's reason, on every rank
    if (!err.empty()) throw AgreedError(err);
  }
  return dset;
#else
  (void)loc, (void)name, (void)file_type, (void)mem_type, (void)rows, (void)dims;
  throw Error("collective HDF5 writes need the MPI build (parallel HDF5)");
#endif
}

void read_rows(hid_t dset, hid_t mem_type, std::size_t begin, std::size_t end, void* data) {
  const std::vector<hsize_t> dims = dataset_shape(dset);
  if (end <= begin) return;
  auto [file_space, mem_space] = row_spaces(dims, begin, end - begin, "dataset");
  check_err(H5Dread(dset, mem_type, mem_space, file_space, H5P_DEFAULT, data), "cannot read dataset");
}

}  // namespace emden::h5
