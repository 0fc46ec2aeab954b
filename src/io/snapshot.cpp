// Snapshot, initial-condition and restart files; see snapshot.hpp for the layout.
#include "io/snapshot.hpp"
#include "util/build_info.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <type_traits>

#include "io/hdf5_util.hpp"
#include "io/xdmf.hpp"
#include "util/signals.hpp"
#include "util/params.hpp"


namespace emden {

namespace {

static_assert(sizeof(Vec3) == 3 * sizeof(double) && std::is_standard_layout<Vec3>::value,
              "Vec3 arrays are written as N x 3 doubles");
static_assert(sizeof(int) == 4, "nneigh is stored as int32");

#if defined(__GNUC__) && !defined(__clang__)
constexpr const char* kCompiler = "GCC " __VERSION__;
#elif defined(__VERSION__)
constexpr const char* kCompiler = __VERSION__;
#else
constexpr const char* kCompiler = "unknown";
#endif

// ------------------------------------------------------------------ TOML literals
// Parameters are stored typed (so yt and h5py see numbers) and rendered back with
// render_value(), which reproduces Params::resolved() text exactly.

bool unescape_basic(const std::string& in, std::string& out) {
  out.clear();
  for (std::size_t i = 0; i < in.size(); ++i) {
    const char c = in[i];
    if (c == '"') return false;  // unescaped quote: not one string
    if (c != '\\') { out += c; continue; }
    if (++i >= in.size()) return false;
    switch (in[i]) {
      case 'b': out += '\b'; break;
      case 't': out += '\t'; break;
      case 'n': out += '\n'; break;
      case 'f': out += '\f'; break;
      case 'r': out += '\r'; break;
      case 'e': out += '\x1b'; break;
      case '"': out += '"'; break;
      case '\\': out += '\\'; break;
      case 'u':
      case 'U': {
        const std::size_t n = in[i] == 'u' ? 4 : 8;
        if (i + n >= in.size()) return false;
        unsigned long cp = 0;
        const char* first = in.data() + i + 1;
        auto r = std::from_chars(first, first + n, cp, 16);
        if (r.ec != std::errc() || r.ptr != first + n || cp > 0x10FFFF) return false;
        i += n;
        if (cp < 0x80) {
          out += static_cast<char>(cp);
        } else if (cp < 0x800) {
          out += static_cast<char>(0xC0 | (cp >> 6));
          out += static_cast<char>(0x80 | (cp & 0x3F));
        } else if (cp < 0x10000) {
          out += static_cast<char>(0xE0 | (cp >> 12));
          out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
          out += static_cast<char>(0x80 | (cp & 0x3F));
        } else {
          out += static_cast<char>(0xF0 | (cp >> 18));
          out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
          out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
          out += static_cast<char>(0x80 | (cp & 0x3F));
        }
        break;
      }
      default: return false;
    }
  }
  return true;
}

// TOML digit separators: '_' only between two digits.
bool strip_underscores(const std::string& in, std::string& out) {
  out.clear();
  for (std::size_t i = 0; i < in.size(); ++i) {
    if (in[i] != '_') { out += in[i]; continue; }
    if (i == 0 || i + 1 >= in.size() || !std::isxdigit(static_cast<unsigned char>(in[i - 1])) ||
        !std::isxdigit(static_cast<unsigned char>(in[i + 1])))
      return false;
  }
  return true;
}

bool parse_int_literal(const std::string& t, std::int64_t& v) {
  std::string s;
  if (!strip_underscores(t, s) || s.empty()) return false;
  int base = 10;
  std::size_t start = 0;
  bool neg = false;
  if (s[0] == '+' || s[0] == '-') { neg = s[0] == '-'; start = 1; }
  if (s.size() > start + 2 && s[start] == '0' &&
      (s[start + 1] == 'x' || s[start + 1] == 'o' || s[start + 1] == 'b')) {
    base = s[start + 1] == 'x' ? 16 : (s[start + 1] == 'o' ? 8 : 2);
    start += 2;
  }
  if (start >= s.size()) return false;
  const std::string digits = (neg ? "-" : "") + s.substr(start);
  const char* first = digits.data();
  const char* last = first + digits.size();
  auto r = std::from_chars(first, last, v, base);
  return r.ec == std::errc() && r.ptr == last;
}

bool parse_float_literal(const std::string& t, double& v) {
  std::string s;
  if (!strip_underscores(t, s) || s.empty()) return false;
  if (s[0] == '+') s.erase(0, 1);
  if (s.empty() || s[0] == '+') return false;
  const char* first = s.data();
  const char* last = first + s.size();
  auto r = std::from_chars(first, last, v);
  return r.ec == std::errc() && r.ptr == last;
}

ParamValue parse_literal(const std::string& text) {
  std::string t = text;
  const auto ws = " \t\r\n";
  const std::size_t b = t.find_first_not_of(ws);
  t = b == std::string::npos ? std::string() : t.substr(b, t.find_last_not_of(ws) - b + 1);
  if (t == "true") return true;
  if (t == "false") return false;
  if (t.size() >= 6 && t.compare(0, 3, "\"\"\"") == 0 && t.compare(t.size() - 3, 3, "\"\"\"") == 0) {
    std::string inner = t.substr(3, t.size() - 6), out;
    if (!inner.empty() && inner[0] == '\n') inner.erase(0, 1);
    std::string escaped;
    for (char c : inner) { if (c == '"') escaped += '\\'; escaped += c; }
    if (unescape_basic(escaped, out)) return out;
  } else if (t.size() >= 2 && t.front() == '"' && t.back() == '"') {
    std::string out;
    if (unescape_basic(t.substr(1, t.size() - 2), out)) return out;
  } else if (t.size() >= 6 && t.compare(0, 3, "'''") == 0 && t.compare(t.size() - 3, 3, "'''") == 0) {
    std::string inner = t.substr(3, t.size() - 6);
    if (!inner.empty() && inner[0] == '\n') inner.erase(0, 1);
    return inner;
  } else if (t.size() >= 2 && t.front() == '\'' && t.back() == '\'') {
    return t.substr(1, t.size() - 2);
  }
  std::int64_t i = 0;
  if (parse_int_literal(t, i)) return i;
  double d = 0;
  if (parse_float_literal(t, d)) return d;
  return text;  // anything else (arrays, dates, bare words) verbatim as a string
}

// ------------------------------------------------------------------ datasets

struct FieldInfo {
  const char* description;
  const char* units;
  double l, m, v;  // exponents of the length, mass and velocity units
};

// "U_M U_L^-3 (code units)": the unit expression that pynbody's GADGET-HDF reader parses
// from VarDescription (OWLS/GADGET-3 convention: U_M, U_L, U_V with optional ^power; the
// last character is dropped by its parser, hence the trailing text).
std::string var_description(const FieldInfo& f) {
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

void write_field_attrs(hid_t dset, const FieldInfo& f, const RunUnits& u) {
  h5::write_attr_string(dset, "Description", f.description);
  h5::write_attr_string(dset, "Units", f.units);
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

// This writer's rows [first, last) of n (all of them for one writer), and its first row of
// a per-particle array that every rank holds whole.
std::pair<std::size_t, std::size_t> own_rows(std::size_t n, const h5::Writers& w) {
  return w.collective() ? std::make_pair(w.row_begin, w.row_end) : std::make_pair(std::size_t{0}, n);
}
template <class T>
const T* first_row(const std::vector<T>& a, const h5::Writers& w) {
  return a.data() + (own_rows(a.size(), w).first - w.held_from);
}
// The number of rows of the file's per-particle datasets.
std::size_t total_rows(const Particles& p, const h5::Writers& w) { return w.total ? w.total : p.size(); }

// Per-particle datasets of n rows; `rows` points at this writer's first row.
void write_scalar_field(hid_t g, const char* name, const double* rows, std::size_t n, const FieldInfo& f,
                        const RunUnits& u, const h5::Writers& w) {
  h5::Id d = h5::write_rows(g, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, rows, {n}, w);
  write_field_attrs(d, f, u);
}

void write_vec_field(hid_t g, const char* name, const Vec3* rows, std::size_t n, const FieldInfo& f,
                     const RunUnits& u, const h5::Writers& w) {
  h5::Id d = h5::write_rows(g, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, rows, {n, 3}, w);
  write_field_attrs(d, f, u);
}

const FieldInfo kCoordinates{"Particle positions", "code length", 1, 0, 0};
const FieldInfo kVelocities{"Particle velocities", "code velocity (code length / code time)", 0, 0, 1};
const FieldInfo kMasses{"Particle masses", "code mass", 0, 1, 0};
const FieldInfo kIDs{"Unique particle identifiers (unchanged by reordering)", "dimensionless", 0, 0, 0};
const FieldInfo kInternalEnergy{"Specific internal energy", "code velocity^2", 0, 0, 2};
const FieldInfo kDensity{"SPH density", "code mass / code length^3", -3, 1, 0};
const FieldInfo kSmoothingLength{
    "Kernel support radius, KernelSupportRatio times the smoothing length h (GADGET convention)",
    "code length", 1, 0, 0};
const FieldInfo kPressure{"Pressure from the equation of state",
                          "code mass / (code length code time^2)", -3, 1, 2};
const FieldInfo kAcceleration{"Total acceleration (hydrodynamics plus gravity)",
                              "code length / code time^2", -1, 0, 2};
const FieldInfo kViscosityAlpha{"Artificial viscosity parameter alpha of the switch (read back by ic.generator = file)",
                                 "dimensionless", 0, 0, 0};
const FieldInfo kPotential{"Specific gravitational potential", "code velocity^2", 0, 0, 2};
const FieldInfo kGravityAcceleration{"Gravitational acceleration", "code length / code time^2",
                                     -1, 0, 2};

void require_size(std::size_t have, std::size_t n, const char* what) {
  if (have != n)
    throw std::runtime_error(std::string("particle array '") + what + "' has " +
                             std::to_string(have) + " entries, expected " + std::to_string(n));
}

void check_meta(const Particles& p, const SnapshotMeta& meta) {
  const std::size_t n = p.size();
  require_size(p.vel.size(), n, "vel");
  require_size(p.mass.size(), n, "mass");
  require_size(p.u.size(), n, "u");
  require_size(p.id.size(), n, "id");
  require_size(p.h.size(), n, "h");
  require_size(p.rho.size(), n, "rho");
  require_size(p.pressure.size(), n, "pressure");
  require_size(p.acc.size(), n, "acc");
  require_size(p.alpha.size(), n, "alpha");
  if (meta.gravity) {
    require_size(p.potential.size(), n, "potential");
    require_size(p.acc_grav.size(), n, "acc_grav");
  }
  if (!(meta.kernel_support > 0) || !std::isfinite(meta.kernel_support))
    throw std::runtime_error("kernel support ratio must be positive and finite");
  if (meta.box.periodic)
    for (int k = 0; k < 3; ++k)
      if (!(meta.box.hi[k] > meta.box.lo[k]))
        throw std::runtime_error("periodic box must have hi > lo in every dimension");
  if (!(meta.units.length_cm > 0) || !(meta.units.mass_g > 0) || !(meta.units.time_s > 0))
    throw std::runtime_error("code units must be positive");
}

// ------------------------------------------------------------------ the snapshot layout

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

// extras: the keys for other readers in Parameters (snapshots and IC files, not restarts).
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
      const ParamValue v = parse_literal(literal);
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
    h5::Id g = h5::create_group(file, "PartType0");
    // Derived datasets are computed for this writer's rows only.
    const auto [r0, r1] = own_rows(n, w);
    if (shift.active) {
      std::vector<Vec3> pos(r1 - r0);
      for (std::size_t i = r0; i < r1; ++i) pos[i - r0] = p.pos[i - held] + shift.shift;
      write_vec_field(g, "Coordinates", pos.data(), n, kCoordinates, u, w);
    } else {
      write_vec_field(g, "Coordinates", first_row(p.pos, w), n, kCoordinates, u, w);
    }
    write_vec_field(g, "Velocities", first_row(p.vel, w), n, kVelocities, u, w);
    write_scalar_field(g, "Masses", first_row(p.mass, w), n, kMasses, u, w);
    {
      h5::Id d = h5::write_rows(g, "ParticleIDs", H5T_STD_U64LE, H5T_NATIVE_UINT64, first_row(p.id, w), {n}, w);
      write_field_attrs(d, kIDs, u);
    }
    write_scalar_field(g, "InternalEnergy", first_row(p.u, w), n, kInternalEnergy, u, w);
    write_scalar_field(g, "Density", first_row(p.rho, w), n, kDensity, u, w);
    std::vector<double> hsml(r1 - r0);
    for (std::size_t i = r0; i < r1; ++i) hsml[i - r0] = meta.kernel_support * p.h[i - held];
    write_scalar_field(g, "SmoothingLength", hsml.data(), n, kSmoothingLength, u, w);
    write_scalar_field(g, "Pressure", first_row(p.pressure, w), n, kPressure, u, w);
    write_vec_field(g, "Acceleration", first_row(p.acc, w), n, kAcceleration, u, w);
    write_scalar_field(g, "ViscosityAlpha", first_row(p.alpha, w), n, kViscosityAlpha, u, w);
    if (meta.gravity) {
      write_scalar_field(g, "Potential", first_row(p.potential, w), n, kPotential, u, w);
      write_vec_field(g, "GravityAcceleration", first_row(p.acc_grav, w), n, kGravityAcceleration, u, w);
    }
  }
}

// fsync tmp, rename it over path and make the rename durable; "" or the reason it failed
// (tmp is then unlinked).
std::string sync_and_rename(const std::string& tmp, const std::string& path) {
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    const int rc = ::fsync(fd);
    const int err = errno;
    ::close(fd);
    if (rc != 0) {
      ::unlink(tmp.c_str());
      return "fsync " + tmp + ": " + std::strerror(err);
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return "rename " + tmp + ": " + std::strerror(err);
  }
  // Make the rename itself durable (best effort).
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
  return "";
}

// "" if the file system holding `file` has room for data_bytes of datasets plus the file's
// metadata (at most 256 KiB and 2%: about 35 kB for 2000 particles), else why not.
std::string check_free_space(const std::string& file, double data_bytes) {
  const std::size_t slash = file.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : file.substr(0, slash));
  struct statvfs fs;
  if (::statvfs(dir.c_str(), &fs) != 0) return "";  // unknown: let the write find out
  const double free_b = static_cast<double>(fs.f_bavail) * static_cast<double>(fs.f_frsize);
  const double need = 1.02 * data_bytes + 262144.0;
  if (free_b >= need) return "";
  char buf[160];
  std::snprintf(buf, sizeof buf, "No space left on device (about %.3g MB needed, %.3g MB free)", need / 1e6, free_b / 1e6);
  return buf;
}

// Every rank of a collective write stops at once with exit 1, after `message` (printed by
// the rank that has it).  For failures after the file was created: parallel HDF5 1.10 can
// neither close such a file (its metadata flush fails on one rank and leaves the others in
// mismatched barriers inside the library) nor leave it open through MPI_Finalize (its
// finalize hook closes every open file, collectively, and hangs the same way), so the
// process must not return.
[[noreturn]] void stop_every_rank(const std::string& message) {
  ignore_signals_while_stopping();  // (another rank's abort may signal this one)
  std::fprintf(stderr, "emden: error: %s\n", message.c_str());
  std::fflush(stderr);
  Comm::abort_all(1);
}

// The collective form of write_atomically: all ranks write the temporary file together;
// rank 0 alone flushes and renames it.  A write that would not fit is refused before
// anything is created (an ordinary error on every rank); a failure after that ends every
// rank (stop_every_rank): an agreed one (a dataset transfer or the creation failed on some
// rank) once rank 0 has removed the temporary file, any other (met by one rank alone: out of
// memory, say, while the others wait in a collective call) at once.
void write_collectively(const std::string& path, const std::string& tmp, const char* what,
                        const std::function<void(hid_t)>& body, const h5::Writers& w, double data_bytes) {
  const std::string head = path + ": cannot write " + what + ": ";
  // A collective file whose data went in but whose closing metadata flush fails on one rank
  // (a disk filled up just then) hangs the ranks inside HDF5: refuse a write that would not
  // fit.  Another process filling the disk during the write remains a risk (README,
  // "Running on several processes").
  std::string err;
  if (w.root()) err = check_free_space(tmp, data_bytes);
  err = h5::first_error(err, w);
  if (!err.empty()) throw std::runtime_error(head + err);
  try {
    h5::Id file = h5::create_file(tmp, w);
    try {
      body(file);
    } catch (...) {
      (void)file.release();  // never closed (see stop_every_rank)
      throw;
    }
    file.close("cannot close (flush) the file");
  } catch (const h5::AgreedError& e) {
    err = e.what();
  } catch (const std::exception& e) {
    stop_every_rank(head + e.what());
  }
  if (!err.empty()) {
    if (w.root()) ::unlink(tmp.c_str());
    (void)h5::first_error("", w);  // a barrier: no rank aborts before rank 0 has unlinked
    if (w.root()) stop_every_rank(head + err);
    (void)h5::first_error("", w);  // rank 0 never joins: this waits for its abort
    Comm::abort_all(1);
  }
  if (w.root()) err = sync_and_rename(tmp, path);
  err = h5::first_error(err, w);
  if (!err.empty()) throw std::runtime_error(head + err);  // the file was closed: a clean error
}

// Write through "<path>.tmp", flush to disk, rename over path (collective writers:
// write_collectively).
void write_atomically(const std::string& path, const char* what, const std::function<void(hid_t)>& body,
                      const h5::Writers& w, double data_bytes) {
  h5::quiet();
  const std::string tmp = path + ".tmp";
  if (w.collective()) {
    write_collectively(path, tmp, what, body, w, data_bytes);
    return;
  }
  try {
    h5::Id file = h5::create_file(tmp);
    body(file);
    file.close("cannot close (flush) the file");
  } catch (const std::exception& e) {
    ::unlink(tmp.c_str());  // unlink, not remove: never delete a directory of that name
    throw std::runtime_error(path + ": cannot write " + what + ": " + e.what());
  }
  const std::string err = sync_and_rename(tmp, path);
  if (!err.empty()) throw std::runtime_error(path + ": cannot write " + what + ": " + err);
}

// ------------------------------------------------------------------ reading helpers

[[noreturn]] void input_fail(const std::string& path, const std::string& why) {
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

constexpr std::size_t kAnyN = static_cast<std::size_t>(-1);

// Reads dataset `name` of group g converted to mem_type into resize(n), requiring shape
// (n,) for cols = 1 or (n, 3) for cols = 3; n == kAnyN on entry: take n from the dataset.
// rows: read only rows [rows.first, rows.second) of the n (a rank's slice); the default all.
using Rows = std::pair<std::size_t, std::size_t>;
const Rows kAllRows{0, static_cast<std::size_t>(-1)};

void read_array(hid_t g, const std::string& group, const std::string& name, std::size_t& n,
                int cols, hid_t mem_type, const std::function<void*(std::size_t)>& resize,
                const Rows& rows = kAllRows) {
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

void read_vec(hid_t g, const std::string& group, const std::string& name, std::size_t& n,
              std::vector<Vec3>& out, const Rows& rows = kAllRows) {
  read_array(g, group, name, n, 3, H5T_NATIVE_DOUBLE,
             [&](std::size_t m) -> void* { out.assign(m, Vec3{}); return out.data(); }, rows);
}

template <class T>
void read_col(hid_t g, const std::string& group, const std::string& name, std::size_t& n,
              hid_t mem_type, std::vector<T>& out, const Rows& rows = kAllRows) {
  read_array(g, group, name, n, 1, mem_type,
             [&](std::size_t m) -> void* { out.assign(m, T{}); return out.data(); }, rows);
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

// ------------------------------------------------------------------ restart arrays

// Restart files hold every field of EMDEN_PARTICLE_FIELDS (sph/particles.hpp) bit-exact,
// under its C++ name, with these file and memory types.
template <class T> struct RestartType;
template <> struct RestartType<double> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
};
template <> struct RestartType<Vec3> {  // N x 3 doubles
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
};
template <> struct RestartType<std::uint64_t> {
  static hid_t file() { return H5T_STD_U64LE; }
  static hid_t mem() { return H5T_NATIVE_UINT64; }
};
template <> struct RestartType<std::int64_t> {
  static hid_t file() { return H5T_STD_I64LE; }
  static hid_t mem() { return H5T_NATIVE_INT64; }
};
template <> struct RestartType<int> {
  static hid_t file() { return H5T_STD_I32LE; }
  static hid_t mem() { return H5T_NATIVE_INT; }
};
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");

bool reserved_restart_name(const std::string& s) {
  return s == "time" || s == "dt" || s == "step" || s == "run_id" || s == "StateChecksum";
}

// Restart files carry a checksum of every array and of the state attributes, checked on
// reading, so that a corrupted file is refused instead of giving a silently different run.
// FNV-1a (64 bit) over the little-endian bytes of the values as stored.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "restart checksums assume little-endian memory");
std::uint64_t fnv1a64(const void* data, std::size_t bytes, std::uint64_t h = 1469598103934665603ull) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (std::size_t k = 0; k < bytes; ++k) h = (h ^ b[k]) * 1099511628211ull;
  return h;
}
template <class T>
std::string checksum_text(const std::vector<T>& v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx",
                static_cast<unsigned long long>(fnv1a64(v.data(), v.size() * sizeof(T))));
  return buf;
}
// checksum_text of the whole dataset when each rank holds its rows in rank order: the hash
// passed from rank to rank (FNV-1a runs through the bytes in order), on every rank.
template <class T>
std::string chained_checksum_text(const std::vector<T>& v, const Comm& comm) {
  std::uint64_t h = 1469598103934665603ull;
  if (comm.rank() > 0) h = comm.recv_u64(comm.rank() - 1);
  h = fnv1a64(v.data(), v.size() * sizeof(T), h);
  if (comm.rank() + 1 < comm.size()) comm.send_u64(h, comm.rank() + 1);
  h = comm.broadcast_u64(h, comm.size() - 1);
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buf;
}
// The state attributes in one canonical text (hex floats: exact).
std::string state_checksum_text(const RestartState& st) {
  std::string text;
  char buf[96];
  std::snprintf(buf, sizeof buf, "time=%a dt=%a step=%lld run_id=", st.time, st.dt, static_cast<long long>(st.step));
  text += buf + st.run_id;
  for (const auto& [k, v] : st.clocks) {
    std::snprintf(buf, sizeof buf, "=%a;", v);
    text += " " + k + buf;
  }
  for (const auto& [k, v] : st.counters) text += " " + k + "=" + std::to_string(v) + ";";
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(fnv1a64(text.data(), text.size())));
  return buf;
}
template <class T>
void verify_checksum(hid_t g, const char* name, const std::vector<T>& v) {
  h5::Id d(h5::check_id(H5Dopen2(g, name, H5P_DEFAULT), std::string("cannot open Restart/") + name));
  if (!h5::has_attr(d, "Checksum")) throw h5::Error(std::string("Restart/") + name + " has no Checksum attribute");
  if (h5::read_attr_string(d, "Checksum") != checksum_text(v))
    throw h5::Error(std::string("checksum mismatch in Restart/") + name + ": the file is corrupted");
}

