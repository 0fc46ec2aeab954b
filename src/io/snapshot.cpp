// Snapshots (snapshot.hpp).
#include "io/snapshot.hpp"

#include <cmath>
#include <stdexcept>

#include "io/atomic_write.hpp"
#include "io/hdf5_util.hpp"
#include "io/layout.hpp"
#include "io/xdmf.hpp"
#include "util/params.hpp"

namespace emden {

using namespace io_detail;

void write_snapshot(const std::string& path, const Particles& p, const SnapshotMeta& meta, const FileWriters& w) {
  try {
    check_meta(p, meta);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write snapshot: " + e.what());
  }
  SnapshotMeta m = meta;
  m.xdmf = !meta.initial_conditions && is_run_snapshot_name(path);
  write_atomically(path, "snapshot", [&](hid_t f) { write_layout(f, p, m, /*extras=*/true, w); }, w,
                   snapshot_data_bytes(p, m, w));
  if (m.xdmf) {
    std::string err;
    if (w.root()) {
      try {
        write_snapshot_xdmf(path, total_rows(p, w), meta.time, meta.gravity);
        write_xdmf_series(path);
      } catch (const std::exception& e) {
        err = e.what();
      }
    }
    err = h5::first_error(err, w);
    if (!err.empty()) throw std::runtime_error(path + ": cannot write its XDMF file: " + err);
  }
}

RunUnits run_units_from_params(const Params& params) {
  RunUnits u;
  u.length_cm = params.get_double("units.length_cm");
  u.mass_g = params.get_double("units.mass_g");
  u.time_s = params.get_double("units.time_s");
  if (u.time_s == 0.0) {
    // G = 1 in code units:  T = sqrt(L^3 / (G_cgs M))
    const double G_cgs = 6.67430e-8;
    u.time_s = std::sqrt(u.length_cm * u.length_cm * u.length_cm / (G_cgs * u.mass_g));
  }
  return u;
}

}  // namespace emden
