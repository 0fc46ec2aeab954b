// The shared HDF5 layout (layout.hpp).
#include "io/layout.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "util/build_info.hpp"
#include "util/params.hpp"

namespace emden::io_detail {

namespace {

#if defined(__GNUC__) && !defined(__clang__)
constexpr const char* kCompiler = "GCC " __VERSION__;
#elif defined(__VERSION__)
constexpr const char* kCompiler = __VERSION__;
#else
constexpr const char* kCompiler = "unknown";
#endif

// "U_M U_L^-3 (code units)": the unit expression that pynbody's GADGET-HDF reader parses
// from VarDescription (OWLS/GADGET-3 convention: U_M, U_L, U_V with optional ^power; the
// last character is dropped by its parser, hence the trailing text).
std::string var_description(const FieldUnit& f) {
  std::string s;
  auto term = [&](const char* name, double e) {
    if (e == 0) return;
    if (!s.empty()) s += ' ';
    s += name;
    if (e != 1) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "^%g", e);
      s += buf;
    }
  };
  term("U_M", f.m);
  term("U_L", f.l);
  term("U_V", f.v);
  if (s.empty()) s = "dimensionless";
  return s + " (code units)";
}

void write_field_attrs(hid_t dset, const FieldInfo& field, const RunUnits& u) {
  const FieldUnit& f = field.unit;
  h5::write_attr_string(dset, "Description", field.description);
  h5::write_attr_string(dset, "Units", f.text);
  const double vel = u.length_cm / u.time_s;
  const double to_cgs = std::pow(u.length_cm, f.l) * std::pow(u.mass_g, f.m) * std::pow(vel, f.v);
  h5::write_attr_double(dset, "a_scaling", 0.0);
  h5::write_attr_double(dset, "h_scaling", 0.0);
  h5::write_attr_double(dset, "length_scaling", f.l);
  h5::write_attr_double(dset, "mass_scaling", f.m);
  h5::write_attr_double(dset, "velocity_scaling", f.v);
  h5::write_attr_double(dset, "to_cgs", to_cgs);
  h5::write_attr_string(dset, "VarDescription", var_description(f));
  h5::write_attr_double(dset, "CGSConversionFactor", to_cgs);
  h5::write_attr_double(dset, "aexp-scale-exponent", 0.0);
  h5::write_attr_double(dset, "h-scale-exponent", 0.0);
}

void require_size(std::size_t have, std::size_t n, const char* what) {
  if (have != n)
    throw std::runtime_error(std::string("particle array '") + what + "' has " +
                             std::to_string(have) + " entries, expected " + std::to_string(n));
}

}  // namespace

void check_meta(const Particles& p, const SnapshotMeta& meta) {
  const std::size_t n = p.size();
  p.for_each_field([&](const FieldInfo& f, const auto& a) {
    if (in_snapshot(f, meta)) require_size(a.size(), n, f.name);
  });
  if (!(meta.kernel_support > 0) || !std::isfinite(meta.kernel_support))
    throw std::runtime_error("kernel support ratio must be positive and finite");
  if (meta.box.periodic)
    for (int k = 0; k < 3; ++k)
      if (!(meta.box.hi[k] > meta.box.lo[k]))
        throw std::runtime_error("periodic box must have hi > lo in every dimension");
  if (!(meta.units.length_cm > 0) || !(meta.units.mass_g > 0) || !(meta.units.time_s > 0))
    throw std::runtime_error("code units must be positive");
}

namespace {

// Initial-condition files with open boundaries: the shift that puts every particle inside
// [0, L)^3 (SWIFT's requirement), centred, with the largest kernel support as a margin.
struct OpenBoxShift {
  bool active = false;
  Vec3 shift{0, 0, 0};
  double L = 0;
};

OpenBoxShift open_box_shift(const Particles& p, const SnapshotMeta& meta) {
  OpenBoxShift s;
  if (!meta.initial_conditions || meta.box.periodic || p.size() == 0) return s;
  Vec3 lo = p.pos[0], hi = p.pos[0];
  double hmax = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p.pos[i][k]);
      hi[k] = std::max(hi[k], p.pos[i][k]);
    }
    hmax = std::max(hmax, meta.kernel_support * p.h[i]);
  }
  double ext = 0;
  for (int k = 0; k < 3; ++k) ext = std::max(ext, hi[k] - lo[k]);
  const double margin = hmax > 0 ? hmax : (ext > 0 ? 0.05 * ext : 1.0);
  s.active = true;
  s.L = ext + 2 * margin;
  for (int k = 0; k < 3; ++k) s.shift[k] = 0.5 * s.L - 0.5 * (lo[k] + hi[k]);
  return s;
}

}  // namespace