void write_restart_group(hid_t file, const Particles& p, const RestartState& st, const h5::Writers& w) {
  const std::size_t n = total_rows(p, w);
  p.for_each_field([&](const char* name, const auto& a) { require_size(a.size(), p.size(), name); });
  for (const auto& [k, v] : st.clocks) {
    (void)v;
    if (k.empty() || reserved_restart_name(k) || st.counters.count(k))
      throw std::runtime_error("restart clock name '" + k + "' is empty, reserved or also a counter");
  }
  for (const auto& [k, v] : st.counters) {
    (void)v;
    if (k.empty() || reserved_restart_name(k))
      throw std::runtime_error("restart counter name '" + k + "' is empty or reserved");
  }

  h5::Id g = h5::create_group(file, "Restart");
  h5::write_attr_double(g, "time", st.time);
  h5::write_attr_double(g, "dt", st.dt);
  h5::write_attr_i64(g, "step", st.step);
  h5::write_attr_string(g, "run_id", st.run_id.empty() ? "unknown" : st.run_id);
  for (const auto& [k, v] : st.clocks) h5::write_attr_double(g, k, v);
  for (const auto& [k, v] : st.counters) h5::write_attr_i64(g, k, v);
  RestartState canon = st;
  if (canon.run_id.empty()) canon.run_id = "unknown";
  h5::write_attr_string(g, "StateChecksum", state_checksum_text(canon));
  p.for_each_field([&](const char* name, const auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    const std::vector<hsize_t> dims = std::is_same_v<T, Vec3> ? std::vector<hsize_t>{n, 3} : std::vector<hsize_t>{n};
    h5::Id d = h5::write_rows(g, name, RestartType<T>::file(), RestartType<T>::mem(), first_row(a, w), dims, w);
    h5::write_attr_string(d, "Checksum", w.total ? chained_checksum_text(a, w.comm) : checksum_text(a));
  });
}

