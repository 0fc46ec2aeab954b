// Reading initial-condition files (ic_reader.hpp).
#include "io/ic_reader.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "io/hdf5_util.hpp"
#include "io/input_file.hpp"
#include "util/params.hpp"

namespace emden {

using namespace io_detail;

namespace {

// Refuse particles of types other than gas, and multi-file snapshots.
void check_only_gas(hid_t file, bool has_header) {
  for (const std::string& name : h5::child_names(file))
    if (name.rfind("PartType", 0) == 0 && name != "PartType0")
      throw h5::Error("contains a group " + name + ": only gas particles (PartType0) are supported");
  if (!has_header) return;
  h5::Id hdr = h5::open_group(file, "Header");
  for (const char* key : {"NumPart_ThisFile", "NumPart_Total", "NumPart_Total_HighWord"}) {
    if (!h5::has_attr(hdr, key)) continue;
    const std::vector<std::int64_t> v = h5::read_attr_i64s(hdr, key);
    for (std::size_t k = 1; k < v.size(); ++k)
      if (v[k] != 0)
        throw h5::Error("Header/" + std::string(key) + "[" + std::to_string(k) + "] = " +
                        std::to_string(v[k]) + ": particles of type " + std::to_string(k) +
                        " are not supported, only gas (type 0)");
  }
  if (h5::has_attr(hdr, "NumFilesPerSnapshot")) {
    const std::vector<std::int64_t> nf = h5::read_attr_i64s(hdr, "NumFilesPerSnapshot");
    if (!nf.empty() && nf[0] > 1)
      throw h5::Error("Header/NumFilesPerSnapshot = " + std::to_string(nf[0]) +
                      ": multi-file snapshots are not supported");
  }
}

// The file's units, if it states them (see ic_reader.hpp).  Returns false for a file without
// units; throws h5::Error for incomplete or non-positive ones.
bool file_units(hid_t file, RunUnits& out, std::string& where) {
  auto from = [&](hid_t g, const std::string& name, const char* L, const char* M, const char* V,
                  const char* T) -> bool {
    const bool hl = h5::has_attr(g, L), hm = h5::has_attr(g, M);
    const bool hv = V && h5::has_attr(g, V), ht = T && h5::has_attr(g, T);
    if (!hl && !hm && !hv && !ht) return false;
    if (!hl || !hm || (!hv && !ht))
      throw h5::Error(name + " states the units only in part: it needs " + L + ", " + M + " and " +
                      (V ? std::string(V) : std::string()) + (V && T ? " or " : "") +
                      (T ? std::string(T) : std::string()));
    out.length_cm = h5::read_attr_double(g, L);
    out.mass_g = h5::read_attr_double(g, M);
    out.time_s = ht ? h5::read_attr_double(g, T) : out.length_cm / h5::read_attr_double(g, V);
    if (!(out.length_cm > 0) || !(out.mass_g > 0) || !(out.time_s > 0) ||
        !std::isfinite(out.length_cm) || !std::isfinite(out.mass_g) || !std::isfinite(out.time_s))
      throw h5::Error(name + " has units that are not positive and finite");
    where = name;
    return true;
  };
  if (h5::is_group(file, "Units")) {
    h5::Id g = h5::open_group(file, "Units");
    if (from(g, "Units", "UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s", "UnitTime_in_s"))
      return true;
    if (from(g, "Units (SWIFT)", "Unit length in cgs (U_L)", "Unit mass in cgs (U_M)", nullptr,
             "Unit time in cgs (U_t)"))
      return true;
  }
  for (const char* grp : {"Header", "Parameters"}) {
    if (!h5::is_group(file, grp)) continue;
    h5::Id g = h5::open_group(file, grp);
    if (from(g, grp, "UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s", nullptr)) return true;
  }
  return false;
}

// Comoving (cosmological) files store a- and h-scaled quantities: refuse them.
void refuse_cosmological(hid_t file) {
  if (h5::is_group(file, "Parameters")) {
    h5::Id g = h5::open_group(file, "Parameters");
    if (h5::has_attr(g, "ComovingIntegrationOn")) {
      const std::vector<std::int64_t> c = h5::read_attr_i64s(g, "ComovingIntegrationOn");
      if (!c.empty() && c[0] != 0)
        throw h5::Error("Parameters/ComovingIntegrationOn = 1: cosmological (comoving) files are not supported");
    }
  }
  if (h5::is_group(file, "Header")) {
    h5::Id g = h5::open_group(file, "Header");
    if (h5::has_attr(g, "Redshift")) {
      const double z = h5::read_attr_double(g, "Redshift");
      if (z > 0)
        throw h5::Error("Header/Redshift = " + std::to_string(z) +
                        ": cosmological (comoving) files are not supported");
    }
  }
}

bool same_unit(double a, double b) { return std::fabs(a - b) <= 1e-12 * std::max(std::fabs(a), std::fabs(b)); }

// One open initial-condition file and this rank's rows of it, for the reading stages below.
struct IcFile {
  h5::Id file, g, hdr;        // the file, PartType0, Header (if has_header)
  bool has_header = false;
  std::size_t n = kAnyN;      // the file's particle count
  Rows rows = kAllRows;       // this rank's rows
  std::size_t first = 0, count = 0;  // its first row and how many
  bool header_attr(const char* name) const { return has_header && h5::has_attr(hdr, name); }
};

// GADGET's Flag_Entropy_ICs = 1: InternalEnergy holds the entropic function A = P / rho^gamma,
// not u.  Refused rather than read as u (A needs the density, known only after the first
// density solve, to become u).
void refuse_entropy(const IcFile& f) {
  if (!f.header_attr("Flag_Entropy_ICs")) return;
  const std::vector<std::int64_t> flag = h5::read_attr_i64s(f.hdr, "Flag_Entropy_ICs");
  if (!flag.empty() && flag[0] != 0)
    throw h5::Error("Header/Flag_Entropy_ICs = " + std::to_string(flag[0]) +
                    ": PartType0/InternalEnergy holds entropy, not u; write u there and set the flag to 0");
}

// The count (from the shape of Coordinates, checked against Header/NumPart_ThisFile with
// its high word), this rank's rows, and their positions.
void read_count_and_positions(IcFile& f, const Comm& comm, Particles& p) {
  {
    h5::Id d(h5::check_id(H5Dopen2(f.g, "Coordinates", H5P_DEFAULT), "cannot open dataset PartType0/Coordinates"));
    const std::vector<hsize_t> dims = h5::dataset_shape(d);
    if (!dims.empty()) f.n = static_cast<std::size_t>(dims[0]);
  }
  f.rows = comm.size() > 1 && f.n != kAnyN ? rank_rows(f.n, comm.rank(), comm.size()) : kAllRows;
  read_vec(f.g, "PartType0", "Coordinates", f.n, p.pos, f.rows);  // (checks the shape)
  if (f.n == 0) throw h5::Error("PartType0 holds no particles");
  f.first = f.rows == kAllRows ? 0 : f.rows.first;
  if (f.header_attr("NumPart_ThisFile")) {
    const std::vector<std::int64_t> np = h5::read_attr_i64s(f.hdr, "NumPart_ThisFile");
    std::int64_t n0 = np.empty() ? 0 : np[0];
    if (f.header_attr("NumPart_Total_HighWord") && f.header_attr("NumPart_Total")) {
      // 32-bit counters: the high word carries the upper bits of the total.
      const std::vector<std::int64_t> hw = h5::read_attr_i64s(f.hdr, "NumPart_Total_HighWord");
      if (!hw.empty() && hw[0] > 0 && n0 < (std::int64_t(1) << 32)) n0 += hw[0] << 32;
    }
    if (n0 != static_cast<std::int64_t>(f.n))
      throw h5::Error("Header/NumPart_ThisFile[0] = " + std::to_string(n0) + " but PartType0/Coordinates has " +
                      std::to_string(f.n) + " rows");
  }
  f.count = p.pos.size();
  p.resize(f.count);
}

// Masses from the dataset or Header/MassTable[0] (GADGET: a nonzero MassTable[0] means the
// masses are not stored).
void read_masses(const IcFile& f, Particles& p) {
  double m0 = 0;
  if (f.header_attr("MassTable")) {
    const std::vector<double> mt = h5::read_attr_doubles(f.hdr, "MassTable");
    if (!mt.empty()) m0 = mt[0];
  }
  if (!h5::has_link(f.g, "Masses")) {
    if (!(m0 > 0)) throw h5::Error("missing dataset PartType0/Masses and Header/MassTable[0] is not positive");
    p.mass.assign(f.count, m0);
    return;
  }
  std::size_t n = f.n;
  read_col(f.g, "PartType0", "Masses", n, H5T_NATIVE_DOUBLE, p.mass, f.rows);
}

// A Masses dataset and a nonzero MassTable[0] that disagree leave the mass ambiguous.
void check_mass_table(const IcFile& f, const Particles& p) {
  if (!h5::has_link(f.g, "Masses") || !f.header_attr("MassTable")) return;
  const std::vector<double> mt = h5::read_attr_doubles(f.hdr, "MassTable");
  const double m0 = mt.empty() ? 0.0 : mt[0];
  if (m0 != 0)
    for (std::size_t i = 0; i < f.count; ++i)
      if (p.mass[i] != m0)
        throw h5::Error("Header/MassTable[0] = " + std::to_string(m0) + " but PartType0/Masses row " +
                        std::to_string(f.first + i) + " = " + std::to_string(p.mass[i]) + ": the mass is ambiguous");
}

// IDs are kept as they are: floating-point IDs (truncated) and negative ones (no unsigned
// value) are refused, never renumbered; a file without IDs numbers its rows 1..N.
void read_ids(const IcFile& f, Particles& p) {
  if (!h5::has_link(f.g, "ParticleIDs")) {
    for (std::size_t i = 0; i < f.count; ++i) p.id[i] = f.first + i + 1;
    return;
  }
  std::size_t n = f.n;
  {
    h5::Id d(h5::check_id(H5Dopen2(f.g, "ParticleIDs", H5P_DEFAULT), "cannot open dataset PartType0/ParticleIDs"));
    h5::Id t(h5::check_id(H5Dget_type(d), "cannot read the type of PartType0/ParticleIDs"));
    if (H5Tget_class(t) != H5T_INTEGER)
      throw h5::Error("PartType0/ParticleIDs is not an integer dataset: IDs must be integers");
    if (H5Tget_sign(t) == H5T_SGN_2) {
      std::vector<std::int64_t> sid;
      read_col(f.g, "PartType0", "ParticleIDs", n, H5T_NATIVE_INT64, sid, f.rows);
      for (std::size_t i = 0; i < sid.size(); ++i)
        if (sid[i] < 0)
          throw h5::Error("PartType0/ParticleIDs row " + std::to_string(f.first + i) + " is negative (" +
                          std::to_string(sid[i]) + "): IDs must be non-negative");
    }
  }
  read_col(f.g, "PartType0", "ParticleIDs", n, H5T_NATIVE_UINT64, p.id, f.rows);
}

// h from SmoothingLength divided by Header/KernelSupportRatio where the file states it
// (else 0: the caller guesses h).
void read_smoothing_lengths(const IcFile& f, Particles& p) {
  p.h.assign(f.count, 0.0);
  if (!h5::has_link(f.g, "SmoothingLength")) return;
  std::vector<double> hsml;
  std::size_t n = f.n;
  read_col(f.g, "PartType0", "SmoothingLength", n, H5T_NATIVE_DOUBLE, hsml, f.rows);
  double support = 0;
  if (f.header_attr("KernelSupportRatio")) support = h5::read_attr_double(f.hdr, "KernelSupportRatio");
  if (support > 0 && std::isfinite(support))
    for (std::size_t i = 0; i < f.count; ++i) p.h[i] = hsml[i] / support;
}

// Datasets of other codes' (and emden's) snapshots that the run recomputes (the registry's
// snapshot fields an IC file does not provide): not kept, but a non-finite value there says
// the file is broken.  The first one, or "".
std::string unread_defect(const IcFile& f) {
  for (const FieldInfo& fi : kFields) {
    if (!fi.has(kSnapshot) || fi.has(kIcRequired | kIcRead)) continue;
    const char* name = fi.dataset;
    if (!h5::has_link(f.g, name)) continue;
    h5::Id d(h5::check_id(H5Dopen2(f.g, name, H5P_DEFAULT), std::string("cannot open dataset PartType0/") + name));
    const std::vector<hsize_t> dims = h5::dataset_shape(d);
    const int cols = dims.size() == 2 ? static_cast<int>(dims[1]) : 1;
    std::vector<double> v;
    std::size_t nn = f.n;
    read_array(f.g, "PartType0", name, nn, cols, H5T_NATIVE_DOUBLE,
               [&](std::size_t m) -> void* { v.assign(m * static_cast<std::size_t>(cols), 0.0); return v.data(); },
               f.rows);
    for (std::size_t k = 0; k < v.size(); ++k)
      if (!std::isfinite(v[k]))
        return std::string("PartType0/") + name + " row " + std::to_string(f.first + k / cols) + " is not finite";
  }
  return "";
}

// Header/Time and the box; emden ic's files for SWIFT (Periodic = 0) are open boundaries
// shifted into [0, BoxSize)^3 by CoordinateShift, taken off again here.
void read_time_and_box(const IcFile& f, InitialConditions& ic) {
  if (!f.has_header) return;
  if (h5::has_attr(f.hdr, "Time")) ic.time = h5::read_attr_double(f.hdr, "Time");
  read_box(f.hdr, ic.box);
  if (h5::has_attr(f.hdr, "Periodic") && h5::read_attr_i64s(f.hdr, "Periodic").at(0) == 0) {
    ic.box = Box{};
    if (h5::has_attr(f.hdr, "CoordinateShift")) {
      const std::vector<double> sh = h5::read_attr_doubles(f.hdr, "CoordinateShift");
      if (sh.size() != 3) throw h5::Error("Header/CoordinateShift must hold 3 values");
      const Vec3 d{sh[0], sh[1], sh[2]};
      for (Vec3& x : ic.particles.pos) x = x - d;
    }
  }
}

// Everything converted from the file's units into the run's, where the file states other
// ones (a note on stderr); cosmological files are refused.
void convert_units(const IcFile& f, const std::string& path, const RunUnits& run_units, const Comm& comm,
                   InitialConditions& ic) {
  refuse_cosmological(f.file);
  RunUnits fu;
  std::string where;
  if (!file_units(f.file, fu, where) ||
      (same_unit(fu.length_cm, run_units.length_cm) && same_unit(fu.mass_g, run_units.mass_g) &&
       same_unit(fu.time_s, run_units.time_s)))
    return;
  const double fl = fu.length_cm / run_units.length_cm;
  const double fm = fu.mass_g / run_units.mass_g;
  const double ft = fu.time_s / run_units.time_s;
  const double fv = fl / ft;
  Particles& p = ic.particles;
  for (Vec3& x : p.pos) x = x * fl;
  for (Vec3& v : p.vel) v = v * fv;
  for (double& m : p.mass) m *= fm;
  for (double& e : p.u) e *= fv * fv;
  for (double& h : p.h) h *= fl;
  ic.time *= ft;
  if (ic.box.periodic) {
    ic.box.lo = ic.box.lo * fl;
    ic.box.hi = ic.box.hi * fl;
  }
  if (comm.root())
    std::fprintf(stderr,
                 "emden: %s: converting from the file's units (%s: length %.6g cm, mass %.6g g, "
                 "time %.6g s) into code units (%.6g cm, %.6g g, %.6g s)\n",
                 path.c_str(), where.c_str(), fu.length_cm, fu.mass_g, fu.time_s, run_units.length_cm,
                 run_units.mass_g, run_units.time_s);
}

// Reads this rank's slice of the file (every particle on one rank); n = the file's count.
InitialConditions read_ic_slice(const std::string& path, const RunUnits* run_units, const Comm& comm,
                                std::size_t& n_file) {
  IcFile f;
  f.file = open_input(path);
  InitialConditions ic;
  Particles& p = ic.particles;
  try {
    f.has_header = h5::is_group(f.file, "Header");
    check_only_gas(f.file, f.has_header);
    if (!h5::is_group(f.file, "PartType0")) throw h5::Error("no PartType0 group (no gas particles)");
    f.g = h5::open_group(f.file, "PartType0");
    if (f.has_header) f.hdr = h5::open_group(f.file, "Header");
    for (const FieldInfo& fi : kFields)
      if (fi.has(kIcRequired) && !h5::has_link(f.g, fi.dataset))
        throw h5::Error(std::string("missing dataset PartType0/") + fi.dataset);
    refuse_entropy(f);
    read_count_and_positions(f, comm, p);
    n_file = f.n;
    std::size_t n = f.n;
    read_vec(f.g, "PartType0", "Velocities", n, p.vel, f.rows);
    read_col(f.g, "PartType0", "InternalEnergy", n, H5T_NATIVE_DOUBLE, p.u, f.rows);
    read_masses(f, p);
    read_ids(f, p);
    read_smoothing_lengths(f, p);
    ic.unread_defect = unread_defect(f);
    check_mass_table(f, p);
    // A snapshot carries the viscosity switch's alpha, so a run continued from one keeps
    // it; other files leave it to viscosity.alpha (make_initial_conditions).
    if (h5::has_link(f.g, "ViscosityAlpha"))
      read_col(f.g, "PartType0", "ViscosityAlpha", n, H5T_NATIVE_DOUBLE, p.alpha, f.rows);
    else
      p.alpha.assign(f.count, 0.0);
    read_time_and_box(f, ic);
    if (run_units) convert_units(f, path, *run_units, comm, ic);
  } catch (const h5::Error& e) {
    input_fail(path, e.what());
  }
  return ic;
}

// The fields a file provides (kIcRequired, kIcRead) gathered; the others sized n.
void gather_ic_slices(Particles& p, std::size_t n, const Comm& comm) {
  p.for_each_field([&](const FieldInfo& f, auto& a) {
    if (f.has(kIcRequired | kIcRead)) gather_slices(a, n, comm);
  });
  p.resize(n);
}

// IC files are read in parallel: each rank its contiguous slice, then every rank gets all
// of them (every rank holds every particle; the domain sorts them by key).  A failure on
// any rank (a read error of one slice) stops every rank with that rank's message.
InitialConditions read_ic_impl(const std::string& path, const RunUnits* run_units, const Comm& comm,
                               bool keep_slices = false) {
  InitialConditions ic;
  std::size_t n = 0;
  read_on_every_rank<InputError>(comm, [&] { ic = read_ic_slice(path, run_units, comm, n); });
  if (comm.size() > 1 && keep_slices) {  // each rank keeps its slice (Domain::adopt_slice)
    ic.total = n;
    ic.first = rank_rows(n, comm.rank(), comm.size()).first;
    ic.particles.resize(ic.particles.pos.size());
  } else if (comm.size() > 1) {
    gather_ic_slices(ic.particles, n, comm);
    ic.unread_defect = comm.first_message(ic.unread_defect);  // (the whole file's, on every rank)
  }
  return ic;
}

}  // namespace

InitialConditions read_initial_conditions(const std::string& path) { return read_ic_impl(path, nullptr, Comm()); }

InitialConditions read_initial_conditions(const std::string& path, const RunUnits& run_units) {
  return read_ic_impl(path, &run_units, Comm());
}

InitialConditions read_initial_conditions(const std::string& path, const RunUnits& run_units, const Comm& comm,
                                          bool keep_slices) {
  return read_ic_impl(path, &run_units, comm, keep_slices);
}

}  // namespace emden
