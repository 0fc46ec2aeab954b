"""Sedov-Taylor point blast: compare an emden snapshot with the exact solution.

The exact solution is the self-similar spherical blast of energy E in a
uniform, cold medium of density rho0 (adiabatic index gamma).  With
lambda = r / R(t) and R = xi0 (E t^2 / rho0)^(1/5), the flow is
  u = (r/t) U(lambda),  rho = rho0 G(lambda),  p = rho0 (r/t)^2 P(lambda).
U, G, P obey three autonomous ODEs in ln(lambda) (mass, momentum, entropy
conservation); they are integrated numerically (scipy solve_ivp) inward from
the strong-shock Rankine-Hugoniot values at lambda = 1.  xi0 follows from
the energy integral 1 = 4 pi xi0^5 Int_0^1 lambda^4 (G U^2/2 + P/(gamma-1)) dlambda
(xi0 = 1.15167 for gamma = 5/3), it is computed, not assumed.

The SPH shock radius is the radius of the peak of the binned radial density
profile (mass-weighted mean of the particles' SPH densities in spherical
shells around the blast centre), refined by a parabola through the peak
bin and its neighbours.  The blast centre is the centre of the periodic box
(Header BoxMin/BoxMax if present, else [0, BoxSize)^3); for an open boundary
the centre of mass; or --centre x,y,z.

Prints (machine-greppable): xi0, time, shock_radius_exact, shock_radius,
shock_radius_rel_error, and diagnostics (peak densities, alternative radii,
total energy of the particles).  Writes a PNG of the radial density, radial
velocity and pressure profiles against the exact solution.

Exit status: 0 ok; 1 --max-radius-error exceeded; 2 bad input.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402


class SedovSolution:
    """Exact spherical Sedov-Taylor solution for a given gamma (uniform medium)."""

    ALPHA = 0.4  # R ~ t^(2/5)

    def __init__(self, gamma=5.0 / 3.0, n_table=3000):
        """Integrate the similarity ODEs for this gamma.

        Dependent functions U, G, Q = P/G of s = ln(lambda) satisfy (mass,
        momentum, entropy; primes are d/ds, alpha = 2/5)
          (U - alpha) (ln G)' + 3U + U' = 0
          (U - alpha) U' + U(U - 1) + Q (2 + (ln P)') = 0
          (U - alpha) ((ln P)' - gamma (ln G)') + 2 (U - 1) = 0.
        Towards the centre U -> Uc = alpha/gamma, a saddle point in s, so the
        integration runs in w = ln(U - Uc) instead (stable), from the shock
        to U - Uc = 1e-7 (U1 - Uc); inside that radius the exact central
        power laws G ~ lambda^k, P ~ lambda^-2, U = Uc take over.
        """
        from scipy.integrate import solve_ivp
        from scipy.interpolate import CubicSpline
        gamma = float(gamma)
        if not 1.0 < gamma <= 3.0:
            raise ValueError("Sedov solution implemented for 1 < gamma <= 3, got %g" % gamma)
        self.gamma = gamma
        a = self.ALPHA
        # strong-shock jump conditions at lambda = 1 (shock speed a R / t)
        U1 = 2.0 * a / (gamma + 1.0)
        G1 = (gamma + 1.0) / (gamma - 1.0)
        P1 = 2.0 * a * a / (gamma + 1.0)
        Uc = a / gamma
        self._Uc = Uc

        def rhs(w, y):
            s, lnG, lnQ, _ = y
            d = np.exp(w)              # U - Uc
            U = Uc + d
            W = U - a
            Q = np.exp(lnQ)
            # U' = N / D; 2(1 - alpha) - 3 gamma U = -3 gamma d exactly (alpha = 2/5)
            N = -W * U * (U - 1.0) + 3.0 * gamma * Q * d
            D = W * W - gamma * Q
            ds_dw = d * D / N
            gs = -(3.0 * U + N / D) / W
            ps = gamma * gs - 2.0 * (U - 1.0) / W
            lam5 = np.exp(5.0 * s)
            dI = lam5 * np.exp(lnG) * (0.5 * U * U + Q / (gamma - 1.0))
            return [ds_dw, gs * ds_dw, (ps - gs) * ds_dw, dI * ds_dw]

        w0 = np.log(U1 - Uc)
        w1 = w0 + np.log(1e-7)
        sol = solve_ivp(rhs, (w0, w1), [0.0, np.log(G1), np.log(P1 / G1), 0.0],
                        method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
        if not sol.success:
            raise RuntimeError("Sedov similarity ODEs failed for gamma = %g: %s"
                               % (gamma, sol.message))
        w = np.linspace(w1, w0, n_table)           # s increases with w
        y = sol.sol(w)
        s_tab = y[0]
        if not np.all(np.diff(s_tab) > 0):
            raise RuntimeError("Sedov solution: lambda(U) not monotonic for gamma = %g" % gamma)
        s_tab[-1] = 0.0
        self.s_min = s_tab[0]
        self._U = CubicSpline(s_tab, np.exp(w))    # U - Uc
        self._lnG = CubicSpline(s_tab, y[1])
        self._lnP = CubicSpline(s_tab, y[1] + y[2])
        # central power laws: (ln G)' = 3 Uc / (alpha - Uc) = 3 / (gamma - 1), (ln P)' = -2
        self._kG = 3.0 * Uc / (a - Uc)
        lam_e = np.exp(self.s_min)
        G_e, P_e = np.exp(y[1, 0]), np.exp(y[1, 0] + y[2, 0])
        tail = lam_e ** 5 * (0.5 * G_e * Uc * Uc / (5.0 + self._kG)
                             + P_e / (3.0 * (gamma - 1.0)))
        self.energy_integral = -sol.sol(w1)[3] + tail   # Int_0^1 lambda^4 (...) dlambda
        self.xi0 = (4.0 * np.pi * self.energy_integral) ** (-0.2)

    def shock_radius(self, t, energy=1.0, rho0=1.0):
        return self.xi0 * (energy * t * t / rho0) ** 0.2

    def shape_log(self, lam):
        """U, ln G, ln(lambda^2 P) at lambda in [0, 1] (finite at lambda = 0)."""
        lam = np.asarray(lam, dtype=np.float64)
        with np.errstate(divide="ignore"):
            s = np.log(np.clip(lam, 0.0, 1.0))
        inner = s < self.s_min
        sc = np.maximum(s, self.s_min)
        U = self._Uc + self._U(sc)
        lnG = self._lnG(sc)
        lnl2P = self._lnP(sc) + 2.0 * sc
        if np.any(inner):
            U[inner] = self._Uc
            lnG[inner] = lnG[inner] + self._kG * np.maximum(s[inner] - self.s_min, -1e300)
        return U, lnG, lnl2P

    def shape(self, lam):
        """U, G, P at lambda in (0, 1] (dimensionless similarity functions)."""
        lam = np.asarray(lam, dtype=np.float64)
        U, lnG, lnl2P = self.shape_log(lam)
        with np.errstate(divide="ignore", over="ignore"):
            return U, np.exp(lnG), np.exp(lnl2P - 2.0 * np.log(lam))

    def profile(self, r, t, energy=1.0, rho0=1.0):
        """rho, v_r, p at radii r >= 0 and time t > 0 (rho0, 0, 0 outside the shock)."""
        r = np.asarray(r, dtype=np.float64)
        R = self.shock_radius(t, energy, rho0)
        lam = r / R
        inside = lam <= 1.0
        rho = np.full(r.shape, float(rho0))
        v = np.zeros(r.shape)
        p = np.zeros(r.shape)
        if np.any(inside):
            U, lnG, lnl2P = self.shape_log(lam[inside])
            rho[inside] = rho0 * np.exp(lnG)
            v[inside] = r[inside] / t * U
            p[inside] = rho0 * (R / t) ** 2 * np.exp(lnl2P)
        return rho, v, p

    def mass_check(self):
        """3 Int_0^1 G lambda^2 dlambda, which must be 1 (swept-up mass)."""
        from scipy.integrate import quad
        val, _ = quad(lambda x: np.exp(self.shape_log(np.array([x]))[1][0]) * x * x, 0.0, 1.0,
                      limit=200, epsabs=1e-13, epsrel=1e-11)
        return 3.0 * val


def parse_centre(text):
    if text == "auto":
        return None
    try:
        c = np.array([float(v) for v in text.replace(" ", "").split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError("--centre takes 'auto' or x,y,z, got %r" % text)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise argparse.ArgumentTypeError("--centre takes 'auto' or x,y,z, got %r" % text)
    return c


def binned_profile(r, mass, values, edges):
    """Mass-weighted mean of values in radial bins; also mass per bin."""
    idx = np.digitize(r, edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    nb = len(edges) - 1
    msum = np.bincount(idx[ok], weights=mass[ok], minlength=nb)
    vsum = np.bincount(idx[ok], weights=(mass * values)[ok], minlength=nb)
    count = np.bincount(idx[ok], minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(msum > 0, vsum / msum, np.nan)
    return mean, msum, count


def peak_radius(centres, values):
    """Radius of the maximum of a binned profile, refined by a parabola."""
    v = np.where(np.isfinite(values), values, -np.inf)
    k = int(np.argmax(v))
    if not np.isfinite(v[k]):
        return np.nan, k
    rk = centres[k]
    if 0 < k < len(v) - 1 and np.isfinite(v[k - 1]) and np.isfinite(v[k + 1]):
        y0, y1, y2 = v[k - 1], v[k], v[k + 1]
        den = y0 - 2.0 * y1 + y2
        if den < 0:
            shift = 0.5 * (y0 - y2) / den
            shift = max(-0.5, min(0.5, shift))
            rk = rk + shift * (centres[k + 1] - centres[k])
    return float(rk), k


def main(argv):
    p = es.ArgParser(prog="sedov.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshot", help="emden snapshot (HDF5)")
    p.add_argument("--out", help="PNG to write (default <snapshot>_sedov.png)")
    p.add_argument("--energy", type=es.positive_float, default=1.0, help="blast energy E (1)")
    p.add_argument("--rho0", type=es.positive_float, default=1.0,
                   help="ambient density (1)")
    p.add_argument("--gamma", type=es.parse_number, default=None,
                   help="adiabatic index (default: Parameters eos.gamma, else 5/3)")
    p.add_argument("--centre", "--center", type=parse_centre, default=None,
                   help="blast centre: 'auto' (box centre; centre of mass for an open "
                        "boundary) or x,y,z")
    p.add_argument("--bins", type=int, default=0,
                   help="radial bins (default: 2 N^(1/3), within 30..300)")
    p.add_argument("--max-radius-error", type=es.nonneg_float, default=None,
                   help="exit 1 if |shock_radius/shock_radius_exact - 1| exceeds this")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)

    snap = es.read_snapshot(a.snapshot)
    for key in ("rho", "pressure"):
        if key not in snap:
            raise es.AnalysisError("snapshot %s: PartType0 lacks %s" % (
                a.snapshot, {"rho": "Density", "pressure": "Pressure"}[key]))
    gamma = a.gamma if a.gamma is not None else es.gamma_of(snap, 5.0 / 3.0)
    if not gamma > 1:
        raise es.AnalysisError("gamma must exceed 1, got %g" % gamma)
    t = snap["time"]
    if not t > 0:
        raise es.AnalysisError("snapshot %s: Time = %g; the Sedov solution needs t > 0"
                               % (a.snapshot, t))
    periodic, lo, hi = snap["box"]
    if a.centre is not None:
        centre, how = a.centre, "given"
    elif periodic:
        centre, how = 0.5 * (lo + hi), "box centre"
    else:
        centre = np.average(snap["pos"], axis=0, weights=snap["mass"])
        how = "centre of mass (open boundary)"
    d = es.separation(snap["pos"], centre, snap["box"])
    r = np.sqrt((d ** 2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        vr = np.where(r > 0, (snap["vel"] * d).sum(axis=1) / np.where(r > 0, r, 1.0), 0.0)

    sol = SedovSolution(gamma)
    R_exact = sol.shock_radius(t, a.energy, a.rho0)
    es.report("gamma", gamma)
    es.report("xi0", sol.xi0)
    es.report("time", t)
    es.report("centre", centre, how)
    es.report("particles", snap["n"])

    rmax = 0.5 * float(np.min(hi - lo)) if periodic else float(r.max())
    if R_exact >= rmax:
        print("warning: exact shock radius %g beyond the largest complete shell %g"
              % (R_exact, rmax))
    nb = a.bins if a.bins > 0 else int(np.clip(2 * round(snap["n"] ** (1 / 3)), 30, 300))
    edges = np.linspace(0.0, rmax, nb + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    rho_bin, msum, count = binned_profile(r, snap["mass"], snap["rho"], edges)
    rho_bin[count < 3] = np.nan   # too few particles for a meaningful mean
    R_sph, kpk = peak_radius(centres, rho_bin)
    shell_vol = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    shell_rho = np.where(count >= 20, msum / shell_vol, np.nan)  # noisy for few particles
    R_shell, _ = peak_radius(centres, shell_rho)
    R_particle = float(r[np.argmax(snap["rho"])])
    if not np.isfinite(R_sph):
        raise es.AnalysisError("snapshot %s: no radial bin holds particles" % a.snapshot)
    rel = abs(R_sph / R_exact - 1.0)
    es.report("radial_bins", nb)
    es.report("bin_width", edges[1] - edges[0])
    es.report("shock_radius_exact", R_exact)
    es.report("shock_radius", R_sph, "peak of the mass-weighted mean SPH density in shells")
    es.report("shock_radius_rel_error", rel)
    es.report("shock_radius_shell_density", R_shell, "peak of shell mass / shell volume")
    es.report("shock_radius_densest_particle", R_particle)
    es.report("peak_density", rho_bin[kpk])
    rho_peak_exact = a.rho0 * (gamma + 1.0) / (gamma - 1.0)
    es.report("peak_density_exact", rho_peak_exact, "rho0 (gamma+1)/(gamma-1), at the shock")
    es.report("peak_density_ratio", rho_bin[kpk] / rho_peak_exact,
              "binned SPH peak / similarity peak (SPH spreads the jump over ~2 h)")
    e_tot = float(np.sum(snap["mass"] * (0.5 * (snap["vel"] ** 2).sum(axis=1) + snap["u"])))
    es.report("energy_particles", e_tot, "sum m (v^2/2 + u)")

    if not a.no_plot:
        pyplot = es.plt()
        fig, axes = pyplot.subplots(1, 3, figsize=(15, 4.6))
        rr = np.linspace(0.0, rmax, 2000)
        rho_e, v_e, p_e = sol.profile(rr, t, a.energy, a.rho0)
        sel = np.arange(snap["n"])
        if snap["n"] > 30000:
            sel = np.random.default_rng(0).choice(snap["n"], 30000, replace=False)
        vr_bin, _, _ = binned_profile(r, snap["mass"], vr, edges)
        p_bin, _, _ = binned_profile(r, snap["mass"], snap["pressure"], edges)
        panels = [("density", snap["rho"], rho_bin, rho_e), ("radial velocity", vr, vr_bin, v_e),
                  ("pressure", snap["pressure"], p_bin, p_e)]
        for ax, (label, q, qb, qe) in zip(axes, panels):
            ax.plot(r[sel], q[sel], ".", ms=1, color="0.6", label="particles", rasterized=True)
            ax.plot(centres, qb, "o", ms=3, color="C0", label="binned (mass-weighted)")
            ax.plot(rr, qe, "-", color="C3", lw=1.2, label="exact Sedov-Taylor")
            ax.axvline(R_sph, color="C0", ls=":", lw=0.8, label="SPH shock radius")
            ax.axvline(R_exact, color="C3", ls=":", lw=0.8, label="exact shock radius")
            ax.set_xlabel("r")
            ax.set_ylabel(label)
            ax.set_xlim(0, rmax)
            ax.legend(fontsize=7.5, loc="upper left")
        fig.suptitle("Sedov-Taylor t = %.4g: peak density %.3g against %.3g of the similarity "
                     "solution (%.0f%%); shock radius %.4f against %.4f (rel. error %.3g)"
                     % (t, rho_bin[kpk], rho_peak_exact, 100 * rho_bin[kpk] / rho_peak_exact,
                        R_sph, R_exact, rel), fontsize=10)
        fig.tight_layout()
        es.save_figure(fig, a.out or es.default_png(a.snapshot, "sedov"))

    bounds = es.Bounds()
    bounds.check("shock_radius_rel_error", rel, a.max_radius_error)
    return bounds.exit_status()


if __name__ == "__main__":
    es.main_wrapper(main)
