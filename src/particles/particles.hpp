// Gas particles stored as a structure of arrays: one contiguous array per field, so
// each loop streams only the fields it touches and the arrays can be reordered along
// a space-filling curve for cache locality.
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <type_traits>
#include <vector>

#include "util/vec3.hpp"

namespace emden {

// How each field travels (FieldInfo::flags).
enum FieldFlag : unsigned {
  kRestart = 1u << 0,        // restart files: bit-exact under its C++ name
  kSnapshot = 1u << 1,       // snapshots: a PartType0 dataset (GADGET name, unit, description)
  kGravityOnly = 1u << 2,    //   ... written only by runs with self-gravity
  kHalo = 1u << 3,           // copied with a halo particle (what a neighbour loop reads of j)
  kDensityResult = 1u << 4,  // refreshed on halo copies after the density loop and the switch
  kIcRequired = 1u << 5,     // initial-condition files: the dataset must be there
  kIcRead = 1u << 6,         // initial-condition files: read where the dataset is there
};

// A dataset's unit: its text and the exponents of the code length, mass and velocity units
// (GADGET-4's length_scaling, mass_scaling, velocity_scaling; to_cgs follows from them).
struct FieldUnit {
  const char* text;
  double l, m, v;
};
inline constexpr FieldUnit kNoUnit{"dimensionless", 0, 0, 0};
inline constexpr FieldUnit kLengthUnit{"code length", 1, 0, 0};
inline constexpr FieldUnit kMassUnit{"code mass", 0, 1, 0};
inline constexpr FieldUnit kVelocityUnit{"code velocity (code length / code time)", 0, 0, 1};
inline constexpr FieldUnit kSpecificEnergyUnit{"code velocity^2", 0, 0, 2};
inline constexpr FieldUnit kDensityUnit{"code mass / code length^3", -3, 1, 0};
inline constexpr FieldUnit kPressureUnit{"code mass / (code length code time^2)", -3, 1, 2};
inline constexpr FieldUnit kAccelerationUnit{"code length / code time^2", -1, 0, 2};

// EMDEN_PARTICLE_FIELDS is the one list of particle fields (as SPH-EXA's field registry).
// The struct members, resize(), permute(), MPI migration and halos (domain/), restart files,
// snapshots, their XDMF files and the initial-condition reader's expectations (io/) are all
// generated from it, so a new field is one line here.
//   X(type, name, value of a new element, flags, snapshot dataset ("" for none), unit,
//     description: the dataset's Description attribute where it has one)
#define EMDEN_PARTICLE_FIELDS(X)                                                                              \
  /* --- primary state (what initial conditions and restarts must provide) --- */                            \
  X(Vec3, pos, Vec3(), kRestart | kSnapshot | kHalo | kIcRequired, "Coordinates", kLengthUnit,                \
    "Particle positions")                                                                                     \
  X(Vec3, vel, Vec3(), kRestart | kSnapshot | kHalo | kIcRequired, "Velocities", kVelocityUnit,               \
    "Particle velocities")                                                                                    \
  X(double, mass, 0.0, kRestart | kSnapshot | kHalo | kIcRead, "Masses", kMassUnit, "Particle masses")        \
  X(std::uint64_t, id, 0, kRestart | kSnapshot | kHalo | kIcRead, "ParticleIDs", kNoUnit,                     \
    "Unique particle identifiers (unchanged by reordering)")                                                  \
  X(double, u, 0.0, kRestart | kSnapshot | kHalo | kDensityResult | kIcRequired, "InternalEnergy",            \
    kSpecificEnergyUnit, "Specific internal energy")                                                          \
  X(double, h, 0.0, kRestart | kSnapshot | kHalo | kDensityResult | kIcRead, "SmoothingLength", kLengthUnit,  \
    "Kernel support radius, KernelSupportRatio times the smoothing length h (GADGET convention)")             \
  X(double, alpha, 0.0, kRestart | kSnapshot | kHalo | kDensityResult | kIcRead, "ViscosityAlpha", kNoUnit,   \
    "Artificial viscosity parameter alpha of the switch (read back by ic.generator = file)")                  \
  /* --- derived each step --- */                                                                            \
  X(double, rho, 0.0, kRestart | kSnapshot | kHalo | kDensityResult, "Density", kDensityUnit, "SPH density")  \
  X(double, omega, 1.0, kRestart | kHalo | kDensityResult, "", kNoUnit,                                       \
    "grad-h term Omega_i = 1 - dh/drho sum_j m_j dW/dh")                                                      \
  X(double, pressure, 0.0, kRestart | kSnapshot | kHalo | kDensityResult, "Pressure", kPressureUnit,          \
    "Pressure from the equation of state")                                                                    \
  X(double, cs, 0.0, kRestart | kHalo | kDensityResult, "", kVelocityUnit, "sound speed")                     \
  X(double, divv, 0.0, kRestart | kHalo | kDensityResult, "", kNoUnit, "velocity divergence")                 \
  X(double, curlv, 0.0, kRestart | kHalo | kDensityResult, "", kNoUnit, "|curl v|")                           \
  X(double, ddivv_dt, 0.0, kRestart, "", kNoUnit, "time derivative of div v (Cullen & Dehnen switch)")        \
  X(double, vsig_max, 0.0, kRestart, "", kVelocityUnit, "maximum signal speed over neighbours")               \
  X(double, zeta, 0.0, kRestart | kHalo | kDensityResult, "", kNoUnit,                                        \
    "gravity grad-h term zeta_i (Price & Monaghan 2007, eq. 34)")                                             \
  X(int, nneigh, 0, kRestart, "", kNoUnit, "number of neighbours within the support radius")                  \
  X(Vec3, acc, Vec3(), kRestart | kSnapshot, "Acceleration", kAccelerationUnit,                               \
    "Total acceleration (hydrodynamics plus gravity)")                                                        \
  X(Vec3, acc_grav, Vec3(), kRestart | kSnapshot | kGravityOnly, "GravityAcceleration", kAccelerationUnit,    \
    "Gravitational acceleration")                                                                             \
  X(double, dudt, 0.0, kRestart, "", kNoUnit, "du/dt")                                                        \
  X(double, dalpha_dt, 0.0, kRestart, "", kNoUnit, "d alpha/dt (Morris & Monaghan switch)")                   \
  X(double, potential, 0.0, kRestart | kSnapshot | kGravityOnly, "Potential", kSpecificEnergyUnit,            \
    "Specific gravitational potential")                                                                       \
  /* --- block time steps (time.individual_steps; src/integrate/block_steps.hpp) --- */                      \
  X(Vec3, vel_half, Vec3(), kRestart, "", kVelocityUnit, "velocity after the opening half kick of the step")  \
  X(double, u_half, 0.0, kRestart, "", kSpecificEnergyUnit, "u after the opening half kick of the step")     \
  X(std::int64_t, ti_begin, 0, kRestart, "", kNoUnit, "integer time at which the particle's step began")      \
  X(std::int64_t, ti_end, 0, kRestart | kHalo, "", kNoUnit, "integer time at which the particle's step ends") \
  X(int, time_bin, 0, kRestart | kHalo, "", kNoUnit, "the particle's step is 2^time_bin ticks of the time line") \
  X(double, dt_allowed, 0.0, kRestart, "", kNoUnit, "longest step the criteria and the limiter allow (code time)") \
  X(std::uint64_t, tree_key, 0, kRestart, "", kNoUnit, "Morton key at the last tree build (restarts rebuild the tree)")

// A typed handle for each field: Field::rho names the density wherever a set of fields is
// chosen (halo exchanges), so a misspelt field is a compile error.
enum class Field : unsigned {
#define EMDEN_FIELD_ENUM(T, name, init, flags, dataset, unit, doc) name,
  EMDEN_PARTICLE_FIELDS(EMDEN_FIELD_ENUM)
#undef EMDEN_FIELD_ENUM
};
#define EMDEN_FIELD_COUNT(T, name, init, flags, dataset, unit, doc) +1
inline constexpr std::size_t kFieldCount = 0 EMDEN_PARTICLE_FIELDS(EMDEN_FIELD_COUNT);
#undef EMDEN_FIELD_COUNT
static_assert(kFieldCount <= 64, "FieldSet holds 64 fields");

// The scalar type of a field's elements (a Vec3 is three Float64).
enum class ElementType : unsigned char { Float64, Int32, Int64, UInt64 };
template <class T> constexpr ElementType element_type() {
  static_assert(std::is_same_v<T, Vec3> || std::is_same_v<T, double> || std::is_same_v<T, int> ||
                    std::is_same_v<T, std::int64_t> || std::is_same_v<T, std::uint64_t>,
                "a particle field is Vec3, double, int, int64 or uint64");
  if constexpr (std::is_same_v<T, Vec3> || std::is_same_v<T, double>) return ElementType::Float64;
  else if constexpr (std::is_same_v<T, int>) return ElementType::Int32;
  else if constexpr (std::is_same_v<T, std::int64_t>) return ElementType::Int64;
  else return ElementType::UInt64;
}

// What the files and the exchanges need to know of one field.
struct FieldInfo {
  Field id;
  const char* name;     // C++ member name (restart dataset name)
  unsigned flags;       // FieldFlag bits
  const char* dataset;  // GADGET-style PartType0 dataset name ("" if not in snapshots)
  FieldUnit unit;
  const char* description;
  int components;       // 3 for Vec3, else 1
  ElementType element;
  constexpr bool has(unsigned flag) const { return (flags & flag) != 0; }
};

template <class T> constexpr int field_components() { return std::is_same_v<T, Vec3> ? 3 : 1; }

inline constexpr FieldInfo kFields[] = {
#define EMDEN_FIELD_INFO(T, name, init, flags, dataset, unit, doc) \
  {Field::name, #name, flags, dataset, unit, doc, field_components<T>(), element_type<T>()},
    EMDEN_PARTICLE_FIELDS(EMDEN_FIELD_INFO)
#undef EMDEN_FIELD_INFO
};
constexpr const FieldInfo& field_info(Field f) { return kFields[static_cast<unsigned>(f)]; }

// A set of fields (bit k: the k-th field of the list).
class FieldSet {
 public:
  constexpr FieldSet() = default;
  constexpr FieldSet(std::initializer_list<Field> fields) {
    for (Field f : fields) bits_ |= bit(f);
  }
  // Every field whose flags include `flag`.
  static constexpr FieldSet with(unsigned flag) {
    FieldSet s;
    for (const FieldInfo& f : kFields)
      if (f.has(flag)) s.bits_ |= bit(f.id);
    return s;
  }
  static constexpr FieldSet all() {
    FieldSet s;
    for (const FieldInfo& f : kFields) s.bits_ |= bit(f.id);
    return s;
  }
  constexpr bool contains(Field f) const { return (bits_ & bit(f)) != 0; }
  constexpr bool operator==(const FieldSet& o) const { return bits_ == o.bits_; }

 private:
  static constexpr std::uint64_t bit(Field f) { return std::uint64_t{1} << static_cast<unsigned>(f); }
  std::uint64_t bits_ = 0;
};

struct Particles {
#define EMDEN_DECLARE_FIELD(T, name, init, flags, dataset, unit, doc) std::vector<T> name;
  EMDEN_PARTICLE_FIELDS(EMDEN_DECLARE_FIELD)
#undef EMDEN_DECLARE_FIELD

  std::size_t size() const { return pos.size(); }

  // Every array to length n; new elements get the field's initial value.
  void resize(std::size_t n);

  // Reorder every array so that new index k holds old index order[k].
  void permute(const std::vector<std::size_t>& order);

  // Every field's element k from src's element from[k], where from[k] >= 0 (the others are
  // left as they are); this must already have from.size() elements.
  void copy_rows(const Particles& src, const std::vector<long long>& from);

  // Calls f(info, array) for every field, in the list's order.
  template <class F>
  void for_each_field(F&& f) {
#define EMDEN_VISIT_FIELD(T, name, init, flags, dataset, unit, doc) f(field_info(Field::name), name);
    EMDEN_PARTICLE_FIELDS(EMDEN_VISIT_FIELD)
#undef EMDEN_VISIT_FIELD
  }
  template <class F>
  void for_each_field(F&& f) const {
#define EMDEN_VISIT_FIELD(T, name, init, flags, dataset, unit, doc) f(field_info(Field::name), name);
    EMDEN_PARTICLE_FIELDS(EMDEN_VISIT_FIELD)
#undef EMDEN_VISIT_FIELD
  }
};

}  // namespace emden