std::string attr_literal(hid_t g, const h5::AttrInfo& a, bool& ok) {
  ok = a.count == 1;
  if (!ok) return "";
  switch (a.kind) {
    case h5::AttrKind::Integer: {
      const std::int64_t v = h5::read_attr_i64s(g, a.name)[0];
      if (a.size <= 4 && (v == 0 || v == 1)) return render_value(ParamValue(v == 1));
      return render_value(ParamValue(v));
    }
    case h5::AttrKind::Float: return render_value(ParamValue(h5::read_attr_double(g, a.name)));
    case h5::AttrKind::String: return render_value(ParamValue(h5::read_attr_string(g, a.name)));
    default: ok = false; return "";
  }
}

// Bytes of the per-particle datasets of write_layout: Coordinates, Velocities, Masses,
// ParticleIDs, InternalEnergy, Density, SmoothingLength, Pressure, Acceleration,
// ViscosityAlpha (16 doubles), and Potential, GravityAcceleration (4) with gravity.
double snapshot_data_bytes(const Particles& p, const SnapshotMeta& meta, const h5::Writers& w) {
  return static_cast<double>(total_rows(p, w)) * 8.0 * (meta.gravity ? 20 : 16);
}

}  // namespace

// ==================================================================== public API

void write_snapshot(const std::string& path, const Particles& p, const SnapshotMeta& meta, const FileWriters& w) {
  try {
    check_meta(p, meta);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write snapshot: " + e.what());
  }
  write_atomically(path, "snapshot", [&](hid_t f) { write_layout(f, p, meta, /*extras=*/true, w); }, w,
                   snapshot_data_bytes(p, meta, w));
  if (!meta.initial_conditions && is_run_snapshot_name(path)) {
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

namespace {

// The file's units, if it states them (see snapshot.hpp).  Returns false for a file without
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

InitialConditions read_ic_impl(const std::string& path, const RunUnits* run_units, const Comm& comm,
                               bool keep_slices = false);

}  // namespace

InitialConditions read_initial_conditions(const std::string& path) { return read_ic_impl(path, nullptr, Comm()); }

InitialConditions read_initial_conditions(const std::string& path, const RunUnits& run_units) {
  return read_ic_impl(path, &run_units, Comm());
}

InitialConditions read_initial_conditions(const std::string& path, const RunUnits& run_units, const Comm& comm,
                                          bool keep_slices) {
  return read_ic_impl(path, &run_units, comm, keep_slices);
}

namespace {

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

    for (const char* req : {"Coordinates", "Velocities", "InternalEnergy"})
      if (!h5::has_link(g, req)) throw h5::Error(std::string("missing dataset PartType0/") + req);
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
      double zeta = 0;
      if (has_header && h5::has_attr(hdr, "KernelSupportRatio"))
        zeta = h5::read_attr_double(hdr, "KernelSupportRatio");
      if (zeta > 0 && std::isfinite(zeta))
        for (std::size_t i = 0; i < count; ++i) p.h[i] = hsml[i] / zeta;
    }
    // Datasets of other codes' (and emden's) snapshots that the run recomputes: not kept, but
    // a non-finite value there says the file is broken (InitialConditions::unread_defect).
    for (const char* name : {"Density", "Pressure", "Acceleration", "Potential"}) {
      if (!ic.unread_defect.empty()) break;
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

// The fields a file provides (pos, vel, u, mass, id, h, alpha) gathered; the others sized n.
void gather_ic_slices(Particles& p, std::size_t n, const Comm& comm) {
  gather_slices(p.pos, n, comm);
  gather_slices(p.vel, n, comm);
  gather_slices(p.u, n, comm);
  gather_slices(p.mass, n, comm);
  gather_slices(p.id, n, comm);
  gather_slices(p.h, n, comm);
  gather_slices(p.alpha, n, comm);
  p.resize(n);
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

// IC files are read in parallel: each rank its contiguous slice, then every rank gets all
// of them (every rank holds every particle; the domain sorts them by key).  A failure on
// any rank (a read error of one slice) stops every rank with that rank's message.
InitialConditions read_ic_impl(const std::string& path, const RunUnits* run_units, const Comm& comm,
                               bool keep_slices) {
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

void write_restart(const std::string& path, const Particles& p, const SnapshotMeta& meta,
                   const RestartState& st, const FileWriters& w) {
  try {
    check_meta(p, meta);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write restart file: " + e.what());
  }
  double bytes = snapshot_data_bytes(p, meta, w);
  p.for_each_field([&](const char*, const auto& a) { bytes += static_cast<double>(total_rows(p, w) * sizeof(a[0])); });
  write_atomically(path, "restart file", [&](hid_t f) {
    write_layout(f, p, meta, /*extras=*/false, w);
    write_restart_group(f, p, st, w);
  }, w, bytes);
}

std::vector<std::pair<std::string, std::string>> read_restart_parameters(const std::string& path, const Comm& comm) {
  std::vector<std::pair<std::string, std::string>> out;
  read_on_every_rank<InputError>(comm, [&] {
    h5::Id file = open_input(path);
    try {
      if (!h5::is_group(file, "Restart")) throw h5::Error("not a restart file (no Restart group)");
      if (!h5::is_group(file, "Parameters")) throw h5::Error("no Parameters group");
      h5::Id g = h5::open_group(file, "Parameters");
      for (const h5::AttrInfo& a : h5::list_attrs(g)) {
        bool ok = false;
        std::string lit = attr_literal(g, a, ok);
        if (ok) out.emplace_back(a.name, std::move(lit));
      }
    } catch (const h5::Error& e) {
      throw InputError(path + ": " + e.what());
    }
  });
  return out;
}

void read_restart(const std::string& path, Particles& p, SnapshotMeta& meta, RestartState& st, const Comm& comm,
                  bool keep_slices, std::size_t* total) {
  // Read in parallel like IC files: each rank its slice of every field, then every rank
  // all of them; the checksums are verified on the whole arrays, on every rank.
  h5::Id file;
  read_on_every_rank<InputError>(comm, [&] { file = open_input(path); });
  try {
    if (!h5::is_group(file, "Restart")) throw h5::Error("not a restart file (no Restart group)");
    if (!h5::is_group(file, "Header")) throw h5::Error("no Header group");
    SnapshotMeta m;
    RestartState s;
    Particles q;
    {
      h5::Id hdr = h5::open_group(file, "Header");
      m.time = h5::read_attr_double(hdr, "Time");
      m.kernel_name = h5::read_attr_string(hdr, "Kernel");
      m.kernel_support = h5::read_attr_double(hdr, "KernelSupportRatio");
      read_box(hdr, m.box);
    }
    {
      h5::Id u = h5::open_group(file, "Units");
      m.units.length_cm = h5::read_attr_double(u, "UnitLength_in_cm");
      m.units.mass_g = h5::read_attr_double(u, "UnitMass_in_g");
      m.units.time_s = h5::read_attr_double(u, "UnitTime_in_s");
    }
    {
      h5::Id g = h5::open_group(file, "PartType0");
      m.gravity = h5::has_link(g, "Potential");
    }
    if (h5::is_group(file, "Parameters")) {
      h5::Id g = h5::open_group(file, "Parameters");
      for (const h5::AttrInfo& a : h5::list_attrs(g)) {
        bool ok = false;
        std::string lit = attr_literal(g, a, ok);
        if (ok) m.parameters.emplace_back(a.name, std::move(lit));
      }
    }
    {
      h5::Id g = h5::open_group(file, "Restart");
      for (const h5::AttrInfo& a : h5::list_attrs(g)) {
        if (a.count != 1) continue;
        if (a.name == "time") s.time = h5::read_attr_double(g, a.name);
        else if (a.name == "dt") s.dt = h5::read_attr_double(g, a.name);
        else if (a.name == "step") s.step = h5::read_attr_i64s(g, a.name)[0];
        else if (a.name == "run_id") s.run_id = h5::read_attr_string(g, a.name);
        else if (a.name == "StateChecksum") continue;
        else if (a.kind == h5::AttrKind::Float) s.clocks[a.name] = h5::read_attr_double(g, a.name);
        else if (a.kind == h5::AttrKind::Integer) s.counters[a.name] = h5::read_attr_i64s(g, a.name)[0];
      }
      for (const char* req : {"time", "dt", "step"})
        if (!h5::has_attr(g, req)) throw h5::Error(std::string("missing attribute Restart/") + req);
      std::size_t n = kAnyN;
      Rows rows = kAllRows;
      read_on_every_rank<h5::Error>(comm, [&] {  // (every rank reads alike up to here)
        if (comm.size() > 1 && h5::has_link(g, "pos")) {
          h5::Id d(h5::check_id(H5Dopen2(g, "pos", H5P_DEFAULT), "cannot open dataset Restart/pos"));
          const std::vector<hsize_t> dims = h5::dataset_shape(d);
          if (!dims.empty()) {
            n = static_cast<std::size_t>(dims[0]);
            rows = rank_rows(n, comm.rank(), comm.size());
          }
        }
        q.for_each_field([&](const char* name, auto& a) {
          using T = typename std::decay_t<decltype(a)>::value_type;
          if (!h5::has_link(g, name)) throw h5::Error(std::string("missing dataset Restart/") + name);
          if constexpr (std::is_same_v<T, Vec3>) read_vec(g, "Restart", name, n, a, rows);
          else read_col(g, "Restart", name, n, RestartType<T>::mem(), a, rows);
        });
      });
      const bool sliced = keep_slices && rows != kAllRows;
      if (rows != kAllRows && !sliced) q.for_each_field([&](const char*, auto& a) { gather_slices(a, n, comm); });
      if (total) *total = sliced ? n : q.size();
      if (!h5::has_attr(g, "StateChecksum")) throw h5::Error("missing attribute Restart/StateChecksum");
      if (h5::read_attr_string(g, "StateChecksum") != state_checksum_text(s))
        throw h5::Error("checksum mismatch in the attributes of Restart (time, step, clocks): the file is corrupted");
      q.for_each_field([&](const char* name, const auto& a) {
        if (!sliced) return verify_checksum(g, name, a);
        // (each rank its slice: the whole dataset's hash passed along the ranks)
        h5::Id d(h5::check_id(H5Dopen2(g, name, H5P_DEFAULT), std::string("cannot open Restart/") + name));
        const std::string want = h5::has_attr(d, "Checksum") ? h5::read_attr_string(d, "Checksum") : "";
        if (want.empty()) throw h5::Error(std::string("Restart/") + name + " has no Checksum attribute");
        if (want != chained_checksum_text(a, comm))
          throw h5::Error(std::string("checksum mismatch in Restart/") + name + ": the file is corrupted");
      });
    }
    p = std::move(q);
    meta = std::move(m);
    st = std::move(s);
  } catch (const h5::Error& e) {
    input_fail(path, e.what());
  }
}

}  // namespace emden
