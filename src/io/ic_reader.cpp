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

// Reads this rank's slice of the file (every particle on one rank); n = the file's count.
InitialConditions read_ic_slice(const std::string& path, const RunUnits* run_units, const Comm& comm,
                                std::size_t& n_file) {
  h5::Id file = open_input(path);
  InitialConditions ic;
  try {
    const bool has_header = h5::is_group(file, "Header");
    check_only_gas(file, has_header);
    if (!h5::is_group(file, "PartType0")) throw h5::Error("no PartType0 group (no gas particles)");
    h5::Id g = h5::open_group(file, "PartType0");
    h5::Id hdr;
    if (has_header) hdr = h5::open_group(file, "Header");

    for (const FieldInfo& f : kFields)
      if (f.has(kIcRequired) && !h5::has_link(g, f.dataset))
        throw h5::Error(std::string("missing dataset PartType0/") + f.dataset);
    // GADGET's Flag_Entropy_ICs = 1: InternalEnergy holds the entropic function A = P / rho^gamma,
    // not u.  Refused rather than read as u (A needs the density, known only after the first
    // density solve, to become u).
    if (has_header && h5::has_attr(hdr, "Flag_Entropy_ICs")) {
      const std::vector<std::int64_t> f = h5::read_attr_i64s(hdr, "Flag_Entropy_ICs");
      if (!f.empty() && f[0] != 0)
        throw h5::Error("Header/Flag_Entropy_ICs = " + std::to_string(f[0]) +
                        ": PartType0/InternalEnergy holds entropy, not u; write u there and set the flag to 0");
    }

    Particles& p = ic.particles;
    std::size_t n = kAnyN;
    {
      // The count first (from the shape; read_vec checks the shape), then this rank's rows.
      h5::Id d(h5::check_id(H5Dopen2(g, "Coordinates", H5P_DEFAULT), "cannot open dataset PartType0/Coordinates"));
      const std::vector<hsize_t> dims = h5::dataset_shape(d);
      if (!dims.empty()) n = static_cast<std::size_t>(dims[0]);
    }
    const Rows rows = comm.size() > 1 && n != kAnyN ? rank_rows(n, comm.rank(), comm.size()) : kAllRows;
    read_vec(g, "PartType0", "Coordinates", n, p.pos, rows);
    if (n == 0) throw h5::Error("PartType0 holds no particles");
    n_file = n;
    const std::size_t first = rows == kAllRows ? 0 : rows.first;
    if (has_header && h5::has_attr(hdr, "NumPart_ThisFile")) {
      const std::vector<std::int64_t> np = h5::read_attr_i64s(hdr, "NumPart_ThisFile");
      std::int64_t n0 = np.empty() ? 0 : np[0];
      if (h5::has_attr(hdr, "NumPart_Total_HighWord") && h5::has_attr(hdr, "NumPart_Total")) {
        // 32-bit counters: the high word carries the upper bits of the total.
        const std::vector<std::int64_t> hw = h5::read_attr_i64s(hdr, "NumPart_Total_HighWord");
        if (!hw.empty() && hw[0] > 0 && n0 < (std::int64_t(1) << 32)) n0 += hw[0] << 32;
      }
      if (n0 != static_cast<std::int64_t>(n))
        throw h5::Error("Header/NumPart_ThisFile[0] = " + std::to_string(n0) +
                        " but PartType0/Coordinates has " + std::to_string(n) + " rows");
    }
    const std::size_t count = p.pos.size();  // this rank's rows
    p.resize(count);
    read_vec(g, "PartType0", "Velocities", n, p.vel, rows);
    read_col(g, "PartType0", "InternalEnergy", n, H5T_NATIVE_DOUBLE, p.u, rows);
    if (h5::has_link(g, "Masses")) {
      read_col(g, "PartType0", "Masses", n, H5T_NATIVE_DOUBLE, p.mass, rows);
    } else {
      double m0 = 0;
      if (has_header && h5::has_attr(hdr, "MassTable")) {
        const std::vector<double> mt = h5::read_attr_doubles(hdr, "MassTable");
        if (!mt.empty()) m0 = mt[0];
      }
      if (!(m0 > 0)) throw h5::Error("missing dataset PartType0/Masses and Header/MassTable[0] is not positive");
      p.mass.assign(count, m0);
    }
    if (h5::has_link(g, "ParticleIDs")) {
      // IDs are kept as they are: floating-point IDs (truncated) and negative ones (no unsigned
      // value) are refused, never renumbered.
      {
        h5::Id d(h5::check_id(H5Dopen2(g, "ParticleIDs", H5P_DEFAULT), "cannot open dataset PartType0/ParticleIDs"));
        h5::Id t(h5::check_id(H5Dget_type(d), "cannot read the type of PartType0/ParticleIDs"));
        if (H5Tget_class(t) != H5T_INTEGER)
          throw h5::Error("PartType0/ParticleIDs is not an integer dataset: IDs must be integers");
        if (H5Tget_sign(t) == H5T_SGN_2) {
          std::vector<std::int64_t> sid;
          read_col(g, "PartType0", "ParticleIDs", n, H5T_NATIVE_INT64, sid, rows);
          for (std::size_t i = 0; i < sid.size(); ++i)
            if (sid[i] < 0)
              throw h5::Error("PartType0/ParticleIDs row " + std::to_string(first + i) + " is negative (" +
                              std::to_string(sid[i]) + "): IDs must be non-negative");
        }
      }
      read_col(g, "PartType0", "ParticleIDs", n, H5T_NATIVE_UINT64, p.id, rows);
    } else {
      for (std::size_t i = 0; i < count; ++i) p.id[i] = first + i + 1;
    }
    p.h.assign(count, 0.0);
    if (h5::has_link(g, "SmoothingLength")) {
      std::vector<double> hsml;
      read_col(g, "PartType0", "SmoothingLength", n, H5T_NATIVE_DOUBLE, hsml, rows);
      double support = 0;
      if (has_header && h5::has_attr(hdr, "KernelSupportRatio"))
        support = h5::read_attr_double(hdr, "KernelSupportRatio");
      if (support > 0 && std::isfinite(support))
        for (std::size_t i = 0; i < count; ++i) p.h[i] = hsml[i] / support;
    }
    // Datasets of other codes' (and emden's) snapshots that the run recomputes: not kept, but
    // a non-finite value there says the file is broken (InitialConditions::unread_defect).
    for (const FieldInfo& f : kFields) {
      if (!ic.unread_defect.empty()) break;
      if (!f.has(kSnapshot) || f.has(kIcRequired | kIcRead)) continue;
      const char* name = f.dataset;
      if (!h5::has_link(g, name)) continue;
      h5::Id d(h5::check_id(H5Dopen2(g, name, H5P_DEFAULT), std::string("cannot open dataset PartType0/") + name));
      const std::vector<hsize_t> dims = h5::dataset_shape(d);
      const int cols = dims.size() == 2 ? static_cast<int>(dims[1]) : 1;
      std::vector<double> v;
      std::size_t nn = n;
      read_array(g, "PartType0", name, nn, cols, H5T_NATIVE_DOUBLE,
                 [&](std::size_t m) -> void* { v.assign(m * static_cast<std::size_t>(cols), 0.0); return v.data(); },
                 rows);
      for (std::size_t k = 0; k < v.size(); ++k)
        if (!std::isfinite(v[k])) {
          ic.unread_defect = std::string("PartType0/") + name + " row " + std::to_string(first + k / cols) +
                             " is not finite";
          break;
        }
    }
    if (h5::has_link(g, "Masses") && has_header && h5::has_attr(hdr, "MassTable")) {
      // (GADGET: a nonzero MassTable[0] means the masses are not stored; both, disagreeing,
      // leave the mass ambiguous)
      const std::vector<double> mt = h5::read_attr_doubles(hdr, "MassTable");
      const double m0 = mt.empty() ? 0.0 : mt[0];
      if (m0 != 0)
        for (std::size_t i = 0; i < count; ++i)
          if (p.mass[i] != m0)
            throw h5::Error("Header/MassTable[0] = " + std::to_string(m0) + " but PartType0/Masses row " +
                            std::to_string(first + i) + " = " + std::to_string(p.mass[i]) + ": the mass is ambiguous");
    }
    // A snapshot carries the viscosity switch's alpha, so a run continued from one keeps
    // it; other files leave it to viscosity.alpha (make_initial_conditions).
    if (h5::has_link(g, "ViscosityAlpha"))
      read_col(g, "PartType0", "ViscosityAlpha", n, H5T_NATIVE_DOUBLE, p.alpha, rows);
    else
      p.alpha.assign(count, 0.0);
    if (has_header) {
      if (h5::has_attr(hdr, "Time")) ic.time = h5::read_attr_double(hdr, "Time");
      read_box(hdr, ic.box);
      // emden ic's files for SWIFT: open boundaries shifted into [0, BoxSize)^3.
      if (h5::has_attr(hdr, "Periodic") && h5::read_attr_i64s(hdr, "Periodic").at(0) == 0) {
        ic.box = Box{};
        if (h5::has_attr(hdr, "CoordinateShift")) {
          const std::vector<double> sh = h5::read_attr_doubles(hdr, "CoordinateShift");
          if (sh.size() != 3) throw h5::Error("Header/CoordinateShift must hold 3 values");
          const Vec3 d{sh[0], sh[1], sh[2]};
          for (Vec3& x : p.pos) x = x - d;
        }
      }
    }
    if (run_units) {
      refuse_cosmological(file);
      RunUnits fu;
      std::string where;
      if (file_units(file, fu, where) &&
          !(same_unit(fu.length_cm, run_units->length_cm) && same_unit(fu.mass_g, run_units->mass_g) &&
            same_unit(fu.time_s, run_units->time_s))) {
        const double fl = fu.length_cm / run_units->length_cm;
        const double fm = fu.mass_g / run_units->mass_g;
        const double ft = fu.time_s / run_units->time_s;
        const double fv = fl / ft;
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
                     path.c_str(), where.c_str(), fu.length_cm, fu.mass_g, fu.time_s,
                     run_units->length_cm, run_units->mass_g, run_units->time_s);
      }
    }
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
