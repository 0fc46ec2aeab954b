// Sod (1978) shock tube in 3D: a periodic tube along x of length ic.tube_length with the
// left state for x < 0 and the right state for x > 0 (so a second interface sits at
// x = +-L/2), built from equal-mass particles: the right lattice is the left one scaled
// by (rho_left / rho_right)^(1/3).
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "ics/initial_conditions.hpp"
#include "ics/lattice.hpp"

namespace emden {

namespace {

struct SodLayout {
  double width = 0.0;                // tube width and depth (y, z)
  std::array<std::int64_t, 3> left{}, right{};  // lattice cells per axis in each half
  std::int64_t n_left = 0, n_right = 0;
};

// Cell counts of both halves for left spacing ds.  Left cells are cubes of the left
// lattice; the width (y, z) is a whole number of them near cross_section spacings and,
// with it, a whole number of right cells across.  The counts along x are then chosen so
// that, with one mass per particle, the right density matches rho_right as closely as
// possible.  Among the candidates the score weighs the density mismatch, the stretch of
// the cells along x (left and right) and the change of width from the one asked for.
SodLayout sod_layout(LatticeType type, double ds_left, double rho_ratio /* rho_R/rho_L */,
                     double half_length, std::int64_t cross_section) {
  const double b = lattice_points_per_cell(type);
  const double aL = lattice_cell_size(type, ds_left);
  const double aR = lattice_cell_size(type, ds_left / std::cbrt(rho_ratio));
  const std::int64_t nyL0 = std::max<std::int64_t>(1, std::llround(cross_section * ds_left / aL));
  const double ideal = half_length / aL;
  const std::int64_t x_first = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::floor(ideal)) - 2);
  const std::int64_t x_last = static_cast<std::int64_t>(std::ceil(ideal)) + 2;

  SodLayout out;
  double best = std::numeric_limits<double>::infinity();
  for (std::int64_t nyL = std::max<std::int64_t>(1, nyL0 - 2); nyL <= nyL0 + 2; ++nyL) {
    const double W = nyL * aL;
    const double across = W / aR;
    const std::int64_t y_first = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::floor(across)));
    const std::int64_t y_last = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(across)));
    for (std::int64_t nyR = y_first; nyR <= y_last; ++nyR) {
      for (std::int64_t nxL = x_first; nxL <= x_last; ++nxL) {
        const double nL = b * nxL * nyL * nyL;
        const double nR_ideal = nL * rho_ratio;
        const std::int64_t nxR = std::max<std::int64_t>(1, std::llround(nR_ideal / (b * nyR * nyR)));
        const double nR = b * nxR * nyR * nyR;
        const double density_error = std::abs(nR / nR_ideal - 1.0);
        const double stretch_left = std::abs((half_length / nxL) / aL - 1.0);
        const double stretch_right = std::abs((half_length / nxR) / (W / nyR) - 1.0);
        const double width_change = std::abs(static_cast<double>(nyL - nyL0)) / nyL0;
        const double score =
            density_error + 0.25 * (stretch_left + stretch_right) + 0.1 * width_change;
        if (score < best - 1e-12) {
          best = score;
          out.width = W;
          out.left = {nxL, nyL, nyL};
          out.right = {nxR, nyR, nyR};
          out.n_left = static_cast<std::int64_t>(nL);
          out.n_right = static_cast<std::int64_t>(nR);
        }
      }
    }
  }
  return out;
}

}  // namespace

InitialConditions make_sod(const Params& params) {
  const double L = params.get_double("ic.tube_length");
  const double half = 0.5 * L;
  const std::int64_t cs = params.get_int("ic.cross_section");
  const double rhoL = params.get_double("ic.rho_left"), rhoR = params.get_double("ic.rho_right");
  const double pL = params.get_double("ic.p_left"), pR = params.get_double("ic.p_right");
  const double vL = params.get_double("ic.v_left"), vR = params.get_double("ic.v_right");
  const LatticeType type = lattice_type_from_name(params.get_string("ic.lattice"));
  const auto seed = static_cast<std::uint64_t>(params.get_int("ic.seed"));
  const int glass_steps = static_cast<int>(params.get_int("ic.glass_steps"));
  const double ratio = rhoR / rhoL;

  double ds = params.get_double("ic.spacing");
  SodLayout lay;
  const std::int64_t n_target = params.get_int("ic.particles");
  if (n_target > 0) {
    // Ideal count: (L/2) (cs ds)^2 / ds^3 (1 + rho_R/rho_L), so N ~ 1/ds at a fixed
    // transverse cell count: a few linear corrections absorb the rounding.
    ds = half * static_cast<double>(cs * cs) * (1.0 + ratio) / static_cast<double>(n_target);
    double best_err = std::numeric_limits<double>::infinity(), best_ds = ds;
    for (int iter = 0; iter < 6; ++iter) {
      lay = sod_layout(type, ds, ratio, half, cs);
      const double n = static_cast<double>(lay.n_left + lay.n_right);
      const double err = std::abs(n / static_cast<double>(n_target) - 1.0);
      if (err < best_err) {
        best_err = err;
        best_ds = ds;
      }
      ds *= n / static_cast<double>(n_target);
    }
    ds = best_ds;
  }
  lay = sod_layout(type, ds, ratio, half, cs);
  if (lay.left[0] < 1 || lay.n_left + lay.n_right > 2000000000LL)
    params.fail(n_target > 0 ? "ic.particles" : "ic.spacing", "gives an unusable tube resolution");

  const double W = lay.width;
  InitialConditions ic;
  ic.box.periodic = true;
  ic.box.lo = Vec3{-half, -0.5 * W, -0.5 * W};
  ic.box.hi = Vec3{half, 0.5 * W, 0.5 * W};

  const auto left = lattice_in_box_cells(type, ic.box.lo, Vec3{0.0, 0.5 * W, 0.5 * W}, lay.left,
                                         seed, glass_steps);
  const auto right = lattice_in_box_cells(type, Vec3{0.0, -0.5 * W, -0.5 * W}, ic.box.hi, lay.right,
                                          seed + 1, glass_steps);

  const double m = rhoL * half * W * W / static_cast<double>(left.size());
  const double hfact = hfact_from_params(params);
  const double uL = u_from_pressure(params, pL, rhoL), uR = u_from_pressure(params, pR, rhoR);
  const double hL = initial_h_guess(m, rhoL, hfact), hR = initial_h_guess(m, rhoR, hfact);

  Particles& p = ic.particles;
  const std::size_t n = left.size() + right.size();
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool is_left = i < left.size();
    p.pos[i] = is_left ? left[i] : right[i - left.size()];
    p.vel[i] = Vec3{is_left ? vL : vR, 0.0, 0.0};
    p.mass[i] = m;
    p.u[i] = is_left ? uL : uR;
    p.h[i] = is_left ? hL : hR;
  }
  return ic;
}

}  // namespace emden
