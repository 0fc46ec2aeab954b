#!/usr/bin/python3
"""Independent 1D spherically symmetric Lagrangian hydrodynamics with self-gravity.

A test oracle for emden's 3D SPH Evrard collapse and polytrope collapse runs:
it computes the global energies E_kin, E_therm, E_pot, E_tot against time of
the same problem in spherical symmetry, and compares them with an emden
energy.txt.  Units G = 1, M = 1, R = 1 (change with --G, --mass, --radius).
Run it with Debian's /usr/bin/python3 (numpy, scipy).

Subcommands
-----------
  evrard     Evrard (1988) sphere: rho = M / (2 pi R^2 r) for r < R,
             u = --u0 (0.05) G M / R, at rest.
  polytrope  Lane-Emden polytrope of index --n (1.5), scaled to M and R, in
             equilibrium P = K rho^(1+1/n); gas with gamma, u = P/((gamma-1) rho),
             then u multiplied by --energy-factor (0.2) at t = 0.
  compare    compare an emden energy.txt with a reference written by the above.

Method
------
Staggered Lagrangian scheme (Richtmyer & Morton; Bowers & Wilson): N zones of
mass dm_j (equal masses by default) between interfaces r_0 = 0 < r_1 < ... <
r_N; interface velocities v_i; zone density rho_j = dm_j / (4 pi/3 (r_{j+1}^3 -
r_j^3)); specific internal energy u_j; ideal gas P = (gamma-1) rho u.  Nodes
carry the masses m_i = (dm_{i-1} + dm_i)/2 (outer node dm_{N-1}/2):

  m_i dv_i/dt = -A_i [(P+q)_i - (P+q)_{i-1}] - G M_i m_i / r_i^2,
  dm_j du_j/dt = -(P+q)_j [A_{j+1} v_{j+1} - A_j v_j],

with M_i the mass inside interface i, A_i = 4 pi r_i^2, (P+q)_N = 0 (free
surface), v_0 = 0 (centre).  q is the von Neumann-Richtmyer viscosity of a
compressing zone, q = (1 - psi) rho (C_Q dv^2 + C_L c_s |dv|), dv = v_{j+1} -
v_j < 0, with C_Q = --c-quad (2), C_L = --c-lin (0.25) and psi the Christensen
(1990) limiter of the zone velocity gradients (psi = 1 where v is linear in r,
so q does not heat smooth, e.g. homologous, compression; psi = 0 at shocks;
--no-q-limiter sets psi = 0).

Time integration: predictor-corrector (second order), in the compatible
(total-energy-conserving) form: the corrector uses the same time-centred
(P+q)* and areas A*_i = 4 pi/3 (r_i^2 + r_i r_i' + r_i'^2) in the momentum
and the energy updates, and the gravity -G M_i / (r_i^n r_i^{n+1}) (found by
a fixed-point iteration), so that over every step

  Delta E_kin = -Delta E_therm - Delta E_pot     (to round-off),

with E_kin = sum 1/2 m_i v_i^2, E_therm = sum dm_j u_j, and
E_pot = -sum_i G M_i m_i / r_i (the node form of -int G m(r) dm / r, whose
r-derivative is exactly the gravity above).  The time step is Courant limited
(--cfl) plus limits on the relative zone compression and the free fall per
step; it is cut to land on the output times (every --dt-out = 0.01).

Output: a text file with the header line "# time E_kin E_therm E_pot E_tot"
(then one "# ..." line of run parameters) and a row every --dt-out.  Prints
the energies at t = 0.5, 0.8, 3 (those reached), the t = 0 checks against the
exact E_pot (-2/3 G M^2/R for Evrard, -3/(5-n) G M^2/R for a polytrope) and
the maximum relative total energy error max |E_tot - E_tot(0)| / |E_tot(0)|.

With --profiles-out FILE the zone profiles (time m r rho u P v: enclosed mass, radius,
density, specific internal energy, pressure, velocity) at --profile-times go to FILE too.

Reference files (analysis/reference/, 4000 zones, defaults otherwise)
----------------------------------------------------------------------
  evrard_1d.txt               lagrangian1d.py evrard --zones 4000 --out ...
  polytrope_collapse_1d.txt   lagrangian1d.py polytrope --zones 4000 --out ...
  evrard_1d_profiles.txt      lagrangian1d.py evrard --zones 4000 --profiles-out ...
                              --profile-times 0,0.5,0.8,1,1.5,3 (every 4th zone)
  polytrope_collapse_1d_profiles.txt
                              lagrangian1d.py polytrope --zones 4000 --profiles-out ...
                              --profile-times 0,0.5,0.7,0.8,1,1.5,3 (every 4th zone)
Convergence is first order in the zone number (shocks, the centre): over all
t, max |E(4000) - E(2000)| / |E_pot(t)| = 1.5e-3 (Evrard) and 1.2e-3
(polytrope), half the 1000 -> 2000 differences, so the 4000-zone curves are
within about 0.15 % of |E_pot| of the converged ones; E_tot is conserved to
~3e-14 relative.

Examples
--------
  /usr/bin/python3 analysis/lagrangian1d.py evrard --zones 2000 --t-end 3 --out evrard_1d.txt
  /usr/bin/python3 analysis/lagrangian1d.py polytrope --n 1.5 --energy-factor 0.2 --out poly.txt
  /usr/bin/python3 analysis/lagrangian1d.py compare run/energy.txt \\
      analysis/reference/evrard_1d.txt --times 0.5,0.8,3 --max-rel 0.05

compare exit status: 0 ok; 1 a difference exceeds --max-rel; 2 bad input
(a file that cannot be read, a column missing, a time outside a file's range).
"""

