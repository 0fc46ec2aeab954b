// Snapshot, initial-condition and restart files (src/io/: layout, snapshot, ic_reader, restart).
// Files are inspected with the HDF5 C API directly, independently of src/io's helpers,
// and foreign GADGET-style files are written here by hand.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <stdlib.h>
#include <unistd.h>

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "ics/initial_conditions.hpp"
#include "io/hdf5_util.hpp"
#include "io/restart.hpp"
#include "io/ic_reader.hpp"
#include "io/snapshot.hpp"
#include "util/params.hpp"
#include "test_files.hpp"

using namespace emden;

namespace {

using emden_test::slurp;
using emden_test::TempDir;

// ------------------------------------------------------------------ fixtures and helpers

bool exists(const std::string& path) { return std::filesystem::exists(path); }


template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

std::uint64_t bits(double x) {
  std::uint64_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}

double from_bits(std::uint64_t u) {
  double x;
  std::memcpy(&x, &u, sizeof x);
  return x;
}

// Awkward doubles that must survive bit for bit.
const std::vector<double>& specials() {
  static const std::vector<double> s = {
      -0.0, 0.0, 5e-324, -5e-324, DBL_MIN / 3, DBL_MIN, DBL_MAX, -DBL_MAX,
      std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
      from_bits(0x7ff8000000000123ull),  // quiet NaN with a payload
      from_bits(0xfff0000000000001ull),  // signalling NaN, negative
      1.0 / 3.0, -std::nextafter(1.0, 2.0)};
  return s;
}

// Doubles from random bit patterns (any value, NaNs and denormals included), specials first.
std::vector<double> random_bits(std::mt19937_64& rng, std::size_t n) {
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = i < specials().size() ? specials()[i] : from_bits(rng());
  return v;
}

std::vector<Vec3> random_bits_vec(std::mt19937_64& rng, std::size_t n) {
  std::vector<Vec3> v(n);
  const std::vector<double> a = random_bits(rng, 3 * n);
  std::memcpy(static_cast<void*>(v.data()), a.data(), a.size() * sizeof(double));
  return v;
}

// Every Particles array filled with arbitrary bits (restart test).
Particles random_particles(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Particles p;
  p.resize(n);
  p.pos = random_bits_vec(rng, n);
  p.vel = random_bits_vec(rng, n);
  p.acc = random_bits_vec(rng, n);
  p.acc_grav = random_bits_vec(rng, n);
  p.vel_half = random_bits_vec(rng, n);
  for (auto* a : {&p.mass, &p.u, &p.h, &p.alpha, &p.rho, &p.omega, &p.pressure, &p.cs, &p.divv,
                  &p.curlv, &p.ddivv_dt, &p.vsig_max, &p.zeta, &p.dudt, &p.dalpha_dt, &p.potential,
                  &p.u_half, &p.dt_allowed})
    *a = random_bits(rng, n);
  for (std::size_t i = 0; i < n; ++i) {
    p.id[i] = rng();
    p.nneigh[i] = static_cast<int>(static_cast<std::uint32_t>(rng()));
    p.ti_begin[i] = static_cast<std::int64_t>(rng());
    p.ti_end[i] = static_cast<std::int64_t>(rng());
    p.time_bin[i] = static_cast<int>(static_cast<std::uint32_t>(rng()));
    p.tree_key[i] = rng();
  }
  p.id[0] = 0;
  p.id[1] = ~std::uint64_t(0);
  p.nneigh[0] = std::numeric_limits<int>::min();
  return p;
}

// Physically sensible smoothing lengths, so support * h and back stays finite.
void sensible_h(Particles& p, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> d(1e-3, 10.0);
  for (auto& h : p.h) h = d(rng);
  if (p.size() > 1) p.h[1] = 5e-324;  // the smallest denormal: 2h and 2h/2 are exact
}

SnapshotMeta sample_meta(bool gravity, bool periodic) {
  SnapshotMeta m;
  m.time = 0.1 + 1e-17;
  m.kernel_name = "cubic";
  m.kernel_support = 2.0;
  if (periodic) {
    m.box.periodic = true;
    m.box.lo = {-0.5, -1.0, -2.0};
    m.box.hi = {0.5, 1.0, 2.0};
  }
  m.units = {3.0856775814913673e18, 1.988409870698051e33, 3.1556952e13};
  m.gravity = gravity;
  m.parameters = {{"eos.gamma", "1.6666666666666667"}, {"ic.particles", "4096"},
                  {"gravity.enabled", "true"},        {"output.dir", "\"runs/x y\""},
                  {"ic.generator", "\"sod\""},        {"time.end", "-3e-05"}};
  return m;
}

// ---- raw HDF5 access (independent of src/io)

struct H5File {
  hid_t id;
  explicit H5File(const std::string& path) : id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) {
    if (id < 0) throw std::runtime_error("cannot open " + path);
  }
  ~H5File() { H5Fclose(id); }
};

bool link_exists(hid_t loc, const std::string& path) {
  return H5Lexists(loc, path.c_str(), H5P_DEFAULT) > 0;
}

std::vector<hsize_t> shape_of(hid_t file, const std::string& path) {
  hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0) << path;
  hid_t s = H5Dget_space(d);
  std::vector<hsize_t> dims(H5Sget_simple_extent_ndims(s));
  H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  H5Sclose(s);
  H5Dclose(d);
  return dims;
}

template <class T>
std::vector<T> read_ds(hid_t file, const std::string& path, hid_t mem_type, std::size_t count) {
  std::vector<T> v(count);
  hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0) << path;
  EXPECT_GE(H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0) << path;
  H5Dclose(d);
  return v;
}

std::vector<double> read_doubles(hid_t file, const std::string& path, std::size_t count) {
  return read_ds<double>(file, path, H5T_NATIVE_DOUBLE, count);
}

std::vector<Vec3> read_vecs(hid_t file, const std::string& path, std::size_t n) {
  const std::vector<double> a = read_doubles(file, path, 3 * n);
  std::vector<Vec3> v(n);
  std::memcpy(static_cast<void*>(v.data()), a.data(), a.size() * sizeof(double));
  return v;
}

// Datatype of dataset or attribute; caller closes.
hid_t attr_type(hid_t loc, const std::string& obj, const std::string& name) {
  hid_t a = H5Aopen_by_name(loc, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  EXPECT_GE(a, 0) << obj << " @" << name;
  hid_t t = H5Aget_type(a);
  H5Aclose(a);
  return t;
}

bool attr_exists(hid_t loc, const std::string& obj, const std::string& name) {
  return H5Aexists_by_name(loc, obj.c_str(), name.c_str(), H5P_DEFAULT) > 0;
}

template <class T>
std::vector<T> read_attr(hid_t loc, const std::string& obj, const std::string& name, hid_t mem_type) {
  hid_t a = H5Aopen_by_name(loc, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  EXPECT_GE(a, 0) << obj << " @" << name;
  hid_t s = H5Aget_space(a);
  std::vector<T> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(s)));
  H5Sclose(s);
  EXPECT_GE(H5Aread(a, mem_type, v.data()), 0);
  H5Aclose(a);
  return v;
}

