// Files for and from other codes (src/io/layout.cpp, src/io/ic_reader.cpp): the IC reader converts a file's
// units (a cgs GADGET/SWIFT file) into code units or refuses, emden ic's open-boundary
// files fit SWIFT's [0, BoxSize)^3 and read back at the original positions, and the
// attributes pynbody and SWIFT read are there.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "io/snapshot.hpp"
#include "io/ic_reader.hpp"
#include "util/params.hpp"
#include "test_files.hpp"

using namespace emden;

namespace {

namespace fs = std::filesystem;

using emden_test::TempDir;

// A scalar attribute stored as file_type.
void attr(hid_t loc, const char* name, hid_t file_type, hid_t mem_type, const void* v) {
  const hid_t s = H5Screate(H5S_SCALAR);
  const hid_t a = H5Acreate2(loc, name, file_type, s, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, mem_type, v);
  H5Aclose(a);
  H5Sclose(s);
}
void attr_d(hid_t loc, const char* name, double v) { attr(loc, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &v); }
void attr_i(hid_t loc, const char* name, int v) { attr(loc, name, H5T_STD_I32LE, H5T_NATIVE_INT, &v); }

void dset(hid_t g, const char* name, const std::vector<double>& v, int cols) {
  hsize_t dims[2] = {v.size() / cols, 3};
  const hid_t s = H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr);
  const hid_t d = H5Dcreate2(g, name, H5T_IEEE_F64LE, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Dclose(d);
  H5Sclose(s);
}

constexpr double kRsun = 6.957e10, kMsun = 1.98841e33;

// A two-particle foreign file in cgs: positions 1 and 2 solar radii, masses 0.5 Msun,
// velocity 1 km/s, u = 1e12 erg/g, Time 1000 s.  units: "gadget" (Units group, GADGET
// names), "swift" (Units group, SWIFT names), "header" (GADGET-2 Header attributes),
// "partial" (length only), "none", "cosmo" (comoving GADGET-4).
std::string cgs_file(const std::string& dir, const std::string& units) {
  const std::string path = dir + "/" + units + ".hdf5";
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hid_t h = H5Gcreate2(f, "Header", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  attr_d(h, "Time", 1000.0);
  attr_d(h, "BoxSize", 0.0);
  if (units == "header") {
    attr_d(h, "UnitLength_in_cm", 1.0);
    attr_d(h, "UnitMass_in_g", 1.0);
    attr_d(h, "UnitVelocity_in_cm_per_s", 1.0);
  }
  H5Gclose(h);
  if (units == "gadget" || units == "swift" || units == "partial") {
    const hid_t u = H5Gcreate2(f, "Units", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    if (units == "gadget") {
      attr_d(u, "UnitLength_in_cm", 1.0);
      attr_d(u, "UnitMass_in_g", 1.0);
      attr_d(u, "UnitVelocity_in_cm_per_s", 1.0);
    } else if (units == "swift") {
      attr_d(u, "Unit length in cgs (U_L)", 1.0);
      attr_d(u, "Unit mass in cgs (U_M)", 1.0);
      attr_d(u, "Unit time in cgs (U_t)", 1.0);
      attr_d(u, "Unit current in cgs (U_I)", 1.0);
      attr_d(u, "Unit temperature in cgs (U_T)", 1.0);
    } else {
      attr_d(u, "UnitLength_in_cm", 1.0);
    }
    H5Gclose(u);
  }
  if (units == "cosmo") {
    const hid_t prm = H5Gcreate2(f, "Parameters", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    attr_i(prm, "ComovingIntegrationOn", 1);
    H5Gclose(prm);
  }
  const hid_t g = H5Gcreate2(f, "PartType0", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  dset(g, "Coordinates", {kRsun, 0, 0, 2 * kRsun, 0, 0}, 3);
  dset(g, "Velocities", {1e5, 0, 0, 0, -1e5, 0}, 3);
  dset(g, "Masses", {0.5 * kMsun, 0.5 * kMsun}, 1);
  dset(g, "InternalEnergy", {1e12, 2e12}, 1);
  H5Gclose(g);
  H5Fclose(f);
  return path;
}

RunUnits solar() {
  Params p;  // defaults: solar radius, solar mass, G = 1
  return run_units_from_params(p);
}

// The metadata of a snapshot of the cubic kernel in the default (solar) units.
SnapshotMeta cubic_solar_meta() {
  SnapshotMeta m;
  m.kernel_name = "cubic";
  m.kernel_support = 2;
  m.units = solar();
  return m;
}

// A scalar attribute read as T (HDF5 converts the stored type).
template <class T>
T read_attr(hid_t loc, const char* name, hid_t mem_type) {
  T v{};
  const hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  H5Aread(a, mem_type, &v);
  H5Aclose(a);
  return v;
}

}  // namespace

TEST(Compat, RunUnitsFromDefaultParametersMakeGEqualOne) {
  const RunUnits u = solar();
  EXPECT_EQ(u.length_cm, kRsun);
  EXPECT_EQ(u.mass_g, kMsun);
  EXPECT_NEAR(6.67430e-8 * u.mass_g * u.time_s * u.time_s / std::pow(u.length_cm, 3), 1.0, 1e-12);
}

TEST(Compat, CgsFilesAreConvertedIntoCodeUnits) {
  const TempDir tmp("emden_compat");
  const RunUnits u = solar();
  const double v_unit = u.length_cm / u.time_s;
  for (const char* kind : {"gadget", "swift", "header"}) {
    const InitialConditions ic = read_initial_conditions(cgs_file(tmp.str(), kind), u);
    const Particles& p = ic.particles;
    ASSERT_EQ(p.size(), 2u) << kind;
    EXPECT_NEAR(p.pos[0].x, 1.0, 1e-14) << kind;
    EXPECT_NEAR(p.pos[1].x, 2.0, 1e-14) << kind;
    EXPECT_NEAR(p.mass[0], 0.5, 1e-14) << kind;
    EXPECT_NEAR(p.vel[0].x, 1e5 / v_unit, 1e-14 * 1e5 / v_unit) << kind;
    EXPECT_NEAR(p.vel[1].y, -1e5 / v_unit, 1e-14 * 1e5 / v_unit) << kind;
    EXPECT_NEAR(p.u[1], 2e12 / (v_unit * v_unit), 1e-14 * 2e12 / (v_unit * v_unit)) << kind;
    EXPECT_NEAR(ic.time, 1000.0 / u.time_s, 1e-14 * 1000.0 / u.time_s) << kind;
  }
  // The one-argument form reads the stored values as they are.
  const InitialConditions raw = read_initial_conditions(cgs_file(tmp.str(), "gadget"));
  EXPECT_EQ(raw.particles.pos[0].x, kRsun);
}

TEST(Compat, FilesWithoutUnitsAreCodeUnitsAndBadUnitsAreRefused) {
  const TempDir tmp("emden_compat");
  const InitialConditions ic = read_initial_conditions(cgs_file(tmp.str(), "none"), solar());
  EXPECT_EQ(ic.particles.pos[0].x, kRsun);  // no units stated: taken as code units
  for (const char* kind : {"partial", "cosmo"}) {
    try {
      read_initial_conditions(cgs_file(tmp.str(), kind), solar());
      ADD_FAILURE() << kind << " was accepted";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(kind), std::string::npos) << msg;  // names the file
      EXPECT_TRUE(msg.find("units only in part") != std::string::npos ||
                  msg.find("cosmological") != std::string::npos) << msg;
    }
  }
}

TEST(Compat, OwnSnapshotsReadBackBitwiseInTheSameUnitsAndConvertInOthers) {
  const TempDir tmp("emden_compat");
  Particles p;
  p.resize(3);
  for (std::size_t i = 0; i < 3; ++i) {
    p.pos[i] = {0.1 * i - 0.3, 0.2, -0.7};
    p.vel[i] = {0.01, 0.02 * i, 0};
    p.mass[i] = 1.0 / 3;
    p.u[i] = 0.05 + i;
    p.id[i] = i + 1;
    p.h[i] = 0.3;
  }
  SnapshotMeta m = cubic_solar_meta();
  m.time = 0.5;
  const std::string path = tmp.file("s.hdf5");
  write_snapshot(path, p, m);
  const InitialConditions same = read_initial_conditions(path, solar());
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(same.particles.pos[i].x, p.pos[i].x);
    EXPECT_EQ(same.particles.u[i], p.u[i]);
  }
  RunUnits other = solar();
  other.length_cm *= 2;  // a run whose length unit is twice as long
  other.time_s = solar().time_s * std::sqrt(8.0);  // G = 1 again
  const InitialConditions conv = read_initial_conditions(path, other);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(conv.particles.pos[i].x, 0.5 * p.pos[i].x, 1e-15);
    EXPECT_NEAR(conv.particles.h[i], 0.5 * p.h[i], 1e-15);
    EXPECT_NEAR(conv.particles.u[i], 2.0 * p.u[i], 1e-14);  // v_unit^2 halves
    EXPECT_NEAR(conv.particles.mass[i], p.mass[i], 1e-15);
  }
  EXPECT_NEAR(conv.time, 0.5 / std::sqrt(8.0), 1e-15);
}

TEST(Compat, OpenBoundaryIcFilesFitSwiftsBoxAndReadBackInPlace) {
  const TempDir tmp("emden_compat");
  Particles p;
  p.resize(4);
  const Vec3 x[4] = {{-1, -1, -0.5}, {1, 0.5, 0.5}, {0.2, -0.3, 0.1}, {0, 0, 0}};
  for (std::size_t i = 0; i < 4; ++i) {
    p.pos[i] = x[i];
    p.mass[i] = 0.25;
    p.u[i] = 0.1;
    p.id[i] = i + 1;
    p.h[i] = 0.1;
  }
  SnapshotMeta m = cubic_solar_meta();
  m.initial_conditions = true;
  const std::string path = tmp.file("ic.hdf5");
  write_snapshot(path, p, m);

  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  double L = 0;
  int flag = -1, periodic = -1;
  {
    const hid_t h = H5Gopen2(f, "Header", H5P_DEFAULT);
    L = read_attr<double>(h, "BoxSize", H5T_NATIVE_DOUBLE);
    flag = read_attr<int>(h, "Flag_Entropy_ICs", H5T_NATIVE_INT);
    periodic = read_attr<int>(h, "Periodic", H5T_NATIVE_INT);
    H5Gclose(h);
  }
  EXPECT_EQ(flag, 0);
  EXPECT_EQ(periodic, 0);
  EXPECT_NEAR(L, 2.0 + 2 * 0.2, 1e-12);  // extent 2 plus the kernel support on each side
  std::vector<double> c(12);
  {
    const hid_t d = H5Dopen2(f, "/PartType0/Coordinates", H5P_DEFAULT);
    H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, c.data());
    H5Dclose(d);
  }
  for (double v : c) {
    EXPECT_GT(v, 0.0);
    EXPECT_LT(v, L);
  }
  // SWIFT reads all five unit attributes from a Units group.
  {
    const hid_t u = H5Gopen2(f, "Units", H5P_DEFAULT);
    for (const char* k : {"Unit length in cgs (U_L)", "Unit mass in cgs (U_M)", "Unit time in cgs (U_t)",
                          "Unit current in cgs (U_I)", "Unit temperature in cgs (U_T)"})
      EXPECT_GT(H5Aexists(u, k), 0) << k;
    H5Gclose(u);
  }
  H5Fclose(f);