import argparse
import math
import sys
import time as _time

import os

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402

FOUR_PI = 4.0 * math.pi
FOUR_PI_3 = FOUR_PI / 3.0


# ----------------------------------------------------------------------------
# initial conditions
# ----------------------------------------------------------------------------

def mass_grid(nz, mass):
    """Zone masses (equal) and enclosed masses at the interfaces."""
    dm = np.full(nz, mass / nz)
    menc = np.concatenate(([0.0], np.cumsum(dm)))
    menc[-1] = mass
    return dm, menc


def evrard_ic(nz, G, mass, radius, u0):
    """Evrard sphere: m(r) = M (r/R)^2, so the interface radii are exact."""
    dm, menc = mass_grid(nz, mass)
    r = radius * np.sqrt(menc / mass)
    u = np.full(nz, u0 * G * mass / radius)
    info = {"E_pot_exact": -2.0 / 3.0 * G * mass ** 2 / radius,
            "E_therm_exact": u0 * G * mass ** 2 / radius}
    return dm, menc, r, u, info


def lane_emden(n, xi0=1e-4, rtol=1e-12, atol=1e-14):
    """Solve theta'' + 2 theta'/xi + theta^n = 0, theta(0) = 1, theta'(0) = 0.

    Starts at xi0 from the series theta = 1 - xi^2/6 + n xi^4/120 - ...
    Returns (sol, xi1, dtheta1): the dense solution y = (theta, theta'), the
    first zero xi1 of theta and theta'(xi1).
    """
    from scipy.integrate import solve_ivp

    def series(x):
        th = 1.0 - x ** 2 / 6.0 + n * x ** 4 / 120.0 - n * (8.0 * n - 5.0) * x ** 6 / 15120.0
        dth = -x / 3.0 + n * x ** 3 / 30.0 - 6.0 * n * (8.0 * n - 5.0) * x ** 5 / 15120.0
        return th, dth

    def rhs(x, y):
        th = max(y[0], 0.0)
        return [y[1], -th ** n - 2.0 * y[1] / x]

    def surface(x, y):
        return y[0]
    surface.terminal = True
    surface.direction = -1

    th0, dth0 = series(xi0)
    sol = solve_ivp(rhs, (xi0, 50.0), [th0, dth0], method="DOP853", rtol=rtol,
                    atol=atol, events=surface, dense_output=True)
    if sol.status != 1 or len(sol.t_events[0]) == 0:
        raise RuntimeError("Lane-Emden: no surface found for n = %g (n must be < 5)" % n)
    xi1 = float(sol.t_events[0][0])
    dtheta1 = float(sol.y_events[0][0][1])

    def ev(x):
        x = np.asarray(x, dtype=np.float64)
        th, dth = series(x)
        inner = x < xi0
        xo = np.clip(x, xi0, xi1)
        y = sol.sol(xo)
        return np.where(inner, th, y[0]), np.where(inner, dth, y[1])
    return ev, xi1, dtheta1