double attr_double(hid_t loc, const std::string& obj, const std::string& name) {
  return read_attr<double>(loc, obj, name, H5T_NATIVE_DOUBLE).at(0);
}

std::string attr_string(hid_t loc, const std::string& obj, const std::string& name) {
  hid_t a = H5Aopen_by_name(loc, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  EXPECT_GE(a, 0) << obj << " @" << name;
  hid_t t = H5Aget_type(a);
  EXPECT_EQ(H5Tget_class(t), H5T_STRING);
  EXPECT_EQ(H5Tis_variable_str(t), 0);  // fixed-length, as GADGET-4 writes
  std::vector<char> buf(H5Tget_size(t) + 1, '\0');
  H5Aread(a, t, buf.data());
  H5Tclose(t);
  H5Aclose(a);
  return std::string(buf.data());
}

// ---- writing foreign files by hand

struct H5Writer {
  hid_t file;
  explicit H5Writer(const std::string& path)
      : file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT)) {}
  ~H5Writer() { H5Fclose(file); }
  void group(const std::string& name) {
    H5Gclose(H5Gcreate2(file, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  }
  template <class T>
  void attr(const std::string& obj, const std::string& name, hid_t type, const std::vector<T>& v,
            bool scalar = false) {
    hsize_t n = v.size();
    hid_t s = scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr);
    hid_t o = H5Oopen(file, obj.c_str(), H5P_DEFAULT);
    hid_t a = H5Acreate2(o, name.c_str(), type, s, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, type, v.data());
    H5Aclose(a);
    H5Oclose(o);
    H5Sclose(s);
  }
  template <class T>
  void dataset(const std::string& path, hid_t type, const std::vector<T>& v, std::vector<hsize_t> dims) {
    hid_t s = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    hid_t d = H5Dcreate2(file, path.c_str(), type, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    H5Dclose(d);
    H5Sclose(s);
  }
};

// A minimal GADGET-2-style IC file: float32 data, MassTable instead of Masses, no IDs.
struct MinimalGadget {
  std::size_t n = 10;
  double mass0 = 0.5;  // MassTable[0]
  double box_size = 4.0;
  std::function<void(H5Writer&)> extra;  // more attributes or datasets
  std::vector<float> pos, vel, u;
  MinimalGadget() {
    for (std::size_t i = 0; i < 3 * n; ++i) {
      pos.push_back(0.1f * static_cast<float>(i) + 0.01f);
      vel.push_back(-0.3f * static_cast<float>(i));
    }
    for (std::size_t i = 0; i < n; ++i) u.push_back(1.5f + static_cast<float>(i));
  }
  void write(const std::string& path, int n_type1 = 0, bool type1_group = false,
             bool velocities = true, std::vector<hsize_t> coord_dims = {}) const {
    H5Writer w(path);
    w.group("Header");
    std::vector<int> np = {static_cast<int>(n), n_type1, 0, 0, 0, 0};
    w.attr("Header", "NumPart_ThisFile", H5T_NATIVE_INT, np);
    std::vector<unsigned> npt(np.begin(), np.end());
    w.attr("Header", "NumPart_Total", H5T_NATIVE_UINT, npt);
    w.attr("Header", "NumPart_Total_HighWord", H5T_NATIVE_UINT, std::vector<unsigned>(6, 0));
    w.attr("Header", "MassTable", H5T_NATIVE_DOUBLE, std::vector<double>{mass0, 0, 0, 0, 0, 0});
    w.attr("Header", "Time", H5T_NATIVE_DOUBLE, std::vector<double>{1.25}, true);
    w.attr("Header", "BoxSize", H5T_NATIVE_DOUBLE, std::vector<double>{box_size}, true);
    w.attr("Header", "NumFilesPerSnapshot", H5T_NATIVE_INT, std::vector<int>{1}, true);
    w.group("PartType0");
    if (coord_dims.empty()) coord_dims = {n, 3};
    w.dataset("PartType0/Coordinates", H5T_NATIVE_FLOAT, pos, coord_dims);
    if (velocities) w.dataset("PartType0/Velocities", H5T_NATIVE_FLOAT, vel, {n, 3});
    w.dataset("PartType0/InternalEnergy", H5T_NATIVE_FLOAT, u, {n});
    if (type1_group) {
      w.group("PartType1");
      if (n_type1 > 0)
        w.dataset("PartType1/Coordinates", H5T_NATIVE_FLOAT,
                  std::vector<float>(3 * static_cast<std::size_t>(n_type1), 1.0f),
                  {static_cast<hsize_t>(n_type1), 3});
    }
    if (extra) extra(w);
  }
};

// Expect an InputError whose message names the file and contains `what`.
template <class F>
void expect_input_error(F&& f, const std::string& path, const std::string& what) {
  try {
    f();
    ADD_FAILURE() << "no InputError for " << path << " (" << what << ")";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
  }
}

// The parameters of a run from the initial-condition file `path` (make_initial_conditions).
Params file_ic_params(const std::string& path) {
  Params params;
  params.set("ic.generator", std::string("file"));
  params.set("ic.file", path);
  params.set("time.end", 2.0);
  return params;
}

}  // namespace

// ==================================================================== snapshots

