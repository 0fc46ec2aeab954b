"""Turbulent self-gravitating cloud (params/turbulent_cloud.toml): the checks that mean
something for it.

A barotropic (isothermal below rho_crit) gas gains and loses no heat of its own, and its
E_tot(0) is near 0 (E_kin = |E_pot| by construction), so "max |dE_tot| / |E_tot(0)|"
measures nothing.  Instead, from the run's snapshots (RUN_DIR/snapshot_NNNN.hdf5):

1. virial ratio E_kin / |E_pot| against time (E_kin in the centre-of-mass frame,
   E_pot = 1/2 sum m Potential); at t = 0 it must equal ic.virial_ratio
   (|ratio / ic.virial_ratio - 1| <= --max-virial-error, 0.05);
2. the velocity power spectrum at t = 0: the mass-weighted velocity deposited (cloud in
   cell) on a --grid^3 mesh over the cube [-R, R]^3 in which the field was generated,
   P(k) = <|v_k|^2> in shells, and its log-log slope over 2 <= k L / 2 pi <= grid / 4
   (default grid: the multiple of 8, 16 to 64, at or above (6 N / pi)^(1/3), about one
   cell per particle inside the sphere: a finer mesh is mostly empty cells, whose
   discreteness noise flattens the spectrum, -3.37 instead of -3.62 at N = 2000)
   against the imposed -ic.turb_slope (|difference| <= --max-slope-error, 0.6: particle
   noise and the sphere's window flatten and steepen it at the two ends);
3. the rms Mach number v_rms / c_s against time (c_s^2 = mass-weighted P / rho, the
   isothermal sound speed below rho_crit);
4. the mass-weighted density PDF, dM/d log10(rho / rho_0), at t = 0, half-way and at the
   end (log axes), rho_0 the mean density of the initial sphere.
Writes RUN_DIR/cloud.png (4 panels), prints name = value lines and a VERDICT line.

Exit status: 0 PASS; 1 a bound exceeded; 2 bad input.
"""

import argparse
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402


