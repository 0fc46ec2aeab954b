// Reading HDF5 input files (input_file.hpp).
#include "io/input_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "util/params.hpp"

namespace emden::io_detail {

void input_fail(const std::string& path, const std::string& why) {
  throw InputError(path + ": " + why);
}

h5::Id open_input(const std::string& path) {
  h5::quiet();
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) input_fail(path, std::string("cannot open: ") + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) input_fail(path, "cannot open: is a directory");
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) input_fail(path, std::string("cannot open: ") + std::strerror(errno));
  ::close(fd);
#if H5_VERSION_GE(1, 12, 0)
  const htri_t is = H5Fis_accessible(path.c_str(), H5P_DEFAULT);
#else
  const htri_t is = H5Fis_hdf5(path.c_str());
#endif
  if (is <= 0) {
    H5Eclear2(H5E_DEFAULT);
    input_fail(path, "not an HDF5 file");
  }
  try {
    return h5::open_file_readonly(path);
  } catch (const h5::Error& e) {
    input_fail(path, e.what());
  }
}

void read_array(hid_t g, const std::string& group, const std::string& name, std::size_t& n, int cols, hid_t mem_type, const std::function<void*(std::size_t)>& resize,
                const Rows& rows) {
  h5::Id d(h5::check_id(H5Dopen2(g, name.c_str(), H5P_DEFAULT),
                        "cannot open dataset " + group + "/" + name));
  if (!h5::dataset_is_numeric(d)) throw h5::Error(group + "/" + name + " is not numeric");
  const std::vector<hsize_t> dims = h5::dataset_shape(d);
  auto shape_str = [&] {
    std::string s = "(";
    for (std::size_t k = 0; k < dims.size(); ++k) s += (k ? ", " : "") + std::to_string(dims[k]);
    return s + (dims.size() == 1 ? ",)" : ")");
  };
  const bool ok = cols == 1 ? dims.size() == 1 : (dims.size() == 2 && dims[1] == static_cast<hsize_t>(cols));
  const std::string want = cols == 1 ? "(N,)" : "(N, 3)";
  if (!ok) throw h5::Error(group + "/" + name + " has shape " + shape_str() + ", expected " + want);
  if (n == kAnyN) n = static_cast<std::size_t>(dims[0]);
  if (dims[0] != n)
    throw h5::Error(group + "/" + name + " has " + std::to_string(dims[0]) + " rows, expected " +
                    std::to_string(n));
  if (rows == kAllRows) {
    void* buf = resize(n);
    if (n > 0) h5::check_err(H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf),
                             "cannot read " + group + "/" + name);
    return;
  }
  void* buf = resize(rows.second - rows.first);
  try {
    h5::read_rows(d, mem_type, rows.first, rows.second, buf);
  } catch (const h5::Error& e) {
    throw h5::Error("cannot read " + group + "/" + name + ": " + e.what());
  }
}

void read_box(hid_t hdr, Box& box) {
  box = Box{};
  if (!h5::has_attr(hdr, "BoxSize")) return;
  const double L = h5::read_attr_double(hdr, "BoxSize");
  if (L == 0) return;  // (open boundaries)
  if (!(L > 0) || !std::isfinite(L))
    throw h5::Error("Header/BoxSize = " + std::to_string(L) +
                    " : a periodic box needs a positive, finite side (0 for open boundaries)");
  box.periodic = true;
  box.lo = {0, 0, 0};
  box.hi = {L, L, L};
  if (h5::has_attr(hdr, "BoxMin") && h5::has_attr(hdr, "BoxMax")) {
    const std::vector<double> lo = h5::read_attr_doubles(hdr, "BoxMin");
    const std::vector<double> hi = h5::read_attr_doubles(hdr, "BoxMax");
    if (lo.size() != 3 || hi.size() != 3) throw h5::Error("Header/BoxMin and BoxMax must hold 3 values each");
    box.lo = {lo[0], lo[1], lo[2]};
    box.hi = {hi[0], hi[1], hi[2]};
    // (BoxSize is the box's side along x, as emden writes it for any box)
    if (!(std::abs((hi[0] - lo[0]) - L) <= 1e-12 * L))
      throw h5::Error("Header/BoxSize = " + std::to_string(L) + " but BoxMax - BoxMin = " +
                      std::to_string(hi[0] - lo[0]) + " along x: the box is ambiguous");
  }
  for (int k = 0; k < 3; ++k)
    if (!(box.hi[k] > box.lo[k]) || !std::isfinite(box.hi[k] - box.lo[k]))
      throw h5::Error("periodic box has an empty or infinite extent in dimension " + std::to_string(k));
}


}  // namespace emden::io_detail