TEST(IOSnapshot, RoundTripsEveryDatasetBitForBit) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("snapshot_0001.hdf5");
  const std::size_t n = 257;
  Particles p = random_particles(n, 42);
  sensible_h(p, 7);
  SnapshotMeta meta = sample_meta(/*gravity=*/true, /*periodic=*/true);
  write_snapshot(path, p, meta);
  ASSERT_TRUE(exists(path));
  EXPECT_FALSE(exists(path + ".tmp"));

  {
    H5File f(path);
    EXPECT_EQ(shape_of(f.id, "PartType0/Coordinates"), (std::vector<hsize_t>{n, 3}));
    EXPECT_EQ(shape_of(f.id, "PartType0/Masses"), (std::vector<hsize_t>{n}));
    EXPECT_TRUE(same_bits(read_vecs(f.id, "PartType0/Coordinates", n), p.pos));
    EXPECT_TRUE(same_bits(read_vecs(f.id, "PartType0/Velocities", n), p.vel));
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/Masses", n), p.mass));
    EXPECT_TRUE(same_bits(read_ds<std::uint64_t>(f.id, "PartType0/ParticleIDs", H5T_NATIVE_UINT64, n), p.id));
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/InternalEnergy", n), p.u));
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/Density", n), p.rho));
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/Pressure", n), p.pressure));
    EXPECT_TRUE(same_bits(read_vecs(f.id, "PartType0/Acceleration", n), p.acc));
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/Potential", n), p.potential));
    EXPECT_TRUE(same_bits(read_vecs(f.id, "PartType0/GravityAcceleration", n), p.acc_grav));
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/ViscosityAlpha", n), p.alpha));
    // SmoothingLength is the support radius, GADGET's convention.
    std::vector<double> support(n);
    for (std::size_t i = 0; i < n; ++i) support[i] = 2.0 * p.h[i];
    EXPECT_TRUE(same_bits(read_doubles(f.id, "PartType0/SmoothingLength", n), support));
    // Stored types: double, IDs uint64.
    for (const char* ds : {"Coordinates", "Masses", "SmoothingLength", "Potential"}) {
      hid_t d = H5Dopen2(f.id, (std::string("PartType0/") + ds).c_str(), H5P_DEFAULT);
      hid_t t = H5Dget_type(d);
      EXPECT_TRUE(H5Tequal(t, H5T_IEEE_F64LE) > 0) << ds;
      H5Tclose(t);
      H5Dclose(d);
    }
    hid_t d = H5Dopen2(f.id, "PartType0/ParticleIDs", H5P_DEFAULT);
    hid_t t = H5Dget_type(d);
    EXPECT_TRUE(H5Tequal(t, H5T_STD_U64LE) > 0);
    H5Tclose(t);
    H5Dclose(d);
  }

  // And back through the reader.
  const InitialConditions ic = read_initial_conditions(path);
  EXPECT_TRUE(same_bits(ic.particles.pos, p.pos));
  EXPECT_TRUE(same_bits(ic.particles.vel, p.vel));
  EXPECT_TRUE(same_bits(ic.particles.mass, p.mass));
  EXPECT_TRUE(same_bits(ic.particles.u, p.u));
  EXPECT_TRUE(same_bits(ic.particles.id, p.id));
  EXPECT_TRUE(same_bits(ic.particles.h, p.h));  // support 2: 2h / 2 is exact
  EXPECT_EQ(ic.particles.size(), n);
  EXPECT_TRUE(same_bits(ic.particles.alpha, p.alpha));  // a continued run keeps its switch
  EXPECT_EQ(bits(ic.time), bits(meta.time));
  EXPECT_TRUE(ic.box.periodic);
  EXPECT_EQ(ic.box.lo, meta.box.lo);
  EXPECT_EQ(ic.box.hi, meta.box.hi);
}

// The registry (particles/particles.hpp) is the one list: every field flagged kSnapshot is a
// PartType0 dataset with its unit and description (gravity-only ones only with gravity),
// no other dataset is written, and every field flagged kRestart is in /Restart.
TEST(IOSnapshot, DatasetsAreTheRegistrysFields) {
  const TempDir tmp("emden_io");
  const std::size_t n = 33;
  Particles p = random_particles(n, 5);
  sensible_h(p, 3);
  for (bool gravity : {false, true}) {
    const std::string path = tmp.file(gravity ? "g.hdf5" : "s.hdf5");
    write_snapshot(path, p, sample_meta(gravity, /*periodic=*/false));
    H5File f(path);
    std::size_t expected = 0;
    for (const FieldInfo& fi : kFields) {
      const bool want = fi.has(kSnapshot) && (gravity || !fi.has(kGravityOnly));
      const std::string ds = std::string("PartType0/") + fi.dataset;
      if (!fi.has(kSnapshot)) continue;
      EXPECT_EQ(link_exists(f.id, ds), want) << ds << " gravity " << gravity;
      if (!want) continue;
      ++expected;
      EXPECT_EQ(shape_of(f.id, ds), fi.components == 3 ? (std::vector<hsize_t>{n, 3}) : (std::vector<hsize_t>{n}))
          << ds;
      EXPECT_EQ(attr_string(f.id, ds, "Units"), fi.unit.text) << ds;
      EXPECT_EQ(attr_string(f.id, ds, "Description"), fi.description) << ds;
      EXPECT_EQ(attr_double(f.id, ds, "length_scaling"), fi.unit.l) << ds;
    }
    hid_t g = H5Gopen2(f.id, "PartType0", H5P_DEFAULT);
    H5G_info_t info;
    H5Gget_info(g, &info);
    H5Gclose(g);
    EXPECT_EQ(info.nlinks, expected) << "datasets outside the registry";
  }
  const std::string path = tmp.file("r.hdf5");
  write_restart(path, p, sample_meta(true, false), RestartState{});
  H5File f(path);
  for (const FieldInfo& fi : kFields)
    EXPECT_EQ(link_exists(f.id, std::string("Restart/") + fi.name), fi.has(kRestart)) << fi.name;
}

TEST(IOSnapshot, SmoothingLengthIsSupportTimesH) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("s.hdf5");
  Particles p = random_particles(50, 3);
  sensible_h(p, 4);
  SnapshotMeta meta = sample_meta(false, false);
  meta.kernel_name = "quartic";
  meta.kernel_support = 2.5;
  write_snapshot(path, p, meta);
  {
    H5File f(path);
    const std::vector<double> sl = read_doubles(f.id, "PartType0/SmoothingLength", p.size());
    for (std::size_t i = 0; i < p.size(); ++i) EXPECT_EQ(bits(sl[i]), bits(2.5 * p.h[i])) << i;
    EXPECT_EQ(attr_double(f.id, "Header", "KernelSupportRatio"), 2.5);
    EXPECT_EQ(attr_string(f.id, "Header", "Kernel"), "quartic");
  }
  const InitialConditions ic = read_initial_conditions(path);
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(bits(ic.particles.h[i]), bits((2.5 * p.h[i]) / 2.5)) << i;
    EXPECT_NEAR(ic.particles.h[i], p.h[i], 1e-15 * p.h[i]) << i;
  }
  EXPECT_FALSE(ic.box.periodic);
}