def cic_velocity(pos, vel, mass, lo, L, n):
    """Mass-weighted CIC velocity (n^3 x 3) on a periodic mesh of side L from corner lo."""
    x = (pos - lo) / L * n - 0.5
    i0 = np.floor(x).astype(np.int64)
    f = x - i0
    msum = np.zeros(n ** 3)
    psum = np.zeros((3, n ** 3))
    for dx in (0, 1):
        wx = f[:, 0] if dx else 1 - f[:, 0]
        for dy in (0, 1):
            wy = f[:, 1] if dy else 1 - f[:, 1]
            for dz in (0, 1):
                wz = f[:, 2] if dz else 1 - f[:, 2]
                w = wx * wy * wz * mass
                idx = (((i0[:, 0] + dx) % n) * n + (i0[:, 1] + dy) % n) * n + (i0[:, 2] + dz) % n
                msum += np.bincount(idx, weights=w, minlength=n ** 3)
                for c in range(3):
                    psum[c] += np.bincount(idx, weights=w * vel[:, c], minlength=n ** 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(msum > 0, psum / np.where(msum > 0, msum, 1), 0.0)
    return v.reshape(3, n, n, n)


def power_spectrum(v, n):
    """Shell-averaged P(k) = <|v_k|^2> of a (3, n, n, n) field; k in units of 2 pi / L."""
    vk = np.fft.fftn(v, axes=(1, 2, 3))
    p = (np.abs(vk) ** 2).sum(axis=0)
    k1 = np.fft.fftfreq(n) * n
    kk = np.sqrt(k1[:, None, None] ** 2 + k1[None, :, None] ** 2 + k1[None, None, :] ** 2)
    kbin = np.rint(kk).astype(int).ravel()
    tot = np.bincount(kbin, weights=p.ravel())
    cnt = np.bincount(kbin)
    k = np.arange(len(tot))
    ok = (cnt > 0) & (k > 0) & (k <= n // 2)
    return k[ok].astype(float), tot[ok] / cnt[ok]


def quantities(snap):
    m = snap["mass"]
    vcom = np.average(snap["vel"], axis=0, weights=m)
    v2 = ((snap["vel"] - vcom) ** 2).sum(axis=1)
    ekin = 0.5 * float(np.sum(m * v2))
    epot = 0.5 * float(np.sum(m * snap["pot"])) if "pot" in snap else np.nan
    cs2 = float(np.sum(m * snap["pressure"] / snap["rho"]) / np.sum(m))
    vrms = np.sqrt(float(np.sum(m * v2) / np.sum(m)))
    return ekin, epot, vrms / np.sqrt(cs2)


def main(argv):
    p = es.ArgParser(prog="cloud.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="run folder with snapshot_NNNN.hdf5")
    p.add_argument("--grid", type=int, default=0,
                   help="power-spectrum mesh cells per side (0: from N, about one cell per particle)")
    p.add_argument("--max-virial-error", type=es.nonneg_float, default=0.05,
                   help="bound on |E_kin/|E_pot| / ic.virial_ratio - 1| at t = 0 (0.05)")
    p.add_argument("--max-slope-error", type=es.nonneg_float, default=0.6,
                   help="bound on |measured slope + ic.turb_slope| at t = 0 (0.6)")
    p.add_argument("--out", help="PNG (default RUN_DIR/cloud.png)")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)
    if a.grid != 0 and a.grid < 8:
        p.error("--grid must be at least 8")
    paths = sorted(glob.glob(os.path.join(a.run_dir, "snapshot_*.hdf5")))
    if not paths:
        raise es.AnalysisError("%s: no snapshot_NNNN.hdf5 files" % a.run_dir)
    snaps = [es.read_snapshot(path, fields=("rho", "pressure", "pot")) for path in paths]
    s0 = snaps[0]
    for key, name in (("rho", "Density"), ("pressure", "Pressure"), ("pot", "Potential")):
        if key not in s0:
            raise es.AnalysisError("snapshot %s: PartType0 lacks %s" % (paths[0], name))
    R = float(es.param(s0, "ic.radius", 1.0))
    slope_imposed = float(es.param(s0, "ic.turb_slope", 4.0))
    q_target = float(es.param(s0, "ic.virial_ratio", 1.0))
    rho0 = float(s0["mass"].sum()) / (4.0 / 3.0 * np.pi * R ** 3)

    t = np.array([s["time"] for s in snaps])
    vals = np.array([quantities(s) for s in snaps])
    ratio = vals[:, 0] / np.abs(vals[:, 1])
    mach = vals[:, 2]
    if a.grid == 0:
        a.grid = int(min(64, max(16, 8 * np.ceil((6.0 * s0["n"] / np.pi) ** (1.0 / 3.0) / 8.0))))
    com0 = np.average(s0["pos"], axis=0, weights=s0["mass"])
    v = cic_velocity(s0["pos"] - com0, s0["vel"], s0["mass"], -R, 2.0 * R, a.grid)
    k, pk = power_spectrum(v, a.grid)
    fit = (k >= 2) & (k <= a.grid // 4)
    slope = float(np.polyfit(np.log(k[fit]), np.log(pk[fit]), 1)[0])

    es.report("particles", s0["n"])
    es.report("snapshots", len(snaps))
    es.report("time_end", t[-1])
    es.report("virial_ratio_t0", ratio[0], "E_kin / |E_pot|; ic.virial_ratio = %g" % q_target)
    es.report("virial_ratio_end", ratio[-1])
    es.report("mach_rms_t0", mach[0])
    es.report("mach_rms_end", mach[-1])
    es.report("power_slope_t0", slope, "fit over 2 <= k <= %d; imposed %g" % (a.grid // 4, -slope_imposed))
    es.report("power_slope_imposed", -slope_imposed)
    rho_max = [float(s["rho"].max()) / rho0 for s in snaps]
    es.report("max_density_contrast_end", rho_max[-1], "max rho / rho_0")

    if not a.no_plot:
        pyplot = es.plt()
        fig, ax = pyplot.subplots(2, 2, figsize=(11, 8.5))
        ax[0][0].plot(t, ratio, "o-", ms=3, label="E_kin / |E_pot| (SPH)")
        ax[0][0].axhline(q_target, color="C3", ls="--", label="ic.virial_ratio = %g" % q_target)
        ax[0][0].set_xlabel("time")
        ax[0][0].set_ylabel("virial ratio")
        ax[0][0].legend(fontsize=8)
        ax[0][1].loglog(k, pk, "o", ms=3, label="P(k) at t = 0 (CIC, %d^3)" % a.grid)
        kf = k[fit]
        amp = np.exp(np.mean(np.log(pk[fit]) + slope_imposed * np.log(kf)))
        ax[0][1].loglog(kf, amp * kf ** -slope_imposed, "C3--", label="imposed k^-%g" % slope_imposed)
        c = np.polyfit(np.log(kf), np.log(pk[fit]), 1)
        ax[0][1].loglog(kf, np.exp(np.polyval(c, np.log(kf))), "k:", label="fit: slope %.2f" % slope)
        ax[0][1].set_xlabel("k L / 2 pi")
        ax[0][1].set_ylabel("velocity power P(k)")
        ax[0][1].legend(fontsize=8)
        ax[1][0].plot(t, mach, "o-", ms=3, label="rms Mach number v_rms / c_s")
        ax[1][0].set_xlabel("time")
        ax[1][0].set_ylabel("Mach number")
        ax[1][0].legend(fontsize=8)
        picks = sorted({0, len(snaps) // 2, len(snaps) - 1})
        lall = np.concatenate([np.log10(snaps[j]["rho"] / rho0) for j in picks])
        edges = np.linspace(lall.min(), lall.max() + 1e-9, 41)
        for j in picks:
            s = snaps[j]
            lr = np.log10(s["rho"] / rho0)
            h, e = np.histogram(lr, bins=edges, weights=s["mass"] / s["mass"].sum())
            w = e[1] - e[0]
            ax[1][1].step(0.5 * (e[1:] + e[:-1]), h / w, where="mid", label="t = %.3g" % s["time"])
        ax[1][1].set_yscale("log")
        ax[1][1].set_xlabel("log10(rho / rho_0)")
        ax[1][1].set_ylabel("dM / d log10 rho  (fraction of M)")
        ax[1][1].legend(fontsize=8)
        fig.suptitle("Turbulent cloud, N = %d: virial ratio, velocity spectrum, Mach number, "
                     "density PDF" % s0["n"], fontsize=11)
        fig.tight_layout()
        es.save_figure(fig, a.out or os.path.join(a.run_dir, "cloud.png"))

    bounds = es.Bounds()
    e_vir = abs(ratio[0] / q_target - 1.0)
    e_slope = abs(slope + slope_imposed)
    ok1 = bounds.check("virial_ratio_error_t0", e_vir, a.max_virial_error)
    ok2 = bounds.check("power_slope_error_t0", e_slope, a.max_slope_error)
    print("VERDICT: %s: virial ratio at t = 0 %.4g (target %g, bound %.2g); velocity spectrum "
          "slope %.3g (imposed %g, bound +-%.2g); rms Mach %.3g -> %.3g; max rho/rho_0 %.3g at t = %.3g"
          % ("PASS" if ok1 and ok2 else "FAIL", ratio[0], q_target, a.max_virial_error, slope,
             -slope_imposed, a.max_slope_error, mach[0], mach[-1], rho_max[-1], t[-1]), flush=True)
    return bounds.exit_status()


if __name__ == "__main__":
    es.main_wrapper(main)