  const InitialConditions ic = read_initial_conditions(path, solar());
  EXPECT_FALSE(ic.box.periodic);
  for (std::size_t i = 0; i < 4; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(ic.particles.pos[i][k], x[i][k], 1e-14) << i << " " << k;
}

TEST(Compat, SnapshotsCarryWhatPynbodyReads) {
  const TempDir tmp("emden_compat");
  Particles p;
  p.resize(2);
  for (std::size_t i = 0; i < 2; ++i) {
    p.mass[i] = 0.5;
    p.id[i] = i + 1;
    p.h[i] = 0.1;
  }
  SnapshotMeta m = cubic_solar_meta();
  m.time = 2.0;
  m.parameters = {{"eos.gamma", "1.4"}};
  const std::string path = tmp.file("s.hdf5");
  write_snapshot(path, p, m);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t prm = H5Gopen2(f, "Parameters", H5P_DEFAULT);
  for (const char* k : {"Omega0", "OmegaLambda", "HubbleParam", "Time_GYR", "BoxSize", "UnitLength_in_cm",
                        "UnitMass_in_g", "UnitVelocity_in_cm_per_s", "ComovingIntegrationOn"})
    EXPECT_GT(H5Aexists(prm, k), 0) << k;
  const double gyr = read_attr<double>(prm, "Time_GYR", H5T_NATIVE_DOUBLE);
  EXPECT_NEAR(gyr, 2.0 * m.units.time_s / 3.15576e16, 1e-12 * gyr);
  H5Gclose(prm);
  const hid_t d = H5Dopen2(f, "/PartType0/Density", H5P_DEFAULT);
  for (const char* k : {"VarDescription", "CGSConversionFactor", "aexp-scale-exponent", "h-scale-exponent"})
    EXPECT_GT(H5Aexists(d, k), 0) << k;
  H5Dclose(d);
  H5Fclose(f);
}
