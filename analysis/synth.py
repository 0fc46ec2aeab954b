"""Synthetic emden snapshots and energy files for testing the analysis scripts.

Writes files in the layout of SPEC.md ("Snapshot layout (HDF5)"), with the
fields set from the exact solutions the analysis scripts compare against, so
that a correct analysis reports errors of ~0:

  synth.py sod SNAPSHOT [--time 0.2] [--n 4000] [--noise 0]
      periodic tube [-0.6, 0.6) x [0, 0.2)^2 (BoxMin/BoxMax) carrying the exact
      Sod solution, particle IDs shuffled
  synth.py sedov SNAPSHOT [--radius 0.3] [--n-side 24] [--gamma 5/3]
      periodic unit box, lattice particles carrying the Sedov-Taylor solution
  synth.py uniform SNAPSHOT [--n-side 16] [--box 1]
      periodic box of uniform density, particle order shuffled
  synth.py polytrope SNAPSHOT [--n 1.5] [--particles 4000] [--mass 1] [--radius 1]
                              [--offset 0.1,-0.2,0.3] [--cgs]
      open boundary, n-polytrope sampled from Lane-Emden (with Potential)
  synth.py energy ENERGY_TXT [--drift 1e-4] [--zero-total]
      an energy.txt with a given relative drift of E_tot
  synth.py evrard RUN_DIR [--string-gamma]
      energy.txt and snapshot_000{0,1,2}.hdf5 at t = 0, 0.4, 0.8
  synth.py all DIR
      every file tests/validation/py_selftest.sh needs, in one process

Every file is written to a temporary name and renamed, as emden does.
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402

KERNEL = "cubic"
SUPPORT = 2.0  # support radius / h of the cubic spline
ETA = 1.2


def _s(text):
    """A fixed-length ASCII string attribute, as emden (the HDF5 C API) writes them."""
    return np.bytes_(text)


def write_snapshot(path, pos, vel, mass, u, rho, pressure, time, box_size=0.0,
                   hsml=None, acc=None, pot=None, grav_acc=None, params=None,
                   units=None, ids=None, extra_header=None, box_min=None, box_max=None):
    """Write one snapshot in SPEC's layout (all datasets float64, IDs uint64).

    Mirrors src/io/layout.cpp: uint32 particle counts, fixed-length string
    attributes, Kernel/KernelSupportRatio, BoxMin/BoxMax for a periodic box
    (box_min defaults to 0, box_max to box_min + box_size), Units with
    UnitTime_in_s and UnitEnergy_in_cgs.
    params values are written as given (numbers, or strings holding TOML
    literals / plain strings).
    """
    import h5py
    n = len(mass)
    pos = np.asarray(pos, dtype=np.float64).reshape(n, 3)
    if hsml is None:
        hsml = SUPPORT * ETA * (np.asarray(mass) / np.asarray(rho)) ** (1.0 / 3.0)
    if acc is None:
        acc = np.zeros((n, 3))
    if ids is None:
        ids = np.arange(1, n + 1, dtype=np.uint64)
    units = dict(units or {"UnitLength_in_cm": 1.0, "UnitMass_in_g": 1.0,
                           "UnitVelocity_in_cm_per_s": 1.0})
    vunit = units["UnitVelocity_in_cm_per_s"]
    units.setdefault("UnitTime_in_s", units["UnitLength_in_cm"] / vunit)
    units.setdefault("UnitEnergy_in_cgs", units["UnitMass_in_g"] * vunit ** 2)
    tmp = path + ".tmp"
    with h5py.File(tmp, "w") as f:
        hd = f.create_group("Header")
        npart = np.zeros(6, dtype=np.uint32)
        npart[0] = n
        hd.attrs["NumPart_ThisFile"] = npart
        hd.attrs["NumPart_Total"] = npart
        hd.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint32)
        hd.attrs["MassTable"] = np.zeros(6, dtype=np.float64)
        hd.attrs["Time"] = np.float64(time)
        hd.attrs["Redshift"] = np.float64(0.0)
        hd.attrs["BoxSize"] = np.float64(box_size)
        hd.attrs["NumFilesPerSnapshot"] = np.int32(1)
        hd.attrs["Dimension"] = np.int32(3)
        hd.attrs["Omega0"] = np.float64(0.0)
        hd.attrs["OmegaLambda"] = np.float64(0.0)
        hd.attrs["HubbleParam"] = np.float64(1.0)
        hd.attrs["Flag_DoublePrecision"] = np.int32(1)
        hd.attrs["Kernel"] = _s(KERNEL)
        hd.attrs["KernelSupportRatio"] = np.float64(SUPPORT)
        if box_size > 0:
            lo = np.zeros(3) if box_min is None else np.asarray(box_min, dtype=np.float64)
            hd.attrs["BoxMin"] = lo
            hd.attrs["BoxMax"] = lo + box_size if box_max is None else \
                np.asarray(box_max, dtype=np.float64)
        for k, v in (extra_header or {}).items():
            hd.attrs[k] = v
        ug = f.create_group("Units")
        for k, v in units.items():
            ug.attrs[k] = np.float64(v)
        pg = f.create_group("Parameters")
        for k, v in (params or {}).items():
            pg.attrs[k] = _s(v) if isinstance(v, str) else v
        cg = f.create_group("Code")
        cg.attrs["Version"] = _s("synthetic")
        cg.attrs["GitRevision"] = _s("none")
        cg.attrs["Compiler"] = _s("python")
        cg.attrs["BuildFlags"] = _s("")
        g = f.create_group("PartType0")

        def put(name, data, what, unit):
            d = g.create_dataset(name, data=data)
            d.attrs["Description"] = _s(what)
            d.attrs["Units"] = _s(unit)

        put("Coordinates", pos, "position", "code length")
        put("Velocities", np.asarray(vel, dtype=np.float64).reshape(n, 3), "velocity",
            "code velocity")
        put("Masses", np.asarray(mass, dtype=np.float64), "mass", "code mass")
        put("ParticleIDs", np.asarray(ids, dtype=np.uint64), "unique id", "none")
        put("InternalEnergy", np.asarray(u, dtype=np.float64), "specific internal energy",
            "code velocity^2")
        put("Density", np.asarray(rho, dtype=np.float64), "SPH density",
            "code mass / code length^3")
        put("SmoothingLength", np.asarray(hsml, dtype=np.float64),
            "kernel support radius", "code length")
        put("Pressure", np.asarray(pressure, dtype=np.float64), "pressure",
            "code mass / code length / code time^2")
        put("Acceleration", np.asarray(acc, dtype=np.float64).reshape(n, 3),
            "total acceleration", "code length / code time^2")
        if pot is not None:
            put("Potential", np.asarray(pot, dtype=np.float64), "specific potential",
                "code velocity^2")
        if grav_acc is not None:
            put("GravityAcceleration", np.asarray(grav_acc, dtype=np.float64).reshape(n, 3),
                "gravitational acceleration", "code length / code time^2")
    os.replace(tmp, path)


def make_sod(path, time=0.2, n=4000, noise=0.0, seed=1):
    """Particles in the periodic tube [-0.6, 0.6) x [0, 0.2)^2 carrying the exact Sod
    solution (interface at x = 0); IDs shuffled."""
    from riemann import exact_riemann
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.6, 0.6, n)
    pos = np.column_stack([x, rng.uniform(0, 0.2, n), rng.uniform(0, 0.2, n)])
    rho, vx, p, e = exact_riemann(x, time, 1.0, 0.0, 1.0, 0.125, 0.0, 0.1, 1.4)
    if noise:
        rho = rho * (1.0 + noise * rng.standard_normal(n))
    vel = np.column_stack([vx, np.zeros(n), np.zeros(n)])
    mass = np.full(n, np.mean(rho) * 1.2 * 0.2 * 0.2 / n)
    ids = rng.permutation(n).astype(np.uint64) + 1
    write_snapshot(path, pos, vel, mass, e, rho, p, time, box_size=1.2,
                   box_min=(-0.6, 0.0, 0.0), box_max=(0.6, 0.2, 0.2), ids=ids,
                   params={"ic.generator": "sod", "eos.gamma": 1.4, "time.end": 0.2,
                           "gravity.enabled": np.int32(0), "sph.kernel": "cubic"})


def make_sedov(path, radius=0.3, n_side=24, gamma=5.0 / 3.0, energy=1.0, rho0=1.0):
    from sedov import SedovSolution
    sol = SedovSolution(gamma)
    t = np.sqrt((radius / sol.xi0) ** 5 * rho0 / energy)
    g = (np.arange(n_side) + 0.5) / n_side
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    d = pos - 0.5
    r0 = np.sqrt((d ** 2).sum(axis=1))
    # move particles radially so that the enclosed mass follows the exact profile
    rg = np.linspace(0.0, radius, 20001)
    rho_g, _, _ = sol.profile(rg, t, energy, rho0)
    shell = 4.0 * np.pi * rg ** 2 * rho_g
    m_g = np.concatenate([[0.0], np.cumsum(0.5 * (shell[1:] + shell[:-1]) * np.diff(rg))])
    m_g *= (4.0 / 3.0 * np.pi * rho0 * radius ** 3) / m_g[-1]
    m_g = np.maximum.accumulate(m_g + 1e-300 * np.arange(rg.size))
    r = r0.copy()
    inside = r0 < radius
    r[inside] = np.interp(4.0 / 3.0 * np.pi * rho0 * r0[inside] ** 3, m_g, rg)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = d * np.where(r0 > 0, r / np.where(r0 > 0, r0, 1.0), 0.0)[:, None]
    pos = 0.5 + d
    rho, vr, p = sol.profile(r, t, energy, rho0)
    n = len(r)
    rhat = d / np.maximum(r, 1e-300)[:, None]
    vel = vr[:, None] * rhat
    p_floor = 1e-6
    p = np.maximum(p, p_floor)
    u = p / ((gamma - 1.0) * rho)
    mass = np.full(n, rho0 / n)
    write_snapshot(path, pos, vel, mass, u, rho, p, t, box_size=1.0,
                   params={"ic.generator": "sedov", "eos.gamma": gamma,
                           "ic.blast_energy": energy, "ic.rho": rho0})
    return t


def make_uniform(path, n_side=16, box=1.0, seed=2, units=None):
    rng = np.random.default_rng(seed)
    g = (np.arange(n_side) + 0.5) / n_side * box
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    n = len(pos)
    perm = rng.permutation(n)
    pos = pos[perm]
    ids = (perm + 1).astype(np.uint64)
    rho = np.full(n, 1.0) * (1.0 + 1e-3 * rng.standard_normal(n))
    mass = np.full(n, box ** 3 / n)
    u = np.full(n, 1.5)
    p = (2.0 / 3.0) * rho * u
    write_snapshot(path, pos, np.zeros((n, 3)), mass, u, rho, p, 0.0, box_size=box,
                   ids=ids, units=units,
                   params={"ic.generator": '"file"', "eos.gamma": "1.6666666666666667",
                           "gravity.enabled": "false"})


def make_polytrope(path, n_index=1.5, particles=4000, mass=1.0, radius=1.0,
                   offset=(0.1, -0.2, 0.3), seed=3, units=None, time=0.0):
    from polytrope import Polytrope
    rng = np.random.default_rng(seed)
    star = Polytrope(n_index, mass, radius)
    # inverse-CDF sampling of the enclosed mass
    q = (np.arange(particles) + rng.uniform(0, 1, particles)) / particles
    r = star.radius_of_mass(q * mass)
    cth = rng.uniform(-1, 1, particles)
    phi = rng.uniform(0, 2 * np.pi, particles)
    sth = np.sqrt(1 - cth ** 2)
    d = np.column_stack([r * sth * np.cos(phi), r * sth * np.sin(phi), r * cth])
    d -= d.mean(axis=0)
    r = np.sqrt((d ** 2).sum(axis=1))
    pos = d + np.asarray(offset)
    rho = np.maximum(star.density(r), 1e-3 * star.rho_c)
    p = star.K * rho ** (1.0 + 1.0 / n_index)
    gamma = 1.0 + 1.0 / n_index
    u = p / ((gamma - 1.0) * rho)
    m = np.full(particles, mass / particles)
    pot = star.potential(r)
    write_snapshot(path, pos, np.zeros((particles, 3)), m, u, rho, p, time, box_size=0.0,
                   pot=pot, grav_acc=np.zeros((particles, 3)), units=units,
                   params={"ic.generator": "polytrope", "eos.gamma": gamma,
                           "gravity.enabled": np.int32(1), "gravity.softening": 0.0,
                           "ic.polytrope_index": n_index})


def make_energy(path, drift=1e-4, zero_total=False, rows=50):
    t = np.linspace(0.0, 1.0, rows)
    ekin = 0.1 * t
    etherm = 1.0 - 0.05 * t
    epot = -0.05 * t - (1.0 if zero_total else 0.0)
    etot = ekin + etherm + epot
    scale = abs(etot[0]) if etot[0] != 0 else (abs(ekin[0]) + abs(etherm[0]) + abs(epot[0]))
    etot = etot + drift * scale * t
    cols = [t, np.arange(rows), np.full(rows, t[1]), ekin, etherm, epot, etot] + \
        [np.zeros(rows)] * 6
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("# time step dt E_kin E_therm E_pot E_tot px py pz Lx Ly Lz\n")
        for row in zip(*cols):
            fh.write(" ".join("%.17g" % v for v in row) + "\n")
    os.replace(tmp, path)


def make_evrard(run_dir, string_gamma=True):
    os.makedirs(run_dir, exist_ok=True)
    make_energy(os.path.join(run_dir, "energy.txt"), drift=2e-3)
    rng = np.random.default_rng(4)
    n = 3000
    gamma = 5.0 / 3.0
    for i, t in enumerate((0.0, 0.4, 0.8)):
        r = rng.uniform(0, 1, n) ** 0.5 * (1 - 0.3 * t)   # rho ~ 1/r
        cth = rng.uniform(-1, 1, n)
        phi = rng.uniform(0, 2 * np.pi, n)
        sth = np.sqrt(1 - cth ** 2)
        pos = np.column_stack([r * sth * np.cos(phi), r * sth * np.sin(phi), r * cth])
        rho = 1.0 / (2 * np.pi * np.maximum(r, 0.01))
        u = np.full(n, 0.05 * (1 + t))
        p = (gamma - 1.0) * rho * u
        vel = -0.5 * t * pos
        # TOML-literal strings (as the SPEC allows) or emden's typed values
        prm = ({"ic.generator": '"evrard"', "eos.gamma": repr(gamma), "gravity.enabled": "true"}
               if string_gamma else
               {"ic.generator": "evrard", "eos.gamma": gamma, "gravity.enabled": np.int32(1)})
        write_snapshot(os.path.join(run_dir, "snapshot_%04d.hdf5" % i), pos, vel,
                       np.full(n, 1.0 / n), u, rho, p, t, pot=-1.0 / np.maximum(r, 0.05),
                       params=prm)


def solar_units():
    """R_sun, M_sun and the time unit that makes G = 1 (emden's default units)."""
    L, M, G = 6.957e10, 1.98841e33, 6.6743e-8
    t_unit = np.sqrt(L ** 3 / (G * M))
    return {"UnitLength_in_cm": L, "UnitMass_in_g": M, "UnitVelocity_in_cm_per_s": L / t_unit,
            "UnitTime_in_s": t_unit}


def make_all(out_dir):
    """The set of files tests/validation/py_selftest.sh uses, in one process."""
    os.makedirs(out_dir, exist_ok=True)
    j = lambda name: os.path.join(out_dir, name)  # noqa: E731
    make_sod(j("sod.hdf5"))
    make_sod(j("sod_noisy.hdf5"), noise=0.05)
    t = make_sedov(j("sedov.hdf5"), radius=0.3, n_side=24)
    es.report("sedov_time", t)
    make_uniform(j("box.hdf5"), n_side=10)
    make_polytrope(j("poly.hdf5"), particles=3000)
    make_polytrope(j("star.hdf5"), particles=1000, units=solar_units())
    make_energy(j("energy.txt"), drift=1e-4)
    make_energy(j("zero.txt"), drift=1e-3, zero_total=True)
    make_evrard(j("evrard"), string_gamma=True)
    make_evrard(j("evrard_typed"), string_gamma=False)


def main(argv):
    p = es.ArgParser(prog="synth.py", description=__doc__,
                     formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    p.add_argument("kind", choices=["sod", "sedov", "uniform", "polytrope", "energy", "evrard",
                                    "all"])
    p.add_argument("out")
    p.add_argument("--time", type=float, default=0.2)
    p.add_argument("--n", type=float, default=None, help="sod: particles; polytrope: index")
    p.add_argument("--noise", type=float, default=0.0)
    p.add_argument("--radius", type=float, default=None)
    p.add_argument("--n-side", type=int, default=None)
    p.add_argument("--gamma", type=es.parse_number, default=5.0 / 3.0)
    p.add_argument("--box", type=float, default=1.0)
    p.add_argument("--particles", type=int, default=4000)
    p.add_argument("--mass", type=float, default=1.0)
    p.add_argument("--offset", default="0.1,-0.2,0.3")
    p.add_argument("--cgs", "--solar", action="store_true",
                   help="solar units (R_sun, M_sun, G=1) instead of unit cgs units")
    p.add_argument("--drift", type=float, default=1e-4)
    p.add_argument("--zero-total", action="store_true")
    p.add_argument("--string-gamma", action="store_true")
    a = p.parse_args(argv)
    units = solar_units() if a.cgs else None
    if a.kind == "sod":
        make_sod(a.out, a.time, int(a.n or 4000), a.noise)
    elif a.kind == "sedov":
        t = make_sedov(a.out, a.radius or 0.3, a.n_side or 24, a.gamma)
        es.report("time", t)
    elif a.kind == "uniform":
        make_uniform(a.out, a.n_side or 16, a.box, units=units)
    elif a.kind == "polytrope":
        off = [float(v) for v in a.offset.split(",")]
        make_polytrope(a.out, a.n or 1.5, a.particles, a.mass, a.radius or 1.0, off,
                       units=units)
    elif a.kind == "energy":
        make_energy(a.out, a.drift, a.zero_total)
    elif a.kind == "evrard":
        make_evrard(a.out, a.string_gamma)
    elif a.kind == "all":
        make_all(a.out)
    return 0


if __name__ == "__main__":
    es.main_wrapper(main)
