#!/usr/bin/env python3
"""Mutation check: apply deliberate one-line physics bugs, one at a time, to a scratch copy
of the working tree and report whether the tests catch each (they must all be caught).

    /usr/bin/python3 tests/mutations/run_mutations.py            # unit tests, fail fast
    /usr/bin/python3 tests/mutations/run_mutations.py --full     # the whole `make test`
    /usr/bin/python3 tests/mutations/run_mutations.py --only omega_sign,eos_polytropic_exponent
    /usr/bin/python3 tests/mutations/run_mutations.py --list
    /usr/bin/python3 tests/mutations/run_mutations.py --mpi      # bugs in the MPI division of work

The scratch copy (default /tmp/emden_mutations) is made with `cp -a` of the tree, build/
included, so each mutation recompiles only what it touches.  A mutation whose text is not
found exactly once in its file is reported as NOT APPLIED (the list has gone stale), one
that does not compile as BUILD FAILED; both count as failures of this script.
Exit status 0 only if every selected mutation was caught.
"""
import argparse
import os
import shutil
import subprocess
import sys
import time

# name, file, original text, mutated text, what the bug is
MUTATIONS = [
    # --- five basic ones: grad-h, zeta, the switch, the Courant step, the EOS
    ("omega_sign", "src/sph/h_solve.hpp",
     "r.omega = 1.0 + h / (3.0 * s.rho) * s.drho_dh;",
     "r.omega = 1.0 - h / (3.0 * s.rho) * s.drho_dh;",
     "sign of the h/(3 rho) term of the grad-h factor Omega"),
    ("zeta_term_missing", "src/sph/hydro.cpp",
     "p.acc_grav[i] += acc_gh;",
     "p.acc_grav[i] += 0.0 * acc_gh;",
     "the grad-h gravity (zeta) force term left out"),
    ("cd_switch_never_rises", "src/sph/hydro.cpp",
     "if (alpha_loc > p.alpha[i]) {",
     "if (false) {",
     "Cullen-Dehnen alpha never jumps up to alpha_loc"),
    ("courant_factor", "src/integrate/timestep.hpp",
     "double dti = courant * h / std::max(p.vsig_max[i], 1e-300);",
     "double dti = 2.0 * courant * h / std::max(p.vsig_max[i], 1e-300);",
     "Courant step twice too long"),
    ("eos_polytropic_exponent", "src/sph/eos.hpp",
     "case EosType::Polytropic: return K * std::pow(rho, gamma);",
     "case EosType::Polytropic: return K * std::pow(rho, gamma - 1.0);",
     "polytropic EOS with exponent gamma - 1 instead of gamma"),
    # --- the three the issue measured as passing before
    ("mm_source_in_expansion", "src/sph/hydro.cpp",
     "const double source = std::max(-p.divv[i], 0.0) * (s_.alpha_max - p.alpha[i]);",
     "const double source = std::max(p.divv[i], 0.0) * (s_.alpha_max - p.alpha[i]);",
     "Morris-Monaghan source fires in expansion instead of compression"),
    ("cd_decay_10x_slow", "src/sph/hydro.cpp",
     "const double tau = h / (s_.decay * vsig);",
     "const double tau = h / (0.1 * s_.decay * vsig);",
     "Cullen-Dehnen alpha decays ten times too slowly"),
    ("mm_switch_never_rises", "src/sph/hydro.cpp",
     "const double source = std::max(-p.divv[i], 0.0) * (s_.alpha_max - p.alpha[i]);",
     "const double source = 0.0 * (s_.alpha_max - p.alpha[i]);",
     "Morris-Monaghan alpha never rises"),
    # --- more, in the hot loops and around them
    ("divv_sign", "src/sph/hydro.cpp",
     "p.divv[i] = -divv / (omega * rho);",
     "p.divv[i] = divv / (omega * rho);",
     "sign of div v"),
    ("curl_no_omega", "src/sph/hydro.cpp",
     "p.curlv[i] = norm(curl) / (omega * rho);",
     "p.curlv[i] = norm(curl) / rho;",
     "|curl v| without the Omega factor"),
    ("zeta_sign", "src/sph/hydro.cpp",
     "p.zeta[i] = s_.gravity_grad_h ? -h / (3.0 * rho)",
     "p.zeta[i] = s_.gravity_grad_h ? h / (3.0 * rho)",
     "sign of zeta (dh/drho)"),
    ("beta_sign", "src/sph/hydro_simd.inc",
     "const V qi = I::visc_q(rho_i, alpha_i, cs_i, beta, w);",
     "const V qi = I::visc_q(rho_i, alpha_i, cs_i, -beta, w);",
     "sign of the beta viscosity term (particle i)"),
    ("viscous_heating_half", "src/sph/hydro_iact.hpp",
     "return m * q_i * qfac_i * (vd * Fi);",
     "return 0.5 * m * q_i * qfac_i * (vd * Fi);",
     "viscous heating halved"),
    ("conductivity_sign", "src/sph/hydro_iact.hpp",
     "return m * alpha_u * vsig_u * (u_i - u_j) * Fbar / rhobar;",
     "return m * alpha_u * vsig_u * (u_j - u_i) * Fbar / rhobar;",
     "conduction from cold to hot"),
    ("conductivity_rhobar", "src/sph/hydro_iact.hpp",
     "return 0.5 * (rho_i + rho_j);",
     "return rho_i + 0.0 * rho_j;",
     "conductivity with rho_i in place of the pair mean"),
    ("vsig_no_beta", "src/sph/hydro_iact.hpp",
     "return cs_i + cs_j - beta * (zero < w ? zero : w);",
     "return cs_i + cs_j + 0.0 * (beta * (zero < w ? zero : w));",
     "signal speed without the beta |w| term"),
    ("balsara_off", "src/sph/hydro.cpp",
     "r.alpha *= dv / (dv + p.curlv[i] + 1e-4 * p.cs[i] * r.hinv + 1e-300);",
     "r.alpha *= 1.0 + 0.0 * dv;",
     "Balsara limiter does nothing"),
    ("cd_shear_weight", "src/sph/hydro.cpp",
     "const double xi = dv2 / (dv2 + cv2 + 1e-300);",
     "const double xi = 1.0 + 0.0 * cv2 * dv2;",
     "Cullen-Dehnen shear weight xi left out"),
    ("h_tolerance_ignored", "src/sph/h_solve.hpp",
     "if (done || it + 1 >= ps.max_evals) break;",
     "if (true) break;",
     "h-rho solve stops after one evaluation"),
    ("unconverged_not_counted", "src/sph/hydro.cpp",
     "          ++total_unconv;\n",
     "",
     "unconverged h solves not reported"),
    ("force_criterion", "src/integrate/timestep.hpp",
     "if (a > 0) dti = std::min(dti, force_factor * std::sqrt(h / a));",
     "if (a > 0) dti = std::min(dti, force_factor * std::sqrt(2.0 * h / a));",
     "force time-step criterion with 2h"),
    ("energy_criterion", "src/integrate/timestep.hpp",
     "dti = std::min(dti, energy_factor * p.u[i] / -p.dudt[i]);",
     "dti = std::min(dti, 2.0 * energy_factor * p.u[i] / -p.dudt[i]);",
     "energy time-step criterion twice too long"),
    ("eos_barotropic_stale_u", "src/sph/eos.hpp",
     "return cs_iso * cs_iso * (std::log(rho) + hi);",
     "return u + 0.0 * hi;",
     "barotropic EOS returns a stale u (the old bug)"),
    ("eos_isothermal_u_constant", "src/sph/eos.hpp",
     "case EosType::Isothermal: return cs_iso * cs_iso * std::log(rho);",
     "case EosType::Isothermal: return 1.5 * cs_iso * cs_iso;",
     "isothermal u a constant (the old bookkeeping)"),
    ("eos_barotropic_exponent", "src/sph/eos.hpp",
     "return cs_iso * cs_iso * rho * (1.0 + std::pow(rho / rho_crit, gamma_hi - 1.0));",
     "return cs_iso * cs_iso * rho * (1.0 + std::pow(rho / rho_crit, gamma_hi));",
     "barotropic stiff branch with exponent gamma_hi"),
    ("gravity_softening_one_sided", "src/gravity/gravity_iact.hpp",
     "  soft_one(K, r, rinv, hj, hinvj, fj, pj);",
     "  soft_one(K, r, rinv, hi, hinvi, fj, pj);",
     "softened pair uses h_i for both members (force and potential alike)"),
    ("gravity_monopole_only", "src/gravity/gravity.cpp",
     "    for (int k = 0; k < 6; ++k) M[kQuad + k] = q[k];",
     "    for (int k = 0; k < 6; ++k) M[kQuad + k] = 0.0 * q[k];",
     "tree nodes without their quadrupole"),
    ("gravity_octupole_shift", "src/gravity/gravity.cpp",
     "o[k] += raw + sc[sym2(a, b)] * D[e] + ",
     "o[k] += raw + ",
     "octupole shifted to the parent without one of its second-moment terms"),
    ("gravity_octupole_force_factor", "src/gravity/gravity_simd.inc",
     "    const V p7 = c15_2 * rinv7;",
     "    const V p7 = vset<V>(17.5) * rinv7;",
     "octupole force term with the wrong coefficient (potential untouched)"),
    ("gravity_quadrupole_xy_sign", "src/gravity/gravity.cpp",
     "      q[1] += w * (3 * dx * dy);",
     "      q[1] += w * (-3 * dx * dy);",
     "sign of the xy quadrupole component"),
    ("gravity_walk_lane_criterion", "src/gravity/gravity_simd.inc",
     "    const unsigned acc = lane_bits8(acc_m);",
     "    const unsigned acc = (lane_bits8(acc_m) & 1u) ? ~0u : 0u;",
     "batched tree walk: every group of a batch takes the first group's opening decisions"),
    ("gravity_walk_small_nodes", "src/gravity/gravity_simd.inc",
     "    const unsigned as_node = nd.count > kMinMultipole ? newt & acc : 0u;",
     "    const unsigned as_node = nd.count > kMinMultipole + 1 ? newt & acc : 0u;",
     "batched tree walk: 4-particle nodes summed particle by particle (every lane alike)"),
    ("gravity_potential_factor", "src/gravity/gravity.cpp",
     "    p.potential[i] = -G * pot;",
     "    p.potential[i] = -0.999 * G * pot;",
     "direct-sum potential 0.1% low (force untouched)"),
    # --- block time steps (src/integrate/propagator.cpp, block_steps.hpp)
    ("block_closing_kick_full", "src/integrate/propagator.cpp",
     "const double h_dt = 0.5 * dt_own[i];",
     "const double h_dt = dt_own[i];",
     "block steps: the closing kick by the whole step instead of half"),
    ("block_drift_with_predicted_velocity", "src/integrate/propagator.cpp",
     "p.pos[i] += dts * p.vel_half[i];",
     "p.pos[i] += dts * p.vel[i];",
     "block steps: drift with the predicted instead of the half-step velocity"),
    ("block_no_alignment", "src/integrate/block_steps.hpp",
     "static std::int64_t step_end(std::int64_t k, int b) { return ((k >> b) + 1) << b; }",
     "static std::int64_t step_end(std::int64_t k, int b) { return k + (std::int64_t(1) << b); }",
     "block steps: a step ends 2^b ticks after its start wherever it starts (off the multiples of its length)"),
    ("block_no_wakeup", "src/integrate/propagator.cpp",
     "      } else {\n        woken[i] = 1;",
     "      } else if (false) {\n        woken[i] = 1;",
     "block steps: neighbours with long steps are never woken up"),
    ("block_limiter_own_step", "src/integrate/propagator.cpp",
     "      if (p.ti_end[i] == ti1) {  // a new step: shorter\n        lower_bin(p, i, cap[i], tick);",
     "      if (p.ti_end[i] == ti1) {  // a new step: shorter\n        (void)0;",
     "block steps: a particle's own new step no longer limited by its neighbours' steps"),
    ("block_limiter_no_scatter", "src/integrate/limiter.cpp",
     "atomic_min(&cap[j], limit);",
     "atomic_min(&cap[j], limit + 40);",
     "block steps: a new short step does not limit (or wake) its neighbours"),
    ("block_inactive_rho_not_predicted", "src/integrate/propagator.cpp",
     "p.rho[i] *= std::exp(-dts * p.divv[i]);",
     "p.rho[i] *= 1.0;",
     "block steps: inactive neighbours' rho, P and c_s not predicted"),
    ("block_woken_step_not_capped", "src/integrate/propagator.cpp",
     "if (woken[i] && cap[i] < p.time_bin[i]) lower_bin(p, i, cap[i], tick);",
     "if (false && woken[i] && cap[i] < p.time_bin[i]) lower_bin(p, i, cap[i], tick);",
     "block steps: a woken particle's new step not held within the limiter's cap"),
    ("block_wakeup_kick_not_corrected", "src/integrate/block_steps.hpp",
     "p.vel_half[i] += shorten * p.acc[i];",
     "p.vel_half[i] += 0.0 * shorten * p.acc[i];",
     "block steps: woken particles keep the opening kick of their long step"),
    ("block_wakeup_drift_not_corrected", "src/integrate/block_steps.hpp",
     "p.pos[i] += ((t1 - tb) * shorten) * p.acc[i];",
     "p.pos[i] += (0.0 * (t1 - tb) * shorten) * p.acc[i];",
     "block steps: woken particles keep the drift of their long step's opening kick"),
    ("block_cd_rate_own_step_3x", "src/sph/hydro.cpp",
     "const double dt_own = act ? act->dt[i] : dt_prev;",
     "const double dt_own = act ? 3.0 * act->dt[i] : dt_prev;",
     "block steps: the Cullen-Dehnen shock indicator d(div v)/dt from 3x the particle's step"),
    ("fixed_softening_step_2x", "src/integrate/timestep.hpp",
     "std::sqrt(eps_fixed / ag)",
     "std::sqrt(4.0 * eps_fixed / ag)",
     "fixed softening: the gravitational time step twice too long"),
    ("block_inactive_not_predicted", "src/integrate/propagator.cpp",
     "    predict(p, tl, static_cast<std::size_t>(i), t1, evolve_u);\n    if (p.h[i] > 0)",
     "    if (p.h[i] > 0)",
     "block steps: velocities and u of the drifted particles not predicted"),
    ("block_restart_tree_not_restored", "src/integrate/simulation.cpp",
     "if (counter(\"tree_built\"))",
     "if (false && counter(\"tree_built\"))",
     "block steps: a restart rebuilds a fresh tree instead of the run's (not bitwise)"),
    ("block_segment_not_synchronised", "src/integrate/block_steps.hpp",
     "return k >= kSpan ? t1 : t0 + (t1 - t0) * (static_cast<double>(k) / static_cast<double>(kSpan));",
     "return t0 + (t1 - t0) * (static_cast<double>(k) / static_cast<double>(kSpan)) * (1 + 1e-9);",
     "block steps: the integer time line's times off (output times not hit exactly)"),
    # --- the neighbour cache between the density and force loops
    ("cache_box_cut_without_neighbour_support", "src/sph/hydro_simd.inc",
     "unsigned bits = supp2 ? mask_bits((d2 < lim) | (d2 < vload<V>(&supp2[k])), tag) : mask_bits(d2 < lim, tag);",
     "unsigned bits = mask_bits(d2 < lim, tag);",
     "neighbour cache: the group's list cut without the j's own support (pairs with h_j > h_i lost)"),
    ("cache_support_growth_ignored", "src/sph/hydro.cpp",
     "use_cache = tree.nodes()[k].hsupport <= NeighbourCache::kMargin * static_cast<double>(cache.node_support[k]);",
     "use_cache = tree.nodes()[k].hsupport <= 1e9 * static_cast<double>(cache.node_support[k]);",
     "neighbour cache: lists used although supports grew past the density walk's margin"),
    ("cache_density_walk_not_symmetric", "src/sph/hydro.cpp",
     "tree.candidates_batch(batch, cache_on_, lane_cand);",
     "tree.candidates_batch(batch, false, lane_cand);",
     "neighbour cache: the density walk (whose lists the force loop takes) misses the j with zeta h_j beyond the group's radius"),

]


