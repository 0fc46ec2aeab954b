// SPH hydrodynamics with variable smoothing lengths (the "grad-h" formulation).
//
// Density and h are solved together, h = hfact (m/rho)^(1/3) (Springel & Hernquist 2002;
// Price & Monaghan 2007; Price 2012, JCP 231, 759, sec. 3.2), and the momentum and energy
// equations carry the Omega terms so that the discrete equations conserve momentum,
// angular momentum and energy exactly:
//   dv_i/dt = -sum_j m_j [ (P_i+q_i)/(Omega_i rho_i^2) grad_i W_ij(h_i)
//                         + (P_j+q_j)/(Omega_j rho_j^2) grad_i W_ij(h_j) ]
//   du_i/dt =  (P_i+q_i)/(Omega_i rho_i^2) sum_j m_j v_ij . grad_i W_ij(h_i)  + conduction
// Artificial viscosity in the signal-velocity form (Monaghan 1997), written per particle
// as in Phantom (Price et al. 2018, PASA 35, e031): q_i = -1/2 rho_i (alpha_i c_i + beta|w_ij|) w_ij
// for approaching pairs (w_ij = v_ij . rhat_ij < 0).  Artificial conductivity (Price 2008,
// JCP 227, 10040): du_i/dt += sum_j m_j alpha_u v_sig^u (u_i - u_j) Fbar_ij / rhobar_ij.
// With adaptive gravitational softening the extra grad-h gravity term of Price & Monaghan
// (2007, eq. 37) is added here:  -sum_j m_j/2 [zeta_i/Omega_i grad W(h_i) + zeta_j/Omega_j grad W(h_j)].
#pragma once

#include <cstdint>
#include <vector>

#include "sph/eos.hpp"
#include "sph/kernel.hpp"
#include "sph/particles.hpp"
#include "tree/octree.hpp"
#include "util/params.hpp"

namespace emden {

enum class ViscositySwitch { None, MorrisMonaghan, CullenDehnen };

struct HydroSettings {
  double hfact = 1.2;
  double h_tolerance = 1e-6;
  int h_max_iterations = 30;  // most evaluations of the h-rho solve per particle (>= 1)
  ViscositySwitch viscosity_switch = ViscositySwitch::CullenDehnen;
  double alpha = 1.0, alpha_min = 0.0, alpha_max = 1.0, beta = 2.0, decay = 0.1;
  bool balsara = false;
  bool conductivity = true;
  double alpha_u = 1.0;
  bool conductivity_pressure_signal = true;
  bool gravity_grad_h = false;  // adaptive softening: compute zeta and the correction force
  double G = 1.0;

  static HydroSettings from_params(const Params& params, const Kernel& kernel);
};

struct DensityStats {
  std::int64_t iterations = 0;  // total h iterations over particles
  std::int64_t bisections = 0;  // particles that needed the bisection fallback
  int max_iterations = 0;
  double mean_neighbours = 0;
  // Particles whose h-rho solve had not converged to h_tolerance after h_max_iterations
  // evaluations (they keep the last h tried), and the IDs of the first <= 5 of them in
  // particle order.  Hydro does not throw: the caller decides (Simulation: RunFailure).
  std::int64_t unconverged = 0;
  std::vector<std::uint64_t> unconverged_ids;
};

class Hydro {
 public:
  Hydro(const Kernel& kernel, const EquationOfState& eos, const HydroSettings& settings)
      : kernel_(kernel), eos_(eos), s_(settings) {}

  // Solves h and rho for every particle from the current h as first guess; fills rho, h,
  // omega, divv, curlv, ddivv_dt (from the previous divv over dt_prev), nneigh, zeta,
  // pressure and cs.  The tree must be built on p; it is refit with the new h.
  DensityStats density(Particles& p, Octree& tree, double dt_prev) const;

  // Total acceleration into acc = hydro + acc_grav (computed before, or zero) + the grad-h
  // gravity term, which is also added to acc_grav; du/dt into dudt, the maximum signal speed
  // over neighbours into vsig_max.
  void forces(Particles& p, const Octree& tree) const;

  // Time-dependent viscosity switch after density(): Cullen & Dehnen (2010) sets alpha
  // directly; Morris & Monaghan (1997) fills dalpha_dt for the integrator.
  void update_viscosity_switch(Particles& p, double dt) const;

  const HydroSettings& settings() const { return s_; }
  const Kernel& kernel() const { return kernel_; }
  const EquationOfState& eos() const { return eos_; }

 private:
  const Kernel& kernel_;
  const EquationOfState& eos_;
  HydroSettings s_;
};

}  // namespace emden