def polytrope_ic(nz, G, mass, radius, n, gamma, efac):
    """Lane-Emden polytrope on equal-mass zones; u scaled by efac."""
    ev, xi1, dth1 = lane_emden(n)
    a = radius / xi1
    mu1 = -xi1 ** 2 * dth1                      # dimensionless total mass
    rho_c = mass / (FOUR_PI * a ** 3 * mu1)
    K = FOUR_PI * G * a ** 2 * rho_c ** (1.0 - 1.0 / n) / (n + 1.0)
    dm, menc = mass_grid(nz, mass)
    # interface radii: solve m(xi) = M_i by vectorised bisection on [0, xi1]
    target = menc[1:-1] / mass
    lo = np.zeros_like(target)
    hi = np.full_like(target, xi1)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        _, dth = ev(mid)
        m = -mid ** 2 * dth / mu1
        below = m < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    xi = np.concatenate(([0.0], 0.5 * (lo + hi), [xi1]))
    r = a * xi
    vol = FOUR_PI_3 * (r[1:] ** 3 - r[:-1] ** 3)
    rho = dm / vol                              # zone-mean density
    P = K * rho ** (1.0 + 1.0 / n)
    u = efac * P / ((gamma - 1.0) * rho)
    info = {"E_pot_exact": -3.0 / (5.0 - n) * G * mass ** 2 / radius,
            # virial theorem: int P dV = -E_pot / 3
            "E_therm_exact": efac * G * mass ** 2 / radius / ((5.0 - n) * (gamma - 1.0)),
            "xi1": xi1, "dtheta1": dth1, "rho_c": rho_c, "K": K}
    return dm, menc, r, u, info


# ----------------------------------------------------------------------------
# the solver
# ----------------------------------------------------------------------------