# Bugs in the distributed state of MPI runs, caught by tests/mpi/run_mpi.sh (--mpi).
MPI_MUTATIONS = [
    ("mpi_zeta_not_sent_to_halo", "src/particles/particles.hpp",
     "X(double, zeta, 0.0, kRestart | kHalo | kDensityResult,",
     "X(double, zeta, 0.0, kRestart | kHalo,",
     "the density loop's zeta (grad-h gravity term) not sent to the halo copies"),
    ("mpi_switch_alpha_not_sent", "src/particles/particles.hpp",
     "X(double, alpha, 0.0, kRestart | kSnapshot | kHalo | kDensityResult | kIcRead,",
     "X(double, alpha, 0.0, kRestart | kSnapshot | kHalo | kIcRead,",
     "the viscosity switch's new alpha not sent to the halo copies"),
    ("mpi_wake_not_reduced", "src/integrate/propagator.cpp",
     "  d.reduce_halo_min(w.cap);",
     "  if (false) d.reduce_halo_min(w.cap);",
     "the limiter's caps on halo particles not sent back to their owners"),
    ("mpi_halo_bins_stale", "src/integrate/propagator.cpp",
     '  d.update_halo({Field::time_bin});',
     '  if (false) d.update_halo({Field::time_bin});',
     "the halo copies keep the bins they were fetched with (not the new ones) in the limiter"),
    ("mpi_leaf_boxes_not_gathered", "src/domain/distributed.cpp",
     "tree_.set_node_box(leaves[li], Vec3(d[0], d[1], d[2]), Vec3(d[3], d[4], d[5]), d[6]);",
     "if (static_cast<int>(li) >= leaf0_ && static_cast<int>(li) < leaf1_) tree_.set_node_box(leaves[li], Vec3(d[0], d[1], d[2]), Vec3(d[3], d[4], d[5]), d[6]);",
     "the other ranks' leaf boxes and supports not taken (stale from the last step)"),
    ("mpi_moments_not_gathered", "src/integrate/propagator.cpp",
     "d.allgather_leaf_values(per_leaf, per, Comm::kGravity);",
     "(void)per_leaf;",
     "the other ranks' leaf moments not gathered"),
    ("mpi_cut_inside_group", "src/domain/distributed.cpp",
     "piece_[r] = c < starts.size() ? static_cast<std::size_t>(starts[c]) : static_cast<std::size_t>(N);",
     "piece_[r] = c < starts.size() ? static_cast<std::size_t>(starts[c]) + 1 : static_cast<std::size_t>(N);",
     "pieces cut inside a gravity group"),
    ("mpi_migration_staying_misplaced", "src/particles/particles.cpp",
     "if (from[k] >= 0) d[k] = s[from[k]];",
     "if (from[k] >= 0) d[k] = s[from[k] / 2 * 2];",
     "particles that stay on their rank at a rebuild put in the wrong places"),
    # Parallel file I/O (caught by ic_file_parallel_read and restart_across_ranks).
    ("mpi_write_rows_at_zero", "src/io/hdf5_util.cpp",
     "auto [file_space, mem_space] = row_spaces(dims, w.row_begin, w.row_end - w.row_begin, name);",
     "auto [file_space, mem_space] = row_spaces(dims, 0, w.row_end - w.row_begin, name);",
     "every rank writes its rows of a collective file at row 0"),
    ("mpi_ic_slice_ids_local", "src/io/ic_reader.cpp",
     "for (std::size_t i = 0; i < count; ++i) p.id[i] = first + i + 1;",
     "for (std::size_t i = 0; i < count; ++i) p.id[i] = i + 1;",
     "IDs of an IC file without ParticleIDs numbered within each rank's slice"),
    ("mpi_restart_checksum_not_chained", "src/io/restart.cpp",
     "if (comm.rank() > 0) h = comm.recv_u64(comm.rank() - 1);",
     "if (comm.rank() > 0) (void)comm.recv_u64(comm.rank() - 1);",
     "a restart dataset's checksum from each rank's rows alone (not passed along the ranks)"),
]

