// Gas particles stored as a structure of arrays: one contiguous array per field, so
// each loop streams only the fields it touches and the arrays can be reordered along
// a space-filling curve for cache locality.
//
// EMDEN_PARTICLE_FIELDS is the one list of fields (as SPH-EXA's field registry): the
// struct members, resize(), permute(), the restart files (src/io/snapshot.cpp) and, later,
// MPI packing all iterate over it, so a new field is one line here.
//   X(type, name, value of a new element, description)
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "util/vec3.hpp"

namespace emden {

#define EMDEN_PARTICLE_FIELDS(X)                                                               \
  /* --- primary state (what initial conditions and restarts must provide) --- */              \
  X(Vec3, pos, Vec3(), "position")                                                             \
  X(Vec3, vel, Vec3(), "velocity")                                                             \
  X(double, mass, 0.0, "mass")                                                                 \
  X(double, u, 0.0, "specific internal energy")                                                \
  X(std::uint64_t, id, 0, "unique particle ID (survives reordering)")                          \
  X(double, h, 0.0, "smoothing length (kernel scale h, support = zeta h)")                     \
  X(double, alpha, 0.0, "artificial-viscosity coefficient (time-dependent switch)")            \
  /* --- derived each step --- */                                                             \
  X(double, rho, 0.0, "SPH density")                                                           \
  X(double, omega, 1.0, "grad-h term Omega_i = 1 - dh/drho sum_j m_j dW/dh")                   \
  X(double, pressure, 0.0, "pressure from the equation of state")                              \
  X(double, cs, 0.0, "sound speed")                                                            \
  X(double, divv, 0.0, "velocity divergence")                                                  \
  X(double, curlv, 0.0, "|curl v|")                                                            \
  X(double, ddivv_dt, 0.0, "time derivative of div v (Cullen & Dehnen switch)")                \
  X(double, vsig_max, 0.0, "maximum signal speed over neighbours")                             \
  X(double, zeta, 0.0, "gravity grad-h term (Price & Monaghan 2007, eq. 34)")                  \
  X(int, nneigh, 0, "number of neighbours within the support radius")                          \
  X(Vec3, acc, Vec3(), "total acceleration (hydro + gravity)")                                 \
  X(Vec3, acc_grav, Vec3(), "gravitational part of acc")                                       \
  X(double, dudt, 0.0, "du/dt")                                                                \
  X(double, dalpha_dt, 0.0, "d alpha/dt (Morris & Monaghan switch)")                           \
  X(double, potential, 0.0, "specific gravitational potential")                                \
  /* --- block time steps (time.individual_steps; src/integrate/block_steps.hpp) --- */       \
  X(Vec3, vel_half, Vec3(), "velocity after the opening half kick of the particle's step")     \
  X(double, u_half, 0.0, "u after the opening half kick of the particle's step")              \
  X(std::int64_t, ti_begin, 0, "integer time at which the particle's step began")             \
  X(std::int64_t, ti_end, 0, "integer time at which the particle's step ends")                \
  X(int, time_bin, 0, "the particle's step is 2^time_bin ticks of the integer time line")     \
  X(double, dt_allowed, 0.0, "longest step allowed by the criteria and the limiter (code time)") \
  X(std::uint64_t, tree_key, 0, "Morton key at the last tree build (restarts rebuild the tree)")

struct Particles {
#define EMDEN_DECLARE_FIELD(T, name, init, doc) std::vector<T> name;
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

  // Calls f(name, array) for every field, in the list's order.
  template <class F>
  void for_each_field(F&& f) {
#define EMDEN_VISIT_FIELD(T, name, init, doc) f(#name, name);
    EMDEN_PARTICLE_FIELDS(EMDEN_VISIT_FIELD)
#undef EMDEN_VISIT_FIELD
  }
  template <class F>
  void for_each_field(F&& f) const {
#define EMDEN_VISIT_FIELD(T, name, init, doc) f(#name, name);
    EMDEN_PARTICLE_FIELDS(EMDEN_VISIT_FIELD)
#undef EMDEN_VISIT_FIELD
  }
};

}  // namespace emden