TEST(IOSnapshot, HeaderUnitsParametersAndCodeFollowSpec) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("s.hdf5");
  const std::size_t n = 33;
  Particles p = random_particles(n, 5);
  SnapshotMeta meta = sample_meta(false, true);
  write_snapshot(path, p, meta);
  H5File f(path);
  const hid_t F = f.id;

  // Header
  for (const char* k : {"NumPart_ThisFile", "NumPart_Total", "NumPart_Total_HighWord"}) {
    hid_t t = attr_type(F, "Header", k);
    EXPECT_TRUE(H5Tequal(t, H5T_STD_U32LE) > 0) << k;
    H5Tclose(t);
  }
  EXPECT_EQ(read_attr<std::uint64_t>(F, "Header", "NumPart_ThisFile", H5T_NATIVE_UINT64),
            (std::vector<std::uint64_t>{n, 0, 0, 0, 0, 0}));
  EXPECT_EQ(read_attr<std::uint64_t>(F, "Header", "NumPart_Total", H5T_NATIVE_UINT64),
            (std::vector<std::uint64_t>{n, 0, 0, 0, 0, 0}));
  EXPECT_EQ(read_attr<std::uint64_t>(F, "Header", "NumPart_Total_HighWord", H5T_NATIVE_UINT64),
            (std::vector<std::uint64_t>(6, 0)));
  EXPECT_EQ(read_attr<double>(F, "Header", "MassTable", H5T_NATIVE_DOUBLE), std::vector<double>(6, 0.0));
  EXPECT_EQ(bits(attr_double(F, "Header", "Time")), bits(meta.time));
  EXPECT_EQ(attr_double(F, "Header", "BoxSize"), 1.0);
  EXPECT_EQ(read_attr<double>(F, "Header", "BoxMin", H5T_NATIVE_DOUBLE), (std::vector<double>{-0.5, -1, -2}));
  EXPECT_EQ(read_attr<double>(F, "Header", "BoxMax", H5T_NATIVE_DOUBLE), (std::vector<double>{0.5, 1, 2}));
  EXPECT_EQ(read_attr<int>(F, "Header", "NumFilesPerSnapshot", H5T_NATIVE_INT).at(0), 1);
  EXPECT_EQ(read_attr<int>(F, "Header", "Dimension", H5T_NATIVE_INT).at(0), 3);
  EXPECT_EQ(read_attr<int>(F, "Header", "Flag_DoublePrecision", H5T_NATIVE_INT).at(0), 1);
  EXPECT_EQ(attr_double(F, "Header", "Redshift"), 0.0);
  EXPECT_EQ(attr_double(F, "Header", "Omega0"), 0.0);
  EXPECT_EQ(attr_double(F, "Header", "OmegaLambda"), 0.0);
  EXPECT_EQ(attr_double(F, "Header", "HubbleParam"), 1.0);
  EXPECT_EQ(attr_string(F, "Header", "Kernel"), "cubic");
  EXPECT_EQ(attr_double(F, "Header", "KernelSupportRatio"), 2.0);
  EXPECT_FALSE(attr_exists(F, "Header", "Code"));

  // Units
  EXPECT_EQ(attr_double(F, "Units", "UnitLength_in_cm"), meta.units.length_cm);
  EXPECT_EQ(attr_double(F, "Units", "UnitMass_in_g"), meta.units.mass_g);
  EXPECT_EQ(attr_double(F, "Units", "UnitTime_in_s"), meta.units.time_s);
  EXPECT_EQ(attr_double(F, "Units", "UnitVelocity_in_cm_per_s"), meta.units.length_cm / meta.units.time_s);

  // Parameters, typed
  {
    hid_t t = attr_type(F, "Parameters", "eos.gamma");
    EXPECT_EQ(H5Tget_class(t), H5T_FLOAT);
    H5Tclose(t);
    t = attr_type(F, "Parameters", "ic.particles");
    EXPECT_EQ(H5Tget_class(t), H5T_INTEGER);
    EXPECT_EQ(H5Tget_size(t), 8u);
    H5Tclose(t);
    t = attr_type(F, "Parameters", "gravity.enabled");
    EXPECT_EQ(H5Tget_class(t), H5T_INTEGER);
    H5Tclose(t);
  }
  EXPECT_EQ(attr_double(F, "Parameters", "eos.gamma"), 1.6666666666666667);
  EXPECT_EQ(read_attr<std::int64_t>(F, "Parameters", "ic.particles", H5T_NATIVE_INT64).at(0), 4096);
  EXPECT_EQ(read_attr<int>(F, "Parameters", "gravity.enabled", H5T_NATIVE_INT).at(0), 1);
  EXPECT_EQ(attr_string(F, "Parameters", "output.dir"), "runs/x y");
  EXPECT_EQ(attr_string(F, "Parameters", "ic.generator"), "sod");
  EXPECT_EQ(attr_double(F, "Parameters", "time.end"), -3e-05);

  // Code
  // (Values come from the Makefile when layout.cpp was compiled, which may predate
  // this test's object: only check they are filled in.)
  for (const char* k : {"Version", "GitRevision", "Compiler", "BuildFlags"})
    EXPECT_FALSE(attr_string(F, "Code", k).empty()) << k;

  // Groups that would make yt or pynbody pick another reader
  for (const char* g : {"Constants", "Policy", "FOF", "Group", "Subhalo", "Config", "PartType1"})
    EXPECT_FALSE(link_exists(F, g)) << g;

  // Every dataset says what it is and its units; no gravity fields without gravity
  for (const char* ds : {"Coordinates", "Velocities", "Masses", "ParticleIDs", "InternalEnergy",
                         "Density", "SmoothingLength", "Pressure", "Acceleration", "ViscosityAlpha"}) {
    const std::string obj = std::string("PartType0/") + ds;
    ASSERT_TRUE(link_exists(F, obj)) << ds;
    EXPECT_FALSE(attr_string(F, obj, "Description").empty()) << ds;
    EXPECT_FALSE(attr_string(F, obj, "Units").empty()) << ds;
    for (const char* k : {"a_scaling", "h_scaling", "length_scaling", "mass_scaling", "velocity_scaling", "to_cgs"})
      EXPECT_TRUE(attr_exists(F, obj, k)) << ds << " " << k;
  }
  EXPECT_EQ(attr_string(F, "PartType0/Coordinates", "Units"), "code length");
  EXPECT_EQ(attr_double(F, "PartType0/Coordinates", "to_cgs"), meta.units.length_cm);
  EXPECT_EQ(attr_double(F, "PartType0/Density", "length_scaling"), -3.0);
  EXPECT_FALSE(link_exists(F, "PartType0/Potential"));
  EXPECT_FALSE(link_exists(F, "PartType0/GravityAcceleration"));
  EXPECT_FALSE(link_exists(F, "Restart"));
}

TEST(IOSnapshot, OpenBoxHasZeroBoxSize) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("s.hdf5");
  Particles p = random_particles(4, 8);
  write_snapshot(path, p, sample_meta(false, false));
  {
    H5File f(path);
    EXPECT_EQ(attr_double(f.id, "Header", "BoxSize"), 0.0);
    EXPECT_FALSE(attr_exists(f.id, "Header", "BoxMin"));
  }
  EXPECT_FALSE(read_initial_conditions(path).box.periodic);
}

TEST(IOSnapshot, AtomicWriteReplacesOnlyAfterSuccess) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("snapshot_0000.hdf5");
  Particles a = random_particles(20, 1), b = random_particles(30, 2);
  const SnapshotMeta meta = sample_meta(true, false);
  write_snapshot(path, a, meta);
  EXPECT_FALSE(exists(path + ".tmp"));
  write_snapshot(path, b, meta);  // replaces
  EXPECT_FALSE(exists(path + ".tmp"));
  EXPECT_EQ(read_initial_conditions(path).particles.size(), 30u);
  const std::string before = slurp(path);

  // A failure half-way through the file (a duplicate attribute) leaves the old file.
  SnapshotMeta bad = meta;
  bad.parameters.push_back(bad.parameters.front());
  try {
    write_snapshot(path, a, bad);
    ADD_FAILURE() << "no error for a duplicate parameter";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_FALSE(exists(path + ".tmp"));
  EXPECT_EQ(slurp(path), before);

  // Inconsistent arrays are refused before anything is written.
  Particles c = a;
  c.vel.pop_back();
  EXPECT_THROW(write_snapshot(path, c, meta), std::runtime_error);
  EXPECT_FALSE(exists(path + ".tmp"));
  EXPECT_EQ(slurp(path), before);

  // The temporary cannot be created (a directory is in the way): error, old file kept.
  std::filesystem::create_directory(path + ".tmp");
  try {
    write_snapshot(path, a, meta);
    ADD_FAILURE() << "no error when the temporary file cannot be created";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_TRUE(std::filesystem::is_directory(path + ".tmp"));
  EXPECT_EQ(slurp(path), before);
  std::filesystem::remove(path + ".tmp");

  // A missing output directory is an error naming the path.
  EXPECT_THROW(write_snapshot(tmp.file("no/such/dir/s.hdf5"), a, meta), std::runtime_error);
}

TEST(IOSnapshot, EmptyParticleSetIsWrittenButRefusedAsInitialConditions) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("empty.hdf5");
  Particles p;
  write_snapshot(path, p, sample_meta(true, true));
  {
    H5File f(path);
    EXPECT_EQ(shape_of(f.id, "PartType0/Coordinates"), (std::vector<hsize_t>{0, 3}));
  }
  expect_input_error([&] { read_initial_conditions(path); }, path, "no particles");
}

