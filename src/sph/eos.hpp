// Equations of state as small pure functions of (rho, u).
//   ideal       P = (gamma - 1) rho u                 (u evolved)
//   isothermal  P = c_s^2 rho                         (u not evolved)
//   polytropic  P = K rho^gamma                       (u not evolved)
//   barotropic  P = c_s^2 rho [1 + (rho/rho_crit)^(gamma_hi - 1)]
//               isothermal below rho_crit, P ~ rho^gamma_hi above (e.g. Bate et al. 2003)
//
// For the equations of state that do not evolve u, u(rho) is the integral
//   u(rho) = int P(rho')/rho'^2 drho'
// so that du/dt = (P/rho^2) drho/dt is exactly the SPH pdV work and sum_i m_i u_i is the
// thermodynamic term whose sum with E_kin and E_pot is conserved (E_therm in energy.txt):
//   isothermal  u = c_s^2 ln(rho / rho_ref)
//   polytropic  u = K rho^(gamma-1) / (gamma-1)          (= P / ((gamma-1) rho))
//   barotropic  u = c_s^2 [ln(rho / rho_ref) + ((rho/rho_crit)^(gamma_hi-1) - 1) / (gamma_hi-1)]
//               (-> c_s^2 [ln(rho/rho_ref) + ln(rho/rho_crit)] for gamma_hi -> 1)
// The integration constant is fixed by rho_ref = 1 code density unit (u = 0 there for the
// isothermal gas): only changes of E_therm are physical, and u may be negative.
#pragma once

#include <cmath>
#include <string>

#include "util/params.hpp"

namespace emden {

enum class EosType { Ideal, Isothermal, Polytropic, Barotropic };

struct EquationOfState {
  EosType type = EosType::Ideal;
  double gamma = 1.4, K = 1.0, cs_iso = 1.0, rho_crit = 1e300, gamma_hi = 1.4;

  static EquationOfState from_params(const Params& params);

  // Only the ideal gas integrates du/dt; the others fix P (and u) from rho.
  bool evolves_u() const { return type == EosType::Ideal; }

  double pressure(double rho, double u) const {
    switch (type) {
      case EosType::Ideal: return (gamma - 1.0) * rho * u;
      case EosType::Isothermal: return cs_iso * cs_iso * rho;
      case EosType::Polytropic: return K * std::pow(rho, gamma);
      case EosType::Barotropic:
        return cs_iso * cs_iso * rho * (1.0 + std::pow(rho / rho_crit, gamma_hi - 1.0));
    }
    return 0.0;
  }

  double sound_speed(double rho, double u) const {
    switch (type) {
      case EosType::Ideal: return std::sqrt(gamma * (gamma - 1.0) * std::max(u, 0.0));
      case EosType::Isothermal: return cs_iso;
      case EosType::Polytropic: return std::sqrt(gamma * K * std::pow(rho, gamma - 1.0));
      case EosType::Barotropic: {
        const double x = std::pow(rho / rho_crit, gamma_hi - 1.0);
        return cs_iso * std::sqrt(1.0 + gamma_hi * x);  // sqrt(dP/drho)
      }
    }
    return 0.0;
  }

  // Specific internal energy u(rho) = int P/rho^2 drho for the non-evolving equations of
  // state (see above; rho_ref = 1), so that E_therm is the energy-conserving thermodynamic
  // term; the ideal gas returns u unchanged.
  double internal_energy(double rho, double u) const {
    switch (type) {
      case EosType::Ideal: return u;
      case EosType::Isothermal: return cs_iso * cs_iso * std::log(rho);
      case EosType::Polytropic: return K * std::pow(rho, gamma - 1.0) / (gamma - 1.0);
      case EosType::Barotropic: {
        const double g1 = gamma_hi - 1.0;
        const double hi = std::abs(g1) > 1e-12 ? std::expm1(g1 * std::log(rho / rho_crit)) / g1
                                               : std::log(rho / rho_crit);
        return cs_iso * cs_iso * (std::log(rho) + hi);
      }
    }
    return u;
  }
};

}  // namespace emden