def run(cmd, cwd, log, timeout):
    with open(log, "a") as f:
        f.write("$ " + cmd + "\n")
        f.flush()
        try:
            return subprocess.run(cmd, shell=True, cwd=cwd, stdout=f, stderr=subprocess.STDOUT,
                                  timeout=timeout).returncode
        except subprocess.TimeoutExpired:
            f.write("timed out\n")
            return 124


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="run the whole `make test` (slow) instead of the unit tests")
    ap.add_argument("--only", default="", help="comma-separated mutation names")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--scratch", default="/tmp/emden_mutations", help="scratch copy of the tree")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--mpi", action="store_true", help="the MPI mutations, checked by tests/mpi/run_mpi.sh")
    a = ap.parse_args()
    if a.list:
        for name, path, _, _, what in MUTATIONS + MPI_MUTATIONS:
            print("%-28s %-30s %s" % (name, path, what))
        return 0
    repo = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
    pool = MPI_MUTATIONS if a.mpi else MUTATIONS
    chosen = [m for m in pool if not a.only or m[0] in a.only.split(",")]
    if a.only and len(chosen) != len(a.only.split(",")):
        print("unknown mutation in --only", file=sys.stderr)
        return 2
    scratch = a.scratch
    if os.path.exists(scratch):
        shutil.rmtree(scratch)
    skip = {os.path.join(repo, p) for p in ("tests/out", "runs", ".git")}

    def ignore(d, names):
        return [n for n in names if os.path.join(d, n) in skip]

    shutil.copytree(repo, scratch, symlinks=True, ignore=ignore)
    env_prefix = "OMP_NUM_THREADS=2 OMP_WAIT_POLICY=PASSIVE "
    build = "make -j%d bin/emden build/release/unit_tests" % a.jobs
    test = "make test" if a.full else (
        env_prefix + "EMDEN_BIN=%s/bin/emden ./build/release/unit_tests --gtest_fail_fast --gtest_brief=1" % scratch)
    if a.mpi:
        build = "make -j%d bin/emden build/mpi/emden build/mpi/mpi_unit_tests" % a.jobs
        test = env_prefix + ("MPI_TESTS='mpi_unit sedov evrard_20_steps ic_file_parallel_read restart_across_ranks' "
                             "bash tests/mpi/run_mpi.sh")
    log_dir = os.path.join(scratch, "mutation_logs")
    os.makedirs(log_dir, exist_ok=True)
    # The unmutated tree must build and pass first.
    base_log = os.path.join(log_dir, "baseline.log")
    if run(build, scratch, base_log, 3600) != 0 or run(test, scratch, base_log, 3600) != 0:
        print("baseline (no mutation) does not build or pass: see %s" % base_log)
        return 1
    results = []
    for name, path, old, new, what in chosen:
        f = os.path.join(scratch, path)
        text = open(f).read()
        t0 = time.time()
        if text.count(old) != 1:
            results.append((name, "NOT APPLIED", 0.0, what))
            print("%-28s NOT APPLIED (text found %d times)" % (name, text.count(old)), flush=True)
            continue
        open(f, "w").write(text.replace(old, new))
        log = os.path.join(log_dir, name + ".log")
        try:
            if run(build, scratch, log, 3600) != 0:
                verdict = "BUILD FAILED"
            else:
                verdict = "caught" if run(test, scratch, log, 3600) != 0 else "MISSED"
        finally:
            open(f, "w").write(text)
            os.utime(f)  # newer than the mutated objects: the next build recompiles it
        dt = time.time() - t0
        results.append((name, verdict, dt, what))
        print("%-28s %-12s %6.0f s  %s" % (name, verdict, dt, what), flush=True)
    # Leave the scratch build unmutated.
    run(build, scratch, os.path.join(log_dir, "final_build.log"), 3600)
    caught = sum(1 for r in results if r[1] == "caught")
    print("\n%d of %d mutations caught (%s); logs in %s" % (caught, len(results),
                                                            "make test" if a.full else "unit tests", log_dir))
    return 0 if caught == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