// ==================================================================== foreign files

TEST(IOGadgetFile, MinimalFloat32FileWithMassTableAndNoIDs) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("gadget_ic.hdf5");
  MinimalGadget g;
  g.write(path);
  const InitialConditions ic = read_initial_conditions(path);
  const Particles& p = ic.particles;
  ASSERT_EQ(p.size(), g.n);
  for (std::size_t i = 0; i < g.n; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(p.pos[i][k], static_cast<double>(g.pos[3 * i + k]));
      EXPECT_EQ(p.vel[i][k], static_cast<double>(g.vel[3 * i + k]));
    }
    EXPECT_EQ(p.u[i], static_cast<double>(g.u[i]));
    EXPECT_EQ(p.mass[i], 0.5);
    EXPECT_EQ(p.id[i], i + 1);
    EXPECT_EQ(p.h[i], 0.0);  // unknown: the caller guesses
    EXPECT_EQ(p.alpha[i], 0.0);  // unknown: make_initial_conditions sets viscosity.alpha
  }
  EXPECT_EQ(p.rho.size(), g.n);
  EXPECT_EQ(ic.time, 1.25);
  EXPECT_TRUE(ic.box.periodic);
  EXPECT_EQ(ic.box.lo, Vec3(0, 0, 0));
  EXPECT_EQ(ic.box.hi, Vec3(4, 4, 4));
}