class Lagrangian1D:
    def __init__(self, dm, menc, r, u, gamma, G, cfl=0.4, c_quad=2.0, c_lin=0.25,
                 max_compress=0.05, n_grav_iter=3, limiter=True):
        self.N = len(dm)
        self.dm = dm.astype(np.float64)
        self.mnode = np.empty(self.N + 1)
        self.mnode[0] = 0.5 * dm[0]
        self.mnode[1:-1] = 0.5 * (dm[:-1] + dm[1:])
        self.mnode[-1] = 0.5 * dm[-1]
        self.GM = G * menc[1:]                  # G M_i, nodes 1..N
        self.m1 = self.mnode[1:]                # masses of the moving nodes
        self.r = r.astype(np.float64).copy()
        self.v = np.zeros(self.N + 1)
        self.u = u.astype(np.float64).copy()
        self.gamma = gamma
        self.cfl = cfl
        self.cq = c_quad
        self.cl = c_lin
        self.limiter = limiter
        self.max_compress = max_compress
        self.n_grav_iter = n_grav_iter
        self.t = 0.0
        self.steps = 0
        self.dt_last = None

    # zone quantities -------------------------------------------------------
    def zone_state(self, r, v, u):
        vol = FOUR_PI_3 * (r[1:] ** 3 - r[:-1] ** 3)
        rho = self.dm / vol
        P = (self.gamma - 1.0) * rho * u
        cs = np.sqrt(self.gamma * (self.gamma - 1.0) * np.maximum(u, 0.0))
        dv = v[1:] - v[:-1]
        comp = np.minimum(dv, 0.0)
        q = rho * (self.cq * comp * comp - self.cl * cs * comp)
        if self.limiter:
            q *= 1.0 - self.q_limiter(r, dv)
        return vol, rho, P + q, cs, dv

    @staticmethod
    def q_limiter(r, dv):
        """Christensen (1990) monotonic limiter psi in [0, 1] of the zones'
        velocity gradients g_j = dv_j / dr_j: psi = max(0, min(1, (a+b)/2,
        2a, 2b)) with a = g_{j-1}/g_j, b = g_{j+1}/g_j; q is multiplied by
        1 - psi, so it vanishes where the velocity is linear in r (homologous
        compression) and acts fully at shocks.  Ghost gradients: at the centre
        v is odd in r, so g_{-1} = g_0; beyond the surface g_N = 0."""
        g = dv / (r[1:] - r[:-1])
        gl = np.empty_like(g)
        gr = np.empty_like(g)
        gl[0] = g[0]
        gl[1:] = g[:-1]
        gr[:-1] = g[1:]
        gr[-1] = 0.0
        tiny = 1e-300
        gs = np.where(np.abs(g) > tiny, g, tiny)
        a = gl / gs
        b = gr / gs
        psi = np.minimum(np.minimum(0.5 * (a + b), 2.0 * a), np.minimum(2.0 * b, 1.0))
        return np.maximum(psi, 0.0)

    def pressure_accel(self, A, Ptot):
        """-(A_i (Ptot_i - Ptot_{i-1})) / m_i for nodes 1..N, Ptot_N = 0."""
        dP = np.empty(self.N)
        dP[:-1] = Ptot[1:] - Ptot[:-1]
        dP[-1] = -Ptot[-1]
        return -A[1:] * dP / self.m1

    def energies(self, r=None, v=None, u=None):
        r = self.r if r is None else r
        v = self.v if v is None else v
        u = self.u if u is None else u
        ekin = 0.5 * np.dot(self.m1, v[1:] ** 2)
        eth = np.dot(self.dm, u)
        epot = -np.dot(self.GM * self.m1, 1.0 / r[1:])
        return ekin, eth, epot, ekin + eth + epot

    def timestep(self, r, zs):
        """Time step limit of the state with radii r and zone_state() zs."""
        dr = r[1:] - r[:-1]
        _, _, _, cs, dv = zs
        comp = np.maximum(-dv, 0.0)
        denom = cs * (1.0 + self.cl) + 2.0 * self.cq * comp + 1e-300
        dt = self.cfl * np.min(dr / denom)
        # relative change of a zone's width per step
        dt = min(dt, self.max_compress * np.min(dr / (np.abs(dv) + 1e-300)))
        # free fall across a zone width (matters only for cold gas)
        g = self.GM / r[1:] ** 2
        dt = min(dt, 0.2 * np.sqrt(np.min(dr / g)))
        return dt

    def step(self, dt, zs0):
        """One predictor-corrector step from the current state, whose
        zone_state() is zs0; returns False if it failed (state unchanged)."""
        r0, v0, u0 = self.r, self.v, self.u
        vol0, _, Pt0, _, _ = zs0
        A0 = FOUR_PI * r0 ** 2
        # predictor (explicit, first order)
        v1 = v0.copy()
        v1[1:] = v0[1:] + dt * (self.pressure_accel(A0, Pt0) - self.GM / r0[1:] ** 2)
        r1 = r0 + 0.5 * dt * (v0 + v1)
        if np.any(r1[1:] <= r1[:-1]):
            return False
        vol1 = FOUR_PI_3 * (r1[1:] ** 3 - r1[:-1] ** 3)
        u1 = u0 - Pt0 * (vol1 - vol0) / self.dm
        if np.any(u1 <= 0.0):
            return False
        _, _, Pt1, _, _ = self.zone_state(r1, v1, u1)
        # corrector (compatible, time centred)
        Ps = 0.5 * (Pt0 + Pt1)
        As = FOUR_PI_3 * (r0 * r0 + r0 * r1 + r1 * r1)
        vp = v0[1:] + dt * self.pressure_accel(As, Ps)
        rr = r1[1:]
        half_dt = 0.5 * dt
        for _ in range(self.n_grav_iter):
            vn = vp - dt * self.GM / (r0[1:] * rr)
            rr = r0[1:] + half_dt * (v0[1:] + vn)
        vn = vp - dt * self.GM / (r0[1:] * rr)
        rr_chk = r0[1:] + half_dt * (v0[1:] + vn)
        v1 = v0.copy()
        v1[1:] = vn
        r1 = r0.copy()
        r1[1:] = rr_chk
        if np.any(r1[1:] <= r1[:-1]):
            return False
        vh = 0.5 * (v0 + v1)
        Av = As * vh
        u1 = u0 - dt * Ps * (Av[1:] - Av[:-1]) / self.dm
        if np.any(u1 <= 0.0):
            return False
        self.r, self.v, self.u = r1, v1, u1
        self.t += dt
        self.steps += 1
        return True

    def profile(self, every=1):
        """Zone profiles of the current state: rows (time, m, r, rho, u, P, v) with m the
        mass inside the zone's centre, r its volume-centred radius ((r_j^3 + r_{j+1}^3)/2)^(1/3),
        v the mean of its interface velocities; every k-th zone (and always the last)."""
        vol, rho, _, _, _ = self.zone_state(self.r, self.v, self.u)
        P = (self.gamma - 1.0) * rho * self.u
        rc = (0.5 * (self.r[1:] ** 3 + self.r[:-1] ** 3)) ** (1.0 / 3.0)
        m = np.cumsum(self.dm) - 0.5 * self.dm
        vz = 0.5 * (self.v[1:] + self.v[:-1])
        idx = np.arange(0, self.N, max(1, int(every)))
        if idx[-1] != self.N - 1:
            idx = np.append(idx, self.N - 1)
        t = np.full(len(idx), self.t)
        return np.column_stack([t, m[idx], rc[idx], rho[idx], self.u[idx], P[idx], vz[idx]])

    def run(self, t_end, dt_out, log=None, profile_times=(), profile_every=1):
        """Advance to t_end; return the rows (t, E_kin, E_therm, E_pot, E_tot).  The zone
        profiles at the output times nearest to profile_times are kept in self.profiles."""
        self.profiles = []
        if any(abs(tp) < 1e-12 for tp in profile_times):
            self.profiles.append(self.profile(profile_every))
        n_out = int(math.floor(t_end / dt_out + 1e-9))
        out_times = [k * dt_out for k in range(n_out + 1)]
        if out_times[-1] < t_end - 1e-12:
            out_times.append(t_end)
        rows = [(0.0,) + self.energies()]
        e0 = rows[0][4]
        max_err = 0.0
        k = 1
        dt_prev = None
        wall0 = _time.time()
        while k < len(out_times):
            zs0 = self.zone_state(self.r, self.v, self.u)
            dt = self.timestep(self.r, zs0)
            if dt_prev is not None:
                dt = min(dt, 1.2 * dt_prev)
            t_next = out_times[k]
            clipped = False
            if self.t + dt >= t_next - 1e-12 * max(1.0, t_next):
                dt = t_next - self.t
                clipped = True
            tries = 0
            while not self.step(dt, zs0):
                dt *= 0.5
                clipped = False
                tries += 1
                if tries > 40:
                    raise RuntimeError("time step collapsed at t = %.6g" % self.t)
            if not clipped:
                dt_prev = dt
            if clipped:
                self.t = t_next
                e = self.energies()
                rows.append((t_next,) + e)
                max_err = max(max_err, abs(e[3] - e0) / abs(e0))
                if any(abs(tp - t_next) < 0.5 * dt_out for tp in profile_times if tp > 0):
                    self.profiles.append(self.profile(profile_every))
                k += 1
                if log is not None and (k - 1) % max(1, n_out // 10) == 0:
                    log("  t = %6.3f  steps %8d  dt %.3e  E_kin %.6f E_therm %.6f E_pot %.6f "
                        "E_tot %.8f  (%.1f s)" % ((t_next, self.steps, dt_prev or dt) + e
                                                  + (_time.time() - wall0,)))
        return np.array(rows), max_err


# ----------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------

REPORT_TIMES = (0.5, 0.8, 3.0)

USAGE = """usage:
  /usr/bin/python3 analysis/lagrangian1d.py evrard [--zones 2000] [--t-end 3] [--out FILE.txt]
  /usr/bin/python3 analysis/lagrangian1d.py polytrope [--n 1.5] [--energy-factor 0.2]
      [--zones 2000] [--t-end 3] [--out FILE.txt]
  /usr/bin/python3 analysis/lagrangian1d.py compare ENERGY_TXT REFERENCE_TXT
      [--times 0.5,0.8,3] [--max-rel X]
"""


def write_table(path, rows, meta):
    with open(path, "w") as f:
        f.write("# time E_kin E_therm E_pot E_tot\n")
        f.write("# %s\n" % meta)
        for row in rows:
            f.write("%.4f %.10e %.10e %.10e %.10e\n" % tuple(row))


def run_problem(args, problem):
    G, M, R = args.G, args.mass, args.radius
    if problem == "evrard":
        dm, menc, r, u, info = evrard_ic(args.zones, G, M, R, args.u0)
        meta = ("lagrangian1d evrard zones=%d gamma=%.10g u0=%g G=%g M=%g R=%g cfl=%g "
                "c_quad=%g c_lin=%g q_limiter=%d" % (args.zones, args.gamma, args.u0, G, M, R,
                                                      args.cfl, args.c_quad, args.c_lin,
                                                      not args.no_q_limiter))
    else:
        dm, menc, r, u, info = polytrope_ic(args.zones, G, M, R, args.n, args.gamma,
                                            args.energy_factor)
        meta = ("lagrangian1d polytrope n=%g energy_factor=%g zones=%d gamma=%.10g G=%g M=%g "
                "R=%g cfl=%g c_quad=%g c_lin=%g q_limiter=%d"
                % (args.n, args.energy_factor, args.zones, args.gamma, G, M, R, args.cfl,
                   args.c_quad, args.c_lin, not args.no_q_limiter))
        print("Lane-Emden n = %g: xi1 = %.10f, theta'(xi1) = %.10f, rho_c/rho_mean = %.6f, "
              "K = %.8g" % (args.n, info["xi1"], info["dtheta1"],
                            -info["xi1"] / (3.0 * info["dtheta1"]), info["K"]))
    sim = Lagrangian1D(dm, menc, r, u, args.gamma, G, cfl=args.cfl, c_quad=args.c_quad,
                       c_lin=args.c_lin, limiter=not args.no_q_limiter)
    ek, et, ep, etot = sim.energies()
    print("%s: %d zones, gamma = %.6g" % (problem, args.zones, args.gamma))
    print("t = 0 check: E_pot = %.8f (exact %.8f, rel %.2e), E_therm = %.8f (exact %.8f, "
          "rel %.2e)" % (ep, info["E_pot_exact"], (ep - info["E_pot_exact"]) / abs(info["E_pot_exact"]),
                         et, info["E_therm_exact"],
                         (et - info["E_therm_exact"]) / abs(info["E_therm_exact"])))
    wall0 = _time.time()
    ptimes = []
    if args.profiles_out:
        try:
            ptimes = [float(x) for x in args.profile_times.split(",") if x.strip()]
        except ValueError:
            print("--profile-times must be a comma-separated list of numbers", file=sys.stderr)
            return 2
    rows, max_err = sim.run(args.t_end, args.dt_out, log=None if args.quiet else print,
                            profile_times=ptimes, profile_every=args.profile_every)
    wall = _time.time() - wall0
    print("steps %d, wall %.1f s" % (sim.steps, wall))
    print("max_rel_energy_error %.3e   (max |E_tot - E_tot(0)| / |E_tot(0)|, E_tot(0) = %.8f)"
          % (max_err, rows[0, 4]))
    print("%8s %14s %14s %14s %14s" % ("time", "E_kin", "E_therm", "E_pot", "E_tot"))
    for tr in REPORT_TIMES:
        if tr <= rows[-1, 0] + 1e-9:
            i = int(np.argmin(np.abs(rows[:, 0] - tr)))
            print("%8.3f %14.8f %14.8f %14.8f %14.8f" % tuple(rows[i]))
    ik = int(np.argmax(rows[:, 1]))
    it = int(np.argmax(rows[:, 2]))
    print("peak E_kin %.6f at t = %.2f; peak E_therm %.6f at t = %.2f; min E_pot %.6f at t = %.2f"
          % (rows[ik, 1], rows[ik, 0], rows[it, 2], rows[it, 0], rows[:, 3].min(),
             rows[int(np.argmin(rows[:, 3])), 0]))
    if args.out:
        write_table(args.out, rows, meta + " max_rel_energy_error=%.3e" % max_err)
        print("wrote %s (%d rows)" % (args.out, len(rows)))
    if args.profiles_out:
        write_profiles(args.profiles_out, sim.profiles, meta)
        print("wrote %s (%d profiles)" % (args.profiles_out, len(sim.profiles)))
    return 0


PROFILE_COLUMNS = "time m r rho u P v"


def write_profiles(path, profiles, meta):
    """Zone profiles at several times in one table: '# time m r rho u P v', a '# ...' line
    of run parameters, then the rows of each time in turn (read_profiles splits them)."""
    with open(path, "w") as f:
        f.write("# %s\n" % PROFILE_COLUMNS)
        f.write("# %s\n" % meta)
        for prof in profiles:
            for row in prof:
                f.write("%.4f %.8e %.8e %.8e %.8e %.8e %+.8e\n" % tuple(row))


def read_profiles(path):
    """{time: {column: array}} of a file written by write_profiles."""
    cols = es.read_energy(path)  # the same '# names' + numbers layout
    out = {}
    for t in np.unique(cols["time"]):
        sel = cols["time"] == t
        out[float(t)] = {k: v[sel] for k, v in cols.items() if k != "time"}
    return out


class BadInput(Exception):
    pass


def read_columns(path):
    """{name: array} of a whitespace table whose first '#' line names the columns."""
    try:
        cols = es.read_energy(path)
    except es.AnalysisError as e:
        raise BadInput(str(e))
    for c in ("time", "E_kin", "E_therm", "E_pot"):
        if c not in cols:
            raise BadInput("%s: no column %s" % (path, c))
    # sort by time; for repeated times (restarts) keep the last row
    t = cols["time"]
    order = np.argsort(t, kind="stable")
    ts = t[order]
    keep = np.ones(len(ts), dtype=bool)
    keep[:-1] = ts[1:] != ts[:-1]
    idx = order[keep]
    return {nm: a[idx] for nm, a in cols.items()}


def compare(args):
    try:
        times = [float(x) for x in args.times.split(",") if x.strip()]
    except ValueError:
        print("compare: --times must be a comma-separated list of numbers", file=sys.stderr)
        return 2
    try:
        emd = read_columns(args.energy)
        ref = read_columns(args.reference)
    except BadInput as e:
        print("compare: %s" % e, file=sys.stderr)
        return 2
    for name, c in (("emden", emd), ("reference", ref)):
        lo, hi = c["time"][0], c["time"][-1]
        bad = [t for t in times if t < lo - 1e-9 or t > hi + 1e-9]
        if bad:
            print("compare: time(s) %s outside the %s file's range [%g, %g]"
                  % (",".join("%g" % t for t in bad), name, lo, hi), file=sys.stderr)
            return 2
    print("emden:     %s" % args.energy)
    print("reference: %s" % args.reference)
    print("rel = (emden - reference) / |E_pot_ref(t)|")
    print("%7s %-8s %14s %14s %12s" % ("time", "energy", "reference", "emden", "rel"))
    worst = 0.0
    for t in times:
        epot_ref = float(np.interp(t, ref["time"], ref["E_pot"]))
        scale = abs(epot_ref)
        for c in ("E_kin", "E_therm", "E_pot"):
            a = float(np.interp(t, ref["time"], ref[c]))
            b = float(np.interp(t, emd["time"], emd[c]))
            rel = (b - a) / scale
            worst = max(worst, abs(rel))
            flag = ""
            if args.max_rel is not None and abs(rel) > args.max_rel:
                flag = "  EXCEEDS %g" % args.max_rel
            print("%7.3f %-8s %14.8f %14.8f %+12.4e%s" % (t, c, a, b, rel, flag))
    print("max_rel_difference %.4e" % worst)
    if args.max_rel is not None and worst > args.max_rel:
        print("FAIL: max |rel| %.4e > --max-rel %g" % (worst, args.max_rel))
        return 1
    if args.max_rel is not None:
        print("OK: max |rel| %.4e <= --max-rel %g" % (worst, args.max_rel))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="lagrangian1d.py",
        description=__doc__.split("\n\n")[0] + "\n\n" + USAGE + "\nThe method is "
        "described at the head of this file; 'SUBCOMMAND --help' lists the options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__[__doc__.index("Examples"):])
    sub = ap.add_subparsers(dest="cmd", metavar="{evrard,polytrope,compare}")

    def common(p):
        p.add_argument("--zones", type=int, default=2000, help="number of equal-mass zones (2000)")
        p.add_argument("--t-end", type=float, default=3.0, help="end time (3)")
        p.add_argument("--dt-out", type=float, default=0.01, help="output interval (0.01)")
        p.add_argument("--out", help="write the energies to this text file")
        p.add_argument("--gamma", type=float, default=5.0 / 3.0, help="adiabatic index (5/3)")
        p.add_argument("--G", type=float, default=1.0, help="gravitational constant (1)")
        p.add_argument("--mass", type=float, default=1.0, help="total mass M (1)")
        p.add_argument("--radius", type=float, default=1.0, help="initial radius R (1)")
        p.add_argument("--cfl", type=float, default=0.4, help="Courant number (0.4)")
        p.add_argument("--c-quad", type=float, default=2.0,
                       help="quadratic artificial viscosity coefficient (2)")
        p.add_argument("--c-lin", type=float, default=0.25,
                       help="linear artificial viscosity coefficient (0.25)")
        p.add_argument("--no-q-limiter", action="store_true",
                       help="apply q in every compressing zone (default: Christensen limiter)")
        p.add_argument("--quiet", action="store_true", help="no progress lines")
        p.add_argument("--profiles-out", help="also write zone profiles (time m r rho u P v) "
                       "at --profile-times to this text file")
        p.add_argument("--profile-times", default="0,0.5,0.7,0.8,1,1.5,3",
                       help="times of the profiles (0,0.5,0.7,0.8,1,1.5,3)")
        p.add_argument("--profile-every", type=int, default=4,
                       help="keep every k-th zone in the profiles (4)")

    pe = sub.add_parser("evrard", help="Evrard (1988) collapse",
                        description="Evrard sphere rho = M/(2 pi R^2 r), u = u0 G M/R, at rest.")
    common(pe)
    pe.add_argument("--u0", type=float, default=0.05, help="u in units of G M / R (0.05)")
    pp = sub.add_parser("polytrope", help="collapse of a polytrope with reduced energy",
                        description="Lane-Emden polytrope of index n, u multiplied by "
                        "--energy-factor at t = 0.")
    common(pp)
    pp.add_argument("--n", type=float, default=1.5, help="polytropic index (1.5)")
    pp.add_argument("--energy-factor", type=float, default=0.2,
                    help="factor applied to u at t = 0 (0.2)")
    pc = sub.add_parser("compare", help="compare an emden energy.txt with a reference",
                        description="Interpolate both files to --times and print the "
                        "reference and emden E_kin, E_therm, E_pot and their differences "
                        "relative to |E_pot_ref(t)|. Exit 1 if any exceeds --max-rel, "
                        "2 on bad input.")
    pc.add_argument("energy", metavar="ENERGY_TXT", help="emden energy.txt")
    pc.add_argument("reference", metavar="REFERENCE_TXT", help="reference from this script")
    pc.add_argument("--times", default="0.5,0.8,3", help="comma-separated times (0.5,0.8,3)")
    pc.add_argument("--max-rel", type=float, default=None,
                    help="fail (exit 1) if any |difference| / |E_pot_ref| exceeds this")
    args = ap.parse_args(argv)
    if args.cmd is None:
        ap.print_help()
        return 2
    if args.cmd == "compare":
        return compare(args)
    if args.zones < 2:
        ap.error("--zones must be >= 2")
    if args.cmd == "polytrope" and not (0.0 < args.n < 5.0):
        ap.error("--n must be in (0, 5)")
    return run_problem(args, args.cmd)


if __name__ == "__main__":
    sys.exit(main())
