"""Polytropic star: compare an emden snapshot with the Lane-Emden solution.

Integrates the Lane-Emden equation theta'' + (2/xi) theta' + theta^n = 0
(scipy solve_ivp from a series start near xi = 0 up to the first zero xi1),
scales it to total mass M and radius R with G = 1 (or --G):
  a = R / xi1,  rho_c = M / (4 pi a^3 omega_n),  omega_n = -xi1^2 theta'(xi1),
  K = 4 pi G a^2 rho_c^(1 - 1/n) / (n + 1),  rho = rho_c theta^n,  P = K rho^(1+1/n),
and compares the particles (positions taken relative to their centre of mass)
with it.

Prints (machine-greppable):
  centre_of_mass (x y z), xi1, omega_n, rho_c, K,
  density_error = mass-weighted mean of |rho_sph / rho_LE(r) - 1| over the
                  particles within --radius-fraction R (default 0.9 R), or inside
                  the radius enclosing --mass-fraction of the mass
  pressure_error (the same for the pressure),
  virial_ratio  = (2 E_kin + 3 sum m P/rho) / |E_pot|, E_pot = 0.5 sum m Potential
                  (only if the snapshot has Potential; E_kin in the centre-of-mass
                  frame); 1 in equilibrium.
Writes a PNG of density (log axis), rho / rho_LE - 1, pressure (log axis) and radial
velocity against radius, each with its legend.

The Lane-Emden star is the right answer only for a star in equilibrium
(params/polytrope_equilibrium.toml) or at t = 0.  For a collapse run (Parameters
ic.energy_factor != 1) at t > 0 the script says so and the figure is labelled as the
initial profile; compare a collapse with the 1D solution instead: analysis/collapse.py.

Exit status: 0 ok; 1 --max-density-error exceeded; 2 bad input.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402


class Polytrope:
    """Lane-Emden polytrope of index 0 < n < 5 scaled to mass M, radius R."""

    def __init__(self, n=1.5, mass=1.0, radius=1.0, G=1.0, n_table=4000):
        from scipy.integrate import solve_ivp
        n = float(n)
        if not 0.0 < n < 5.0:
            raise ValueError("polytropic index must satisfy 0 < n < 5, got %g" % n)
        self.n, self.M, self.R, self.G = n, float(mass), float(radius), float(G)
        xi0 = 1e-3
        th0 = 1.0 - xi0 ** 2 / 6.0 + n * xi0 ** 4 / 120.0
        dth0 = -xi0 / 3.0 + n * xi0 ** 3 / 30.0

        def rhs(xi, y):
            return [y[1], -max(y[0], 0.0) ** n - 2.0 * y[1] / xi]

        def surface(xi, y):
            return y[0]
        surface.terminal = True
        surface.direction = -1
        sol = solve_ivp(rhs, (xi0, 50.0), [th0, dth0], method="DOP853", rtol=1e-12,
                        atol=1e-14, events=surface, dense_output=True)
        if sol.status != 1 or len(sol.t_events[0]) == 0:
            raise RuntimeError("Lane-Emden integration found no surface for n = %g" % n)
        self.xi1 = float(sol.t_events[0][0])
        self.dtheta1 = float(sol.y_events[0][0][1])
        self.omega = -self.xi1 ** 2 * self.dtheta1
        self.a = self.R / self.xi1
        self.rho_c = self.M / (4.0 * np.pi * self.a ** 3 * self.omega)
        self.K = 4.0 * np.pi * self.G * self.a ** 2 * self.rho_c ** (1.0 - 1.0 / n) / (n + 1.0)
        xi = np.concatenate([[0.0], np.linspace(xi0, self.xi1, n_table)])
        y = sol.sol(xi[1:])
        self._xi = xi
        self._theta = np.concatenate([[1.0], np.maximum(y[0], 0.0)])
        self._theta[-1] = 0.0
        mfrac = np.concatenate([[0.0], -xi[1:] ** 2 * y[1]]) / self.omega
        mfrac[-1] = 1.0
        self._mfrac = np.maximum.accumulate(mfrac)

    def theta(self, r):
        xi = np.asarray(r, dtype=np.float64) / self.a
        return np.interp(xi, self._xi, self._theta, right=0.0)

    def density(self, r):
        return self.rho_c * self.theta(r) ** self.n

    def pressure(self, r):
        return self.K * self.density(r) ** (1.0 + 1.0 / self.n)

    def enclosed_mass(self, r):
        xi = np.asarray(r, dtype=np.float64) / self.a
        return self.M * np.interp(xi, self._xi, self._mfrac, right=1.0)

    def radius_of_mass(self, m):
        """Radius enclosing mass m (inverse of enclosed_mass)."""
        q = np.clip(np.asarray(m, dtype=np.float64) / self.M, 0.0, 1.0)
        return self.a * np.interp(q, self._mfrac, self._xi)

    def potential(self, r):
        """Gravitational potential; inside, -GM/R - 4 pi G a^2 rho_c theta (hydrostatic)."""
        r = np.asarray(r, dtype=np.float64)
        inside = -self.G * self.M / self.R - 4.0 * np.pi * self.G * self.a ** 2 * self.rho_c \
            * self.theta(r)
        with np.errstate(divide="ignore"):
            outside = -self.G * self.M / np.maximum(r, 1e-300)
        return np.where(r < self.R, inside, outside)

    def potential_energy(self):
        return -3.0 / (5.0 - self.n) * self.G * self.M ** 2 / self.R


def main(argv):
    p = es.ArgParser(prog="polytrope.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshot", help="emden snapshot (HDF5)")
    p.add_argument("--n", type=es.positive_float, default=1.5, help="polytropic index (1.5)")
    p.add_argument("--mass", type=es.positive_float, default=1.0, help="total mass M (1)")
    p.add_argument("--radius", type=es.positive_float, default=1.0, help="radius R (1)")
    p.add_argument("--G", type=es.positive_float, default=1.0,
                   help="gravitational constant in code units (1)")
    p.add_argument("--out", help="PNG to write (default <snapshot>_polytrope.png)")
    p.add_argument("--radius-fraction", type=es.positive_float, default=0.9,
                   help="density_error over the particles within this fraction of R (0.9)")
    p.add_argument("--mass-fraction", type=es.positive_float, default=None,
                   help="instead: over the radius enclosing this fraction of the mass")
    p.add_argument("--max-density-error", type=es.nonneg_float, default=None,
                   help="exit 1 if density_error exceeds this")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)
    if a.mass_fraction is not None and not 0 < a.mass_fraction <= 1:
        p.error("--mass-fraction must lie in (0, 1]")
    if not a.n < 5:
        p.error("--n must be below 5 (finite radius)")

    snap = es.read_snapshot(a.snapshot)
    for key, name in (("rho", "Density"), ("pressure", "Pressure")):
        if key not in snap:
            raise es.AnalysisError("snapshot %s: PartType0 lacks %s" % (a.snapshot, name))
    star = Polytrope(a.n, a.mass, a.radius, a.G)
    m = snap["mass"]
    mtot = float(m.sum())
    com = np.average(snap["pos"], axis=0, weights=m)
    vcom = np.average(snap["vel"], axis=0, weights=m)
    d = snap["pos"] - com
    r = np.sqrt((d ** 2).sum(axis=1))
    v = snap["vel"] - vcom
    with np.errstate(invalid="ignore", divide="ignore"):
        vr = np.where(r > 0, (v * d).sum(axis=1) / np.where(r > 0, r, 1.0), 0.0)

    order = np.argsort(r)
    if a.mass_fraction is not None:
        cm = np.cumsum(m[order])
        k = int(np.searchsorted(cm, a.mass_fraction * mtot * (1 - 1e-12)))
        r_frac = float(r[order][min(k, len(r) - 1)])
        region = "inside %g of the mass" % a.mass_fraction
    else:
        r_frac = a.radius_fraction * a.radius
        region = "within %g R" % a.radius_fraction
    inner = r <= r_frac
    rho_le = star.density(r)
    # a collapse run starts with u (so P) multiplied by ic.energy_factor
    p_fac = float(es.param(snap, "ic.energy_factor", 1.0) or 1.0)
    p_le = p_fac * star.pressure(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        drho = np.abs(snap["rho"] / rho_le - 1.0)
        dp = np.abs(snap["pressure"] / p_le - 1.0)
    density_error = float(np.sum(m[inner] * drho[inner]) / np.sum(m[inner]))
    pressure_error = float(np.sum(m[inner] * dp[inner]) / np.sum(m[inner]))

    efac = float(es.param(snap, "ic.energy_factor", 1.0) or 1.0)
    collapse = efac != 1.0 and snap["time"] > 0
    if collapse:
        print("note: a collapse run (ic.energy_factor = %g) at t = %g: the Lane-Emden star is its "
              "initial state, not the answer now; density_error measures how far it has moved "
              "from it.  Compare with the 1D solution: analysis/collapse.py RUN_DIR"
              % (efac, snap["time"]), flush=True)
    es.report("time", snap["time"])
    es.report("particles", snap["n"])
    es.report("total_mass", mtot)
    es.report("centre_of_mass", com)
    es.report("centre_of_mass_velocity", vcom)
    es.report("n", a.n)
    es.report("xi1", star.xi1)
    es.report("omega_n", star.omega)
    es.report("rho_c", star.rho_c)
    es.report("K", star.K)
    es.report("error_radius", r_frac, region)
    es.report("mass_inside", float(m[inner].sum()))
    es.report("particles_inside", int(inner.sum()))
    es.report("density_error", density_error)
    es.report("pressure_error", pressure_error)
    es.report("rho_sph_central", float(np.median(snap["rho"][order[:max(8, len(r) // 200)]])),
              "median of the innermost 0.5%")
    if "pot" in snap:
        e_kin = 0.5 * float(np.sum(m * (v ** 2).sum(axis=1)))
        thermal = 3.0 * float(np.sum(m * snap["pressure"] / snap["rho"]))
        e_pot = 0.5 * float(np.sum(m * snap["pot"]))
        es.report("E_kin", e_kin)
        es.report("E_pot", e_pot)
        es.report("E_pot_lane_emden", star.potential_energy(),
                  "-3/(5-n) G M^2/R of the Lane-Emden star" + (" (t = 0 only)" if collapse else ""))
        es.report("virial_ratio", (2.0 * e_kin + thermal) / abs(e_pot) if e_pot != 0 else np.nan,
                  "(2 E_kin + 3 sum m P/rho) / |E_pot|")
    else:
        print("virial_ratio: omitted (the snapshot has no Potential)")

    if not a.no_plot:
        pyplot = es.plt()
        fig, axes = pyplot.subplots(1, 4, figsize=(19, 4.6))
        rr = np.linspace(0.0, a.radius, 1000)
        sel = np.arange(snap["n"])
        if snap["n"] > 40000:
            sel = np.random.default_rng(0).choice(snap["n"], 40000, replace=False)
        le_label = "Lane-Emden n = %g%s" % (a.n, " (t = 0 state)" if collapse else "")
        with np.errstate(divide="ignore", invalid="ignore"):
            resid = snap["rho"] / rho_le - 1.0
        panels = [("density", snap["rho"], star.density(rr), True),
                  ("rho / rho_LE - 1", resid, np.zeros_like(rr), False),
                  ("pressure", snap["pressure"], p_fac * star.pressure(rr), True),
                  ("radial velocity", vr, np.zeros_like(rr), False)]
        xmax = max(a.radius, float(np.percentile(r, 99.5))) * 1.05
        for ax, (label, q, qe, logy) in zip(axes, panels):
            ax.plot(r[sel], q[sel], ".", ms=1.5, color="C0", label="SPH particles",
                    rasterized=True)
            ax.plot(rr, qe, "-", color="C3", lw=1.2, label=le_label)
            ax.axvline(r_frac, color="0.6", ls=":", lw=0.8, label="error region (%s)" % region)
            ax.set_xlabel("r (from the centre of mass)")
            ax.set_ylabel(label)
            ax.set_xlim(0, xmax)
            if logy:
                ax.set_yscale("log")
                pos = q[sel][q[sel] > 0]
                if pos.size:
                    ax.set_ylim(max(pos.min(), q[sel].max() * 1e-5) * 0.5, q[sel].max() * 2)
            ax.legend(fontsize=7.5)
        inner_resid = resid[inner & np.isfinite(resid)]
        if inner_resid.size:
            lim = max(0.05, float(np.percentile(np.abs(inner_resid), 99)) * 1.3)
            axes[1].set_ylim(-lim, lim)
        if collapse:
            fig.suptitle("Collapse run at t = %.4g against its INITIAL Lane-Emden profile (not the "
                         "answer at this time; see analysis/collapse.py)" % snap["time"])
        else:
            fig.suptitle("Polytrope n = %g, t = %.4g: density error %.3g (%s)"
                         % (a.n, snap["time"], density_error, region))
        fig.tight_layout()
        es.save_figure(fig, a.out or es.default_png(a.snapshot, "polytrope"))

    bounds = es.Bounds()
    bounds.check("density_error", density_error, a.max_density_error)
    return bounds.exit_status()


if __name__ == "__main__":
    es.main_wrapper(main)