TEST(IOGadgetFile, SmoothingLengthWithoutSupportRatioLeavesHZero) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("g.hdf5");
  MinimalGadget g;
  g.write(path);
  {
    hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hsize_t n = g.n;
    hid_t s = H5Screate_simple(1, &n, nullptr);
    hid_t d = H5Dcreate2(f, "PartType0/SmoothingLength", H5T_NATIVE_FLOAT, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    std::vector<float> hs(g.n, 0.2f);
    H5Dwrite(d, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, hs.data());
    std::vector<std::uint32_t> ids(g.n);
    for (std::size_t i = 0; i < g.n; ++i) ids[i] = static_cast<std::uint32_t>(100 + i);
    hid_t d2 = H5Dcreate2(f, "PartType0/ParticleIDs", H5T_STD_U32LE, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Dwrite(d2, H5T_NATIVE_UINT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, ids.data());
    H5Dclose(d2);
    H5Dclose(d);
    H5Sclose(s);
    H5Fclose(f);
  }
  const InitialConditions ic = read_initial_conditions(path);
  for (std::size_t i = 0; i < g.n; ++i) {
    EXPECT_EQ(ic.particles.h[i], 0.0);
    EXPECT_EQ(ic.particles.id[i], 100 + i);
  }
}

TEST(IOGadgetFile, OtherParticleTypesAreRefused) {
  const TempDir tmp("emden_io");
  MinimalGadget g;
  const std::string a = tmp.file("with_dm.hdf5");
  g.write(a, /*n_type1=*/7, /*type1_group=*/true);
  expect_input_error([&] { read_initial_conditions(a); }, a, "PartType1");

  const std::string b = tmp.file("count_only.hdf5");
  g.write(b, 7, false);
  expect_input_error([&] { read_initial_conditions(b); }, b, "type 1");

  const std::string c = tmp.file("empty_group.hdf5");
  g.write(c, 0, true);
  expect_input_error([&] { read_initial_conditions(c); }, c, "PartType1");
}

TEST(IOGadgetFile, MissingDatasetsAndWrongShapesAreRefused) {
  const TempDir tmp("emden_io");
  MinimalGadget g;
  const std::string a = tmp.file("novel.hdf5");
  g.write(a, 0, false, /*velocities=*/false);
  expect_input_error([&] { read_initial_conditions(a); }, a, "Velocities");

  const std::string b = tmp.file("shape.hdf5");
  g.write(b, 0, false, true, {g.n * 3});  // flat Coordinates
  expect_input_error([&] { read_initial_conditions(b); }, b, "Coordinates");

  const std::string c = tmp.file("nomass.hdf5");
  MinimalGadget massless;
  massless.mass0 = 0;
  massless.write(c);
  expect_input_error([&] { read_initial_conditions(c); }, c, "Masses");

  const std::string d = tmp.file("short_u.hdf5");
  {
    H5Writer w(d);
    w.group("Header");
    w.group("PartType0");
    w.dataset("PartType0/Coordinates", H5T_NATIVE_DOUBLE, std::vector<double>(9, 1.0), {3, 3});
    w.dataset("PartType0/Velocities", H5T_NATIVE_DOUBLE, std::vector<double>(9, 1.0), {3, 3});
    w.dataset("PartType0/Masses", H5T_NATIVE_DOUBLE, std::vector<double>(3, 1.0), {3});
    w.dataset("PartType0/InternalEnergy", H5T_NATIVE_DOUBLE, std::vector<double>(2, 1.0), {2});
  }
  expect_input_error([&] { read_initial_conditions(d); }, d, "InternalEnergy");

  const std::string e = tmp.file("nogas.hdf5");
  {
    H5Writer w(e);
    w.group("Header");
  }
  expect_input_error([&] { read_initial_conditions(e); }, e, "PartType0");
}

TEST(IOGadgetFile, HeadersAndIDsThatWouldChangeThePhysicsAreRefused) {
  // Each would otherwise run without a word with other physics or lose the particles'
  // identities: entropy read as u, a broken periodic box taken as open boundaries or
  // overridden by BoxMax, negative IDs renumbered, float IDs truncated.
  const TempDir tmp("emden_io");
  auto refused = [&](const std::string& name, MinimalGadget g, const std::string& what) {
    const std::string path = tmp.file(name);
    g.write(path);
    expect_input_error([&] { read_initial_conditions(path); }, path, what);
  };
  MinimalGadget entropy;
  entropy.extra = [](H5Writer& w) { w.attr("Header", "Flag_Entropy_ICs", H5T_NATIVE_INT, std::vector<int>{1}, true); };
  refused("entropy.hdf5", entropy, "Flag_Entropy_ICs");
  for (const double L : {-1.0, std::nan("")}) {
    MinimalGadget box;
    box.box_size = L;
    refused("box.hdf5", box, "BoxSize");
  }
  MinimalGadget disagree;
  disagree.extra = [](H5Writer& w) {
    w.attr("Header", "BoxMin", H5T_NATIVE_DOUBLE, std::vector<double>{0, 0, 0});
    w.attr("Header", "BoxMax", H5T_NATIVE_DOUBLE, std::vector<double>{5, 5, 5});
  };
  refused("disagree.hdf5", disagree, "BoxSize");
  MinimalGadget negative;
  negative.extra = [&](H5Writer& w) {
    std::vector<std::int64_t> ids(negative.n);
    for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<std::int64_t>(i) - 3;
    w.dataset("PartType0/ParticleIDs", H5T_NATIVE_INT64, ids, {negative.n});
  };
  refused("negative_ids.hdf5", negative, "negative");
  MinimalGadget floats;
  floats.extra = [&](H5Writer& w) {
    w.dataset("PartType0/ParticleIDs", H5T_NATIVE_DOUBLE, std::vector<double>(floats.n, 7.5), {floats.n});
  };
  refused("float_ids.hdf5", floats, "integer");
  // (datasets the run does not keep: refused by make_initial_conditions, as NaN in the others)
  auto refused_for_a_run = [&](const std::string& name, MinimalGadget g, const std::string& what) {
    const std::string path = tmp.file(name);
    g.box_size = 0.0;
    g.write(path);
    const Params params = file_ic_params(path);
    expect_input_error([&] { make_initial_conditions(params); }, path, what);
  };
  MinimalGadget nan_density;
  nan_density.extra = [&](H5Writer& w) {
    std::vector<double> rho(nan_density.n, 1.0);
    rho[4] = std::nan("");
    w.dataset("PartType0/Density", H5T_NATIVE_DOUBLE, rho, {nan_density.n});
  };
  refused_for_a_run("nan_density.hdf5", nan_density, "PartType0/Density row 4 is not finite");
  MinimalGadget nan_acc;
  nan_acc.extra = [&](H5Writer& w) {
    std::vector<double> a(3 * nan_acc.n, 0.0);
    a[3 * 6 + 2] = std::numeric_limits<double>::infinity();
    w.dataset("PartType0/Acceleration", H5T_NATIVE_DOUBLE, a, {nan_acc.n, 3});
  };
  refused_for_a_run("nan_acc.hdf5", nan_acc, "PartType0/Acceleration row 6 is not finite");
  MinimalGadget two_masses;  // MassTable[0] = 0.5 and a Masses dataset that says otherwise
  two_masses.extra = [&](H5Writer& w) {
    w.dataset("PartType0/Masses", H5T_NATIVE_DOUBLE, std::vector<double>(two_masses.n, 0.7), {two_masses.n});
  };
  refused("two_masses.hdf5", two_masses, "MassTable");
  // Still read: a flag of 0, open boundaries (BoxSize 0), signed IDs that are all >= 0.
  MinimalGadget fine;
  fine.box_size = 0.0;
  fine.extra = [&](H5Writer& w) {
    w.attr("Header", "Flag_Entropy_ICs", H5T_NATIVE_INT, std::vector<int>{0}, true);
    std::vector<std::int64_t> ids(fine.n);
    for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<std::int64_t>(40 + i);
    w.dataset("PartType0/ParticleIDs", H5T_NATIVE_INT64, ids, {fine.n});
  };
  const std::string ok = tmp.file("fine.hdf5");
  fine.write(ok);
  const InitialConditions ic = read_initial_conditions(ok);
  EXPECT_FALSE(ic.box.periodic);
  for (std::size_t i = 0; i < fine.n; ++i) EXPECT_EQ(ic.particles.id[i], 40 + i);
}

TEST(IOGadgetFile, AFilesIdsAreKeptZeroIncludedUnlessAllAreZero) {
  // IDs 0..N-1 (GADGET allows 0) are the particles' identities: kept, not renumbered; a
  // file whose IDs are all 0 (placeholders) is numbered 1..N.
  const TempDir tmp("emden_io");
  auto ids_after = [&](const std::string& name, const std::vector<std::uint64_t>& ids) {
    MinimalGadget g;
    g.box_size = 0.0;
    g.extra = [&](H5Writer& w) { w.dataset("PartType0/ParticleIDs", H5T_NATIVE_UINT64, ids, {g.n}); };
    const std::string path = tmp.file(name);
    g.write(path);
    const Params params = file_ic_params(path);
    InitialConditions ic = make_initial_conditions(params);
    return ic.particles.id;
  };
  std::vector<std::uint64_t> from0(10), zeros(10, 0), expect(10);
  for (std::size_t i = 0; i < 10; ++i) from0[i] = i, expect[i] = i + 1;
  EXPECT_EQ(ids_after("from0.hdf5", from0), from0);
  EXPECT_EQ(ids_after("zeros.hdf5", zeros), expect);
}

TEST(IOGadgetFile, ViscosityAlphaOutsideItsRangeIsRefused) {
  // alpha = 1e10 would run (and fail later with a negative u): refused on input.
  const TempDir tmp("emden_io");
  MinimalGadget g;
  g.box_size = 0.0;
  g.extra = [&](H5Writer& w) {
    std::vector<double> a(g.n, 0.5);
    a[3] = 1e10;
    w.dataset("PartType0/ViscosityAlpha", H5T_NATIVE_DOUBLE, a, {g.n});
  };
  const std::string path = tmp.file("alpha.hdf5");
  g.write(path);
  const Params params = file_ic_params(path);
  for (const char* what : {"ViscosityAlpha row 3", "viscosity.alpha_max"})
    expect_input_error([&] { make_initial_conditions(params); }, path, what);
}

TEST(IOGadgetFile, TwoParticlesAtOnePositionAreRefusedNamingBoth) {
  // Their pair force would be 0/0 at the first force evaluation.
  const TempDir tmp("emden_io");
  MinimalGadget g;
  for (int k = 0; k < 3; ++k) g.pos[3 * 7 + k] = g.pos[3 * 2 + k];
  g.box_size = 0.0;
  const std::string path = tmp.file("twins.hdf5");
  g.write(path);
  expect_input_error([&] { make_initial_conditions(file_ic_params(path)); }, path,
                     "Coordinates row 7 (ParticleID 8) is at the position of row 2 (ParticleID 3)");
}

TEST(IOInputFile, NonHdf5MissingAndDirectoryAreInputErrors) {
  const TempDir tmp("emden_io");
  const std::string text = tmp.file("notes.hdf5");
  {
    std::ofstream out(text);
    out << "this is not an HDF5 file\n";
  }
  expect_input_error([&] { read_initial_conditions(text); }, text, "not an HDF5 file");
  const std::string missing = tmp.file("missing.hdf5");
  expect_input_error([&] { read_initial_conditions(missing); }, missing, "No such file");
  const std::string dir = tmp.file("adir");
  std::filesystem::create_directory(dir);
  expect_input_error([&] { read_initial_conditions(dir); }, dir, "directory");
  expect_input_error(
      [&] {
        Particles p;
        SnapshotMeta m;
        RestartState s;
        read_restart(text, p, m, s);
      },
      text, "not an HDF5 file");
}

// ==================================================================== restarts

TEST(IORestart, RoundTripsEveryArrayClockAndCounterBitForBit) {
  // Keep this list in step with particles.hpp (the writer static_asserts the same count).
  static_assert(sizeof(Particles) == 29 * sizeof(std::vector<double>), "update this test");
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("restart_0003.hdf5");
  const std::size_t n = 301;
  const Particles p = random_particles(n, 99);
  SnapshotMeta meta = sample_meta(/*gravity=*/true, /*periodic=*/true);
  meta.parameters = Params().resolved();  // the real, full parameter set
  RestartState st;
  st.time = from_bits(0x3fb999999999999bull);
  st.dt = 5e-324;
  st.step = (std::int64_t(1) << 40) + 3;
  st.clocks = {{"next_snapshot_time", 0.30000000000000004},
               {"next_checkpoint_time", -0.0},
               {"next_energy_time", std::numeric_limits<double>::infinity()},
               {"E_tot0", -1.2345678901234567e-300}};
  st.counters = {{"snapshot_index", 3},
                 {"checkpoint_index", -1},
                 {"particle_updates", std::numeric_limits<std::int64_t>::max()}};
  write_restart(path, p, meta, st);
  EXPECT_FALSE(exists(path + ".tmp"));

  Particles q;
  q.resize(3);  // replaced entirely
  SnapshotMeta m;
  RestartState s;
  read_restart(path, q, m, s);

  ASSERT_EQ(q.size(), n);
  EXPECT_TRUE(same_bits(q.pos, p.pos));
  EXPECT_TRUE(same_bits(q.vel, p.vel));
  EXPECT_TRUE(same_bits(q.mass, p.mass));
  EXPECT_TRUE(same_bits(q.u, p.u));
  EXPECT_TRUE(same_bits(q.id, p.id));
  EXPECT_TRUE(same_bits(q.h, p.h));
  EXPECT_TRUE(same_bits(q.alpha, p.alpha));
  EXPECT_TRUE(same_bits(q.rho, p.rho));
  EXPECT_TRUE(same_bits(q.omega, p.omega));
  EXPECT_TRUE(same_bits(q.pressure, p.pressure));
  EXPECT_TRUE(same_bits(q.cs, p.cs));
  EXPECT_TRUE(same_bits(q.divv, p.divv));
  EXPECT_TRUE(same_bits(q.curlv, p.curlv));
  EXPECT_TRUE(same_bits(q.ddivv_dt, p.ddivv_dt));
  EXPECT_TRUE(same_bits(q.vsig_max, p.vsig_max));
  EXPECT_TRUE(same_bits(q.zeta, p.zeta));
  EXPECT_TRUE(same_bits(q.nneigh, p.nneigh));
  EXPECT_TRUE(same_bits(q.acc, p.acc));
  EXPECT_TRUE(same_bits(q.acc_grav, p.acc_grav));
  EXPECT_TRUE(same_bits(q.dudt, p.dudt));
  EXPECT_TRUE(same_bits(q.dalpha_dt, p.dalpha_dt));
  EXPECT_TRUE(same_bits(q.potential, p.potential));
  EXPECT_TRUE(same_bits(q.vel_half, p.vel_half));
  EXPECT_TRUE(same_bits(q.u_half, p.u_half));
  EXPECT_TRUE(same_bits(q.ti_begin, p.ti_begin));
  EXPECT_TRUE(same_bits(q.ti_end, p.ti_end));
  EXPECT_TRUE(same_bits(q.time_bin, p.time_bin));
  EXPECT_TRUE(same_bits(q.dt_allowed, p.dt_allowed));
  EXPECT_TRUE(same_bits(q.tree_key, p.tree_key));

  EXPECT_EQ(bits(s.time), bits(st.time));
  EXPECT_EQ(bits(s.dt), bits(st.dt));
  EXPECT_EQ(s.step, st.step);
  ASSERT_EQ(s.clocks.size(), st.clocks.size());
  for (const auto& [k, v] : st.clocks) {
    ASSERT_TRUE(s.clocks.count(k)) << k;
    EXPECT_EQ(bits(s.clocks.at(k)), bits(v)) << k;
  }
  EXPECT_EQ(s.counters, st.counters);

  EXPECT_EQ(bits(m.time), bits(meta.time));
  EXPECT_EQ(m.kernel_name, meta.kernel_name);
  EXPECT_EQ(bits(m.kernel_support), bits(meta.kernel_support));
  EXPECT_EQ(m.box.periodic, meta.box.periodic);
  EXPECT_EQ(m.box.lo, meta.box.lo);
  EXPECT_EQ(m.box.hi, meta.box.hi);
  EXPECT_EQ(bits(m.units.length_cm), bits(meta.units.length_cm));
  EXPECT_EQ(bits(m.units.mass_g), bits(meta.units.mass_g));
  EXPECT_EQ(bits(m.units.time_s), bits(meta.units.time_s));
  EXPECT_EQ(m.gravity, meta.gravity);
  // The literal text of every parameter, in order.
  EXPECT_EQ(m.parameters, meta.parameters);

  // The restart is also a readable snapshot.
  const InitialConditions ic = read_initial_conditions(path);
  EXPECT_TRUE(same_bits(ic.particles.pos, p.pos));
}

TEST(IORestart, ParameterLiteralsAreRecovered) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("r.hdf5");
  Particles p = random_particles(3, 1);
  SnapshotMeta meta = sample_meta(false, false);
  // Canonical renderings (Params::resolved()) come back verbatim; other spellings come
  // back as the canonical rendering of the same value.
  meta.parameters = {
      {"a.float", render_value(ParamValue(0.1))},
      {"a.whole_float", render_value(ParamValue(2.0))},
      {"a.big_float", render_value(ParamValue(1e300))},
      {"a.neg_int", render_value(ParamValue(std::int64_t(-42)))},
      {"a.true", "true"},
      {"a.false", "false"},
      {"a.zero", "0"},
      {"a.one", "1"},
      {"a.string", render_value(ParamValue(std::string("say \"hi\" \\ bye")))},
      {"a.empty", "\"\""},
      {"a.true_string", "\"true\""},
      {"b.literal", "'C:\\dir'"},
      {"b.hex", "0xff"},
      {"b.under", "1_000"},
      {"b.plusfloat", "+1.5e3"},
      {"b.inf", "inf"},
      {"b.bare", "runs/x"},
  };
  RestartState st;
  write_restart(path, p, meta, st);
  Particles q;
  SnapshotMeta m;
  RestartState s;
  read_restart(path, q, m, s);
  const std::vector<std::pair<std::string, std::string>> expect = {
      meta.parameters[0], meta.parameters[1], meta.parameters[2], meta.parameters[3],
      {"a.true", "true"}, {"a.false", "false"}, {"a.zero", "0"}, {"a.one", "1"},
      meta.parameters[8], {"a.empty", "\"\""}, {"a.true_string", "\"true\""},
      {"b.literal", "\"C:\\\\dir\""}, {"b.hex", "255"}, {"b.under", "1000"},
      {"b.plusfloat", "1500.0"}, {"b.inf", "inf"}, {"b.bare", "\"runs/x\""},
  };
  EXPECT_EQ(m.parameters, expect);
}