void write_layout(hid_t file, const Particles& p, const SnapshotMeta& meta, bool extras, const h5::Writers& w) {
  const std::size_t n = total_rows(p, w);
  const std::size_t held = w.held_from;  // p's first element is row `held`
  const RunUnits& u = meta.units;
  const OpenBoxShift shift = open_box_shift(p, meta);
  const double box_size =
      meta.box.periodic ? meta.box.hi.x - meta.box.lo.x : (shift.active ? shift.L : 0.0);
  {
    h5::Id hdr = h5::create_group(file, "Header");
    // GADGET-2/3 convention (and GADGET-4 with GADGET2_HEADER): 32-bit unsigned counts,
    // the high 32 bits of the total in NumPart_Total_HighWord.
    std::vector<std::uint32_t> np(6, 0), hw(6, 0);
    np[0] = static_cast<std::uint32_t>(static_cast<std::uint64_t>(n) & 0xffffffffu);
    hw[0] = static_cast<std::uint32_t>(static_cast<std::uint64_t>(n) >> 32);
    h5::write_attr_u32s(hdr, "NumPart_ThisFile", np);
    h5::write_attr_u32s(hdr, "NumPart_Total", np);
    h5::write_attr_u32s(hdr, "NumPart_Total_HighWord", hw);
    h5::write_attr_doubles(hdr, "MassTable", std::vector<double>(6, 0.0));
    h5::write_attr_double(hdr, "Time", meta.time);
    h5::write_attr_double(hdr, "Redshift", 0.0);
    h5::write_attr_double(hdr, "BoxSize", box_size);
    h5::write_attr_i32(hdr, "NumFilesPerSnapshot", 1);
    h5::write_attr_i32(hdr, "Dimension", 3);
    h5::write_attr_double(hdr, "Omega0", 0.0);
    h5::write_attr_double(hdr, "OmegaLambda", 0.0);
    h5::write_attr_double(hdr, "HubbleParam", 1.0);
    h5::write_attr_i32(hdr, "Flag_DoublePrecision", 1);
    h5::write_attr_i32(hdr, "Flag_Entropy_ICs", 0);  // InternalEnergy is u, not entropy
    h5::write_attr_string(hdr, "Kernel", meta.kernel_name);
    h5::write_attr_double(hdr, "KernelSupportRatio", meta.kernel_support);
    if (meta.box.periodic) {
      h5::write_attr_doubles(hdr, "BoxMin", {meta.box.lo.x, meta.box.lo.y, meta.box.lo.z});
      h5::write_attr_doubles(hdr, "BoxMax", {meta.box.hi.x, meta.box.hi.y, meta.box.hi.z});
    }
    if (shift.active) {
      h5::write_attr_i32(hdr, "Periodic", 0);
      h5::write_attr_doubles(hdr, "CoordinateShift", {shift.shift.x, shift.shift.y, shift.shift.z});
    }
  }
  {
    h5::Id g = h5::create_group(file, "Units");
    const double vel = u.length_cm / u.time_s;
    h5::write_attr_double(g, "UnitLength_in_cm", u.length_cm);
    h5::write_attr_double(g, "UnitMass_in_g", u.mass_g);
    h5::write_attr_double(g, "UnitVelocity_in_cm_per_s", vel);
    h5::write_attr_double(g, "UnitTime_in_s", u.time_s);
    h5::write_attr_double(g, "UnitEnergy_in_cgs", u.mass_g * vel * vel);
    // SWIFT's names (it requires all five when an IC file has a Units group).
    h5::write_attr_double(g, "Unit length in cgs (U_L)", u.length_cm);
    h5::write_attr_double(g, "Unit mass in cgs (U_M)", u.mass_g);
    h5::write_attr_double(g, "Unit time in cgs (U_t)", u.time_s);
    h5::write_attr_double(g, "Unit current in cgs (U_I)", 1.0);
    h5::write_attr_double(g, "Unit temperature in cgs (U_T)", 1.0);
  }
  {
    h5::Id g = h5::create_group(file, "Parameters", /*track_order=*/true);
    for (const auto& [key, literal] : meta.parameters) {
      const ParamValue v = parse_value(literal);
      if (const bool* b = std::get_if<bool>(&v)) h5::write_attr_i32(g, key, *b ? 1 : 0);
      else if (const auto* i = std::get_if<std::int64_t>(&v)) h5::write_attr_i64(g, key, *i);
      else if (const double* d = std::get_if<double>(&v)) h5::write_attr_double(g, key, *d);
      else h5::write_attr_string(g, key, std::get<std::string>(v));
    }
    if (extras) {
      // GADGET-4 keeps these in Parameters; pynbody reads Omega0, OmegaLambda, HubbleParam
      // (and Time_GYR, else it derives the time from a cosmology) from any non-empty
      // Parameters group.  The values equal the Header's (yt merges the two groups).
      const double vel = u.length_cm / u.time_s;
      constexpr double kGyr_s = 3.15576e16;  // Julian gigayear
      h5::write_attr_double(g, "Omega0", 0.0);
      h5::write_attr_double(g, "OmegaLambda", 0.0);
      h5::write_attr_double(g, "HubbleParam", 1.0);
      h5::write_attr_double(g, "BoxSize", box_size);
      h5::write_attr_i32(g, "ComovingIntegrationOn", 0);
      h5::write_attr_double(g, "Time_GYR", meta.time * u.time_s / kGyr_s);
      h5::write_attr_double(g, "UnitLength_in_cm", u.length_cm);
      h5::write_attr_double(g, "UnitMass_in_g", u.mass_g);
      h5::write_attr_double(g, "UnitVelocity_in_cm_per_s", vel);
    }
  }
  {
    h5::Id g = h5::create_group(file, "Code");
    h5::write_attr_string(g, "Version", build_version());
    h5::write_attr_string(g, "GitRevision", build_git_revision());
    h5::write_attr_string(g, "Compiler", kCompiler);
    h5::write_attr_string(g, "BuildFlags", build_flags());
  }
  {
    // The registry's snapshot fields, in its order; the derived rows (shifted positions,
    // h as the support radius) are computed for this writer's rows only.
    h5::Id g = h5::create_group(file, "PartType0");
    const auto [r0, r1] = own_rows(n, w);
    p.for_each_field([&](const FieldInfo& f, const auto& a) {
      using T = typename std::decay_t<decltype(a)>::value_type;
      if (!in_snapshot(f, meta)) return;
      const T* rows = first_row(a, w);
      std::vector<T> derived;
      if constexpr (std::is_same_v<T, Vec3>) {
        if (f.id == Field::pos && shift.active) {
          derived.resize(r1 - r0);
          for (std::size_t i = r0; i < r1; ++i) derived[i - r0] = a[i - held] + shift.shift;
          rows = derived.data();
        }
      } else if constexpr (std::is_same_v<T, double>) {
        if (f.id == Field::h) {  // SmoothingLength is the support radius (GADGET convention)
          derived.resize(r1 - r0);
          for (std::size_t i = r0; i < r1; ++i) derived[i - r0] = meta.kernel_support * a[i - held];
          rows = derived.data();
        }
      }
      h5::Id d = h5::write_rows(g, f.dataset, FileType<T>::file(), FileType<T>::mem(), rows, field_dims<T>(n), w);
      write_field_attrs(d, f, u);
    });
  }
  if (meta.xdmf) {
    // 0..N-1, this writer's rows: the XDMF Polyvertex connectivity (xdmf.hpp).
    h5::Id g = h5::create_group(file, "Xdmf");
    const auto [r0, r1] = own_rows(n, w);
    if (n < (std::size_t{1} << 32)) {
      std::vector<std::uint32_t> idx(r1 - r0);
      for (std::size_t i = r0; i < r1; ++i) idx[i - r0] = static_cast<std::uint32_t>(i);
      h5::write_rows(g, "Connectivity", H5T_STD_U32LE, H5T_NATIVE_UINT32, idx.data(), {n}, w);
    } else {
      std::vector<std::uint64_t> idx(r1 - r0);
      for (std::size_t i = r0; i < r1; ++i) idx[i - r0] = i;
      h5::write_rows(g, "Connectivity", H5T_STD_U64LE, H5T_NATIVE_UINT64, idx.data(), {n}, w);
    }
  }
}

double snapshot_data_bytes(const Particles& p, const SnapshotMeta& meta, const h5::Writers& w) {
  double bytes_per_row = meta.xdmf ? 8.0 : 0.0;
  for (const FieldInfo& f : kFields)
    if (in_snapshot(f, meta)) bytes_per_row += 8.0 * f.components;  // (every snapshot field is 8-byte)
  return static_cast<double>(total_rows(p, w)) * bytes_per_row;
}

}  // namespace emden::io_detail