TEST(IORestart, InvalidStateAndNonRestartFilesAreRefused) {
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("r.hdf5");
  Particles p = random_particles(5, 2);
  const SnapshotMeta meta = sample_meta(false, false);
  RestartState st;
  st.clocks["step"] = 1.0;
  EXPECT_THROW(write_restart(path, p, meta, st), std::runtime_error);
  st.clocks.clear();
  st.counters["x"] = 1;
  st.clocks["x"] = 1.0;
  EXPECT_THROW(write_restart(path, p, meta, st), std::runtime_error);
  EXPECT_FALSE(exists(path));
  EXPECT_FALSE(exists(path + ".tmp"));
  Particles bad = p;
  bad.dudt.pop_back();
  EXPECT_THROW(write_restart(path, bad, meta, RestartState{}), std::runtime_error);

  const std::string snap = tmp.file("snapshot_0000.hdf5");
  write_snapshot(snap, p, meta);
  Particles q;
  SnapshotMeta m;
  RestartState s;
  expect_input_error([&] { read_restart(snap, q, m, s); }, snap, "Restart");
  expect_input_error([&] { read_restart(tmp.file("none.hdf5"), q, m, s); }, tmp.file("none.hdf5"),
                     "cannot open");
}

TEST(IOSnapshot, LeavesNoHdf5ObjectsOpenOnSuccessOrFailure) {
  const TempDir tmp("emden_io");
  Particles p = random_particles(16, 11);
  SnapshotMeta meta = sample_meta(true, true);
  const std::string snap = tmp.file("s.hdf5"), rst = tmp.file("r.hdf5");
  write_snapshot(snap, p, meta);
  write_restart(rst, p, meta, RestartState{});
  (void)read_initial_conditions(snap);
  Particles q;
  SnapshotMeta m;
  RestartState s;
  read_restart(rst, q, m, s);
  EXPECT_THROW(read_restart(snap, q, m, s), InputError);
  MinimalGadget g;
  const std::string bad = tmp.file("bad.hdf5");
  g.write(bad, 0, false, true, {g.n * 3});
  EXPECT_THROW(read_initial_conditions(bad), InputError);
  SnapshotMeta dup = meta;
  dup.parameters.push_back(dup.parameters.back());
  EXPECT_THROW(write_snapshot(snap, p, dup), std::runtime_error);
  EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0);
}

TEST(IOFileRows, ReadRowsReadsExactlyTheSliceOfEachShape) {
  // The parallel readers (IC and restart files on several MPI ranks) read row slices with
  // h5::read_rows: every slice of an (N,) and an (N, 3) dataset, empty ones included, must
  // hold exactly those rows.
  const TempDir tmp("emden_io");
  const std::string path = tmp.file("rows.hdf5");
  const std::size_t n = 11;
  std::vector<double> col(n), vec(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    col[i] = 0.5 + static_cast<double>(i);
    for (int k = 0; k < 3; ++k) vec[3 * i + k] = 100.0 * static_cast<double>(i) + k;
  }
  {
    emden::h5::Id f = emden::h5::create_file(path);
    emden::h5::write_rows(f, "col", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, col.data(), {n}, emden::FileWriters());
    emden::h5::write_rows(f, "vec", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, vec.data(), {n, 3}, emden::FileWriters());
    f.close("close");
  }
  emden::h5::Id f = emden::h5::open_file_readonly(path);
  emden::h5::Id dc(H5Dopen2(f, "col", H5P_DEFAULT)), dv(H5Dopen2(f, "vec", H5P_DEFAULT));
  for (std::size_t b = 0; b <= n; ++b)
    for (std::size_t e = b; e <= n; ++e) {
      std::vector<double> c(e - b + 1, -1.0), v(3 * (e - b) + 1, -1.0);
      emden::h5::read_rows(dc, H5T_NATIVE_DOUBLE, b, e, c.data());
      emden::h5::read_rows(dv, H5T_NATIVE_DOUBLE, b, e, v.data());
      for (std::size_t i = b; i < e; ++i) {
        EXPECT_EQ(c[i - b], col[i]);
        for (int k = 0; k < 3; ++k) EXPECT_EQ(v[3 * (i - b) + k], vec[3 * i + k]);
      }
      EXPECT_EQ(c[e - b], -1.0);  // nothing beyond the slice
      EXPECT_EQ(v[3 * (e - b)], -1.0);
    }
}

// What a restart takes from outside /Restart (the Parameters, Header and Units) is covered
// by Restart/MetaChecksum: an edited parameter or Header value refuses the file instead of
// continuing with other physics.
TEST(IORestart, EditedParametersOrHeaderAreRefused) {
  TempDir tmp;
  Particles p = random_particles(17, 4);
  for (bool periodic : {false, true}) {
    const SnapshotMeta meta = sample_meta(true, periodic);
    const std::string path = tmp.file(periodic ? "rp.hdf5" : "r.hdf5");
    write_restart(path, p, meta, RestartState{});
    {
      Particles q;
      SnapshotMeta m;
      RestartState s;
      read_restart(path, q, m, s);  // as written: accepted
      EXPECT_EQ(m.parameters.size(), meta.parameters.size());
    }
    // Each edit in a fresh copy of the file.
    auto edited = [&](const char* name, const std::function<void(hid_t)>& edit) {
      const std::string copy = tmp.file(std::string(name) + (periodic ? "_p" : "") + ".hdf5");
      std::filesystem::copy_file(path, copy, std::filesystem::copy_options::overwrite_existing);
      hid_t f = H5Fopen(copy.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
      edit(f);
      H5Fclose(f);
      return copy;
    };
    auto set_double = [](hid_t f, const char* group, const char* attr, double v) {
      hid_t g = H5Gopen2(f, group, H5P_DEFAULT);
      hid_t a = H5Aopen(g, attr, H5P_DEFAULT);
      H5Awrite(a, H5T_NATIVE_DOUBLE, &v);
      H5Aclose(a);
      H5Gclose(g);
    };
    for (const std::string& copy :
         {edited("gamma", [&](hid_t f) { set_double(f, "Parameters", "eos.gamma", 1.4); }),
          edited("time", [&](hid_t f) { set_double(f, "Header", "Time", 0.2); }),
          edited("support", [&](hid_t f) { set_double(f, "Header", "KernelSupportRatio", 2.5); }),
          edited("units", [&](hid_t f) { set_double(f, "Units", "UnitMass_in_g", 1.0); })}) {
      Particles q;
      SnapshotMeta m;
      RestartState s;
      expect_input_error([&] { read_restart(copy, q, m, s); }, copy, "checksum mismatch in the run's parameters");
    }
  }
}
