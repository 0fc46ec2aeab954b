#include "sph/hydro.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace emden {

HydroSettings HydroSettings::from_params(const Params& params, const Kernel& kernel) {
  HydroSettings s;
  s.hfact = params.get_double("sph.hfact");
  if (s.hfact == 0.0) s.hfact = kernel.default_hfact();
  s.h_tolerance = params.get_double("sph.h_tolerance");
  s.h_max_iterations = static_cast<int>(params.get_int("sph.h_max_iterations"));
  const std::string& sw = params.get_string("viscosity.switch");
  s.viscosity_switch = sw == "none" ? ViscositySwitch::None
                     : sw == "morris_monaghan" ? ViscositySwitch::MorrisMonaghan
                                               : ViscositySwitch::CullenDehnen;
  s.alpha = params.get_double("viscosity.alpha");
  s.alpha_min = params.get_double("viscosity.alpha_min");
  s.alpha_max = params.get_double("viscosity.alpha_max");
  s.beta = params.get_double("viscosity.beta");
  s.decay = params.get_double("viscosity.decay");
  s.balsara = params.get_bool("viscosity.balsara");
  if (s.alpha_min > s.alpha_max) params.fail("viscosity.alpha_min", "must not exceed viscosity.alpha_max");
  s.conductivity = params.get_bool("conductivity.enabled");
  s.alpha_u = params.get_double("conductivity.alpha_u");
  s.conductivity_pressure_signal = params.get_string("conductivity.signal") == "pressure";
  s.gravity_grad_h = params.get_bool("gravity.enabled") && params.get_double("gravity.softening") == 0.0;
  s.G = params.get_double("gravity.G");
  return s;
}

namespace {

// Separation x_i - x_j, minimum image in periodic boxes.
inline Vec3 separation(const Box& box, const Vec3& a, const Vec3& b) {
  return box.periodic ? box.separation(a, b) : a - b;
}

// Candidate neighbours of a group copied into contiguous coordinate arrays, so that the
// distance test against each particle of the group is a loop the compiler vectorises.
struct CandidateBlock {
  std::vector<int> index;
  std::vector<double> x, y, z, r2;

  void fill(const std::vector<int>& cand, const Particles& p) {
    index = cand;
    const std::size_t n = cand.size();
    x.resize(n); y.resize(n); z.resize(n); r2.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const Vec3& q = p.pos[cand[k]];
      x[k] = q.x; y[k] = q.y; z[k] = q.z;
    }
  }
  // r2[k] = |x - x_k|^2 under the minimum image (branch-free, vectorisable).
  void distances(const Vec3& xi, const Box& box) {
    const std::size_t n = index.size();
    double* __restrict out = r2.data();
    const double* __restrict px = x.data();
    const double* __restrict py = y.data();
    const double* __restrict pz = z.data();
    if (!box.periodic) {
      for (std::size_t k = 0; k < n; ++k) {
        const double dx = xi.x - px[k], dy = xi.y - py[k], dz = xi.z - pz[k];
        out[k] = dx * dx + dy * dy + dz * dz;
      }
      return;
    }
    const Vec3 L = box.size();
    const double hx = 0.5 * L.x, hy = 0.5 * L.y, hz = 0.5 * L.z;
    for (std::size_t k = 0; k < n; ++k) {
      double dx = xi.x - px[k], dy = xi.y - py[k], dz = xi.z - pz[k];
      dx += (dx > hx ? -L.x : 0.0) + (dx < -hx ? L.x : 0.0);
      dy += (dy > hy ? -L.y : 0.0) + (dy < -hy ? L.y : 0.0);
      dz += (dz > hz ? -L.z : 0.0) + (dz < -hz ? L.z : 0.0);
      out[k] = dx * dx + dy * dy + dz * dz;
    }
  }
};

// Bounding box of a group's active particles (block steps: the candidate search need not
// cover the inactive ones).
inline void active_bounds(const Particles& p, const ActiveSet& act, const TreeNode& group, Vec3& lo, Vec3& hi) {
  const double inf = std::numeric_limits<double>::infinity();
  lo = Vec3(inf, inf, inf);
  hi = Vec3(-inf, -inf, -inf);
  for (int i = group.begin; i < group.begin + group.count; ++i) {
    if (!act.active[i]) continue;
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p.pos[i][k]);
      hi[k] = std::max(hi[k], p.pos[i][k]);
    }
  }
}

// Sums over neighbours of one particle at trial smoothing length h.
struct DensitySums {
  double rho = 0, drho_dh = 0, divv = 0, dphidh = 0;
  Vec3 curl;
  int n = 0;
};

}  // namespace

DensityStats Hydro::density(Particles& p, Octree& tree, double dt_prev, const ActiveSet* act, WorkRange range) const {
  const double zeta = kernel_.support();
  const Box& box = tree.box();
  const std::vector<int>& groups = tree.groups();
  const int ngroups = static_cast<int>(groups.size());
  std::int64_t total_iter = 0, total_bisect = 0, total_neigh = 0, total_unconv = 0, total_solved = 0;
  int max_iter = 0;
  const int max_evals = std::max(1, s_.h_max_iterations);
  std::vector<int> unconverged;  // particle indices (merged from the threads, then sorted)

#pragma omp parallel reduction(+ : total_iter, total_bisect, total_neigh, total_unconv, total_solved) \
    reduction(max : max_iter)
  {
    std::vector<int> my_unconverged;
    struct Near {
      Vec3 d;  // x_i - x_j (minimum image)
      double r2;
      int j;
    };
    std::vector<int> group_cand, own_cand;
    CandidateBlock group_block, own_block;
    std::vector<Near> near;
    group_cand.reserve(1024);
    near.reserve(512);
#pragma omp for schedule(dynamic, 4)
    for (int gi = 0; gi < ngroups; ++gi) {
      const TreeNode& group = tree.nodes()[groups[gi]];
      if (!range.has(static_cast<std::size_t>(group.begin))) continue;  // another rank's group
      const GroupClock clock(range, act ? act->active : nullptr, group.begin, group.begin + group.count);
      double group_r = 0.0;
      if (!act) {
        // First guess: the previous h advanced with the continuity equation, dh/dt = h div v / 3.
        for (int i = group.begin; i < group.begin + group.count; ++i) {
          if (dt_prev > 0 && p.h[i] > 0)
            p.h[i] *= std::min(1.25, std::max(0.8, 1.0 + dt_prev * p.divv[i] / 3.0));
        }
        for (int i = group.begin; i < group.begin + group.count; ++i) group_r = std::max(group_r, zeta * p.h[i]);
      } else {  // block steps: h was predicted with the drift; only active particles count
        for (int i = group.begin; i < group.begin + group.count; ++i)
          if (act->active[i]) group_r = std::max(group_r, zeta * p.h[i]);
        if (group_r == 0.0) continue;  // no active particle in this group
      }
      Vec3 gmin = group.bmin, gmax = group.bmax;
      if (act) active_bounds(p, *act, group, gmin, gmax);
      // Margin so that most h updates stay inside the candidate radius.
      group_r *= 1.2;
      group_cand.clear();
      tree.candidates(gmin, gmax, group_r, false, group_cand);
      group_block.fill(group_cand, p);

      for (int i = group.begin; i < group.begin + group.count; ++i) {
        if (act && !act->active[i]) continue;
        ++total_solved;
        const Vec3 xi = p.pos[i];
        const double mi = p.mass[i];
        double near_r = 0.0;
        // Particles within `radius` of i, with their separations, from a candidate block.
        auto gather = [&](double radius, CandidateBlock& block) {
          near.clear();
          const double r2max = radius * radius;
          block.distances(xi, box);
          const std::size_t nc = block.index.size();
          for (std::size_t k = 0; k < nc; ++k) {
            if (block.r2[k] >= r2max) continue;
            const int j = block.index[k];
            near.push_back({separation(box, xi, p.pos[j]), block.r2[k], j});
          }
          near_r = radius;
        };
        auto cover = [&](double h) {
          if (zeta * h <= near_r) return;
          const double want = 1.2 * zeta * h;
          if (want <= group_r) {
            gather(want, group_block);
          } else {  // h grew past the group's candidates: walk again for this particle
            own_cand.clear();
            tree.candidates(xi, xi, 1.25 * zeta * h, false, own_cand);
            own_block.fill(own_cand, p);
            gather(1.25 * zeta * h, own_block);
          }
        };
        // All sums of particle i at trial h: density and dh-derivative for the solve, and
        // (so that a converged first iteration needs no second pass) div v, curl v and the
        // gravity grad-h sum.
        const Vec3 vi = p.vel[i];
        auto sums_at = [&](double h) {
          cover(h);
          DensitySums s;
          const double hinv = 1.0 / h, hi3 = hinv * hinv * hinv, hi4 = hi3 * hinv;
          const double r2max = zeta * zeta * h * h;
          for (const Near& nb : near) {
            if (nb.r2 >= r2max) continue;
            const int j = nb.j;
            const double r = std::sqrt(nb.r2);
            const double q = r * hinv;
            double w, dw;
            kernel_.w_dw(q, w, dw);
            const double mj = p.mass[j];
            s.rho += mj * w * hi3;
            s.drho_dh -= mj * (3.0 * w + q * dw) * hi4;
            ++s.n;
            if (j == i) continue;
            const double F = mj * dw * hi4 / r;  // m_j grad_i W_ij = F (x_i - x_j)
            const Vec3 vij = vi - p.vel[j];
            s.divv += dot(vij, nb.d) * F;
            s.curl += F * cross(vij, nb.d);
            if (s_.gravity_grad_h) s.dphidh += mj * kernel_.dphi_dh(q);
          }
          return s;
        };

        // Newton-Raphson on f(h) = rho_sum(h) - m (hfact/h)^3, safeguarded by a bracket
        // [lo, hi] that every evaluation tightens: f < 0 means h is too small.  When Newton
        // leaves the bracket (or is slow) the step bisects.  At most h_max_iterations
        // evaluations: a particle not converged by then is counted in DensityStats.
        // The sums of the last evaluated h are kept: it is within the tolerance of the root.
        double h = p.h[i] > 0 ? p.h[i] : 0.1;
        double lo = 0.0, hi_b = std::numeric_limits<double>::infinity();
        bool bisected = false, done = false;
        int it = 0;
        DensitySums s;
        for (;; ++it) {
          s = sums_at(h);
          const double rho_h = mi * std::pow(s_.hfact / h, 3);
          const double f = s.rho - rho_h;
          const double df = s.drho_dh + 3.0 * rho_h / h;
          if (f < 0) lo = std::max(lo, h); else hi_b = std::min(hi_b, h);
          // Newton's step if it stays in the bracket.  Not bracketed yet (the first steps
          // from a poor guess), also the fixed-point step h = hfact (m/rho(h))^(1/3) within a
          // factor 4, whichever goes further (from h 100x too small Newton alone grows h by
          // only 4/3 per step); bracketed and Newton outside it, bisection.
          const bool bracketed = std::isfinite(hi_b) && lo > 0;
          const double h_fp = s.rho > 0 ? s_.hfact * std::cbrt(mi / s.rho) : 4.0 * h;
          double h_new = df > 0 ? h - f / df : -1.0;
          const bool newton_in = h_new > lo && h_new < hi_b;
          if (!bracketed) {
            const double fp = f < 0 ? std::min(4.0 * h, std::max(1.26 * h, h_fp))
                                    : std::max(0.25 * h, std::min(0.79 * h, h_fp));
            if (!newton_in) h_new = fp;
            else h_new = f < 0 ? std::max(h_new, std::min(4.0 * h, h_fp)) : std::min(h_new, std::max(0.25 * h, h_fp));
          } else if (!newton_in) {
            bisected = bisected || it >= 1;
            h_new = 0.5 * (lo + hi_b);
          }
          done = std::abs(h_new - h) < s_.h_tolerance * h ||
                 (std::isfinite(hi_b) && hi_b - lo < s_.h_tolerance * h);
          if (done || it + 1 >= max_evals) break;
          h = h_new;
        }
        total_iter += it + 1;
        max_iter = std::max(max_iter, it + 1);
        if (bisected) ++total_bisect;
        if (!done) {
          ++total_unconv;
          my_unconverged.push_back(i);
        }

        const double hinv = 1.0 / h;
        const double rho = s.rho, drho_dh = s.drho_dh, dphidh = s.dphidh, divv = s.divv;
        const Vec3 curl = s.curl;
        const int nn = s.n;
        const double omega = 1.0 + h / (3.0 * rho) * drho_dh;
        const double old_divv = p.divv[i];
        p.h[i] = h;
        p.rho[i] = rho;
        p.omega[i] = omega;
        p.divv[i] = -divv / (omega * rho);
        p.curlv[i] = norm(curl) / (omega * rho);
        const double dt_own = act ? act->dt[i] : dt_prev;
        p.ddivv_dt[i] = dt_own > 0 ? (p.divv[i] - old_divv) / dt_own : 0.0;
        p.nneigh[i] = nn;
        // zeta_i = dh/drho sum_j m_j dphi_ij/dh,  dh/drho = -h/(3 rho),  dphi/dh = G dphi_dh(q)/h^2
        p.zeta[i] = s_.gravity_grad_h ? -h / (3.0 * rho) * s_.G * dphidh * hinv * hinv : 0.0;
        p.u[i] = eos_.internal_energy(rho, p.u[i]);
        p.pressure[i] = eos_.pressure(rho, p.u[i]);
        p.cs[i] = eos_.sound_speed(rho, p.u[i]);
        total_neigh += nn;
      }
    }
    if (!my_unconverged.empty()) {
#pragma omp critical(emden_unconverged)
      unconverged.insert(unconverged.end(), my_unconverged.begin(), my_unconverged.end());
    }
  }
  if (range.whole(p.size())) tree.refit(p, zeta);
  DensityStats st;
  st.iterations = total_iter;
  st.bisections = total_bisect;
  st.max_iterations = max_iter;
  st.mean_neighbours = total_solved ? static_cast<double>(total_neigh) / total_solved : 0.0;
  st.solved = total_solved;
  st.neighbours = total_neigh;
  st.unconverged = total_unconv;
  std::sort(unconverged.begin(), unconverged.end());
  for (std::size_t k = 0; k < std::min<std::size_t>(5, unconverged.size()); ++k)
    st.unconverged_ids.push_back(p.id[unconverged[k]]);
  return st;
}

using hydro_detail::ForceRecord;

namespace {
// *a = min(*a, v) atomically: the result does not depend on the order of the updates.
inline void atomic_min(int* a, int v) {
  int cur = __atomic_load_n(a, __ATOMIC_RELAXED);
  while (v < cur && !__atomic_compare_exchange_n(a, &cur, v, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}
}  // namespace

void Hydro::forces(Particles& p, const Octree& tree, const ActiveSet* act, WorkRange range) const {
  const double zeta = kernel_.support();
  const Box& box = tree.box();
  const std::vector<int>& groups = tree.groups();
  const int ngroups = static_cast<int>(groups.size());
  const bool evolve_u = eos_.evolves_u();
  const int n = static_cast<int>(p.size());
  std::vector<ForceRecord>& rec = records_;
  rec.resize(p.size());
  const Vec3* pos = p.pos.data();
  const Vec3* vel = p.vel.data();
  const double *h = p.h.data(), *rho = p.rho.data(), *cs = p.cs.data(), *u = p.u.data();
  const double *pressure = p.pressure.data(), *mass = p.mass.data();
  const bool limiter = act && act->time_bin && act->limiter_levels >= 0;

#pragma omp parallel
  {
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) {
      ForceRecord& r = rec[i];
      r.hinv = 1.0 / p.h[i];
      r.h4inv = r.hinv * r.hinv * r.hinv * r.hinv;
      const double rho_i = p.rho[i];
      r.q_fac = 1.0 / (p.omega[i] * rho_i * rho_i);
      r.p_term = p.pressure[i] * r.q_fac;
      r.alpha = p.alpha[i];
      if (s_.balsara) {  // Balsara (1995): |div v| / (|div v| + |curl v| + 1e-4 c/h)
        const double dv = std::abs(p.divv[i]);
        r.alpha *= dv / (dv + p.curlv[i] + 1e-4 * p.cs[i] * r.hinv + 1e-300);
      }
      r.zeta_om = p.zeta[i] / p.omega[i];
    }

    std::vector<int> cand;
    CandidateBlock block;
    std::vector<double> support2;  // (zeta h_j)^2 of each candidate
    cand.reserve(2048);
#pragma omp for schedule(dynamic, 4)
    for (int gi = 0; gi < ngroups; ++gi) {
      const TreeNode& group = tree.nodes()[groups[gi]];
      if (!range.has(static_cast<std::size_t>(group.begin))) continue;  // another rank's group
      const GroupClock clock(range, act ? act->active : nullptr, group.begin, group.begin + group.count);
      double group_r = 0.0;
      for (int i = group.begin; i < group.begin + group.count; ++i)
        if (!act || act->active[i]) group_r = std::max(group_r, zeta * p.h[i]);
      if (group_r == 0.0) continue;  // no active particle in this group
      Vec3 gmin = group.bmin, gmax = group.bmax;
      if (act) active_bounds(p, *act, group, gmin, gmax);
      cand.clear();
      tree.candidates(gmin, gmax, group_r, true, cand);
      block.fill(cand, p);
      support2.resize(cand.size());
      for (std::size_t k = 0; k < cand.size(); ++k) support2[k] = zeta * zeta * h[cand[k]] * h[cand[k]];
      const std::size_t nc = cand.size();

      for (int i = group.begin; i < group.begin + group.count; ++i) {
        if (act && !act->active[i]) continue;
        const ForceRecord& a = rec[i];
        const Vec3 pos_i = pos[i], vel_i = vel[i];
        const double h_i = h[i], rho_i = rho[i], cs_i = cs[i], u_i = u[i], pressure_i = pressure[i];
        const int bin_i = limiter ? act->time_bin[i] : 0;
        int nb_min_bin = std::numeric_limits<int>::max();
        const double ri2max = zeta * zeta * h_i * h_i;
        Vec3 acc, acc_gh;
        double dudt_pdv = 0.0, dudt_visc = 0.0, dudt_cond = 0.0, vsig_max = cs_i;
        block.distances(pos_i, box);
        for (std::size_t k = 0; k < nc; ++k) {
          const double r2c = block.r2[k];
          const double rj2max = support2[k];
          if (r2c >= ri2max && r2c >= rj2max) continue;
          const int j = cand[k];
          if (j == i) continue;
          if (limiter) {
            const int bin_j = act->time_bin[j];
            nb_min_bin = std::min(nb_min_bin, bin_j);
            if (!act->active[j] && bin_j > bin_i + act->limiter_levels)
              atomic_min(&act->wake_bin[j], bin_i + act->limiter_levels);
          }
          const ForceRecord& b = rec[j];
          const double mass_j = mass[j];
          const Vec3 d = separation(box, pos_i, pos[j]);
          const double r2 = norm2(d);
          const double r = std::sqrt(r2);
          const double rinv = 1.0 / r;
          // grad_i W_ij(h) = F(h) * d with F = w'(q) / (h^4 r)
          const double Fi = r2 < ri2max ? kernel_.dw(r * a.hinv) * a.h4inv * rinv : 0.0;
          const double Fj = r2 < rj2max ? kernel_.dw(r * b.hinv) * b.h4inv * rinv : 0.0;
          const Vec3 vij = vel_i - vel[j];
          const double vd = dot(vij, d);
          const double w = vd * rinv;  // v_ij . rhat_ij
          double qi = 0.0, qj = 0.0;
          if (w < 0.0) {
            qi = -0.5 * rho_i * (a.alpha * cs_i - s_.beta * w) * w;
            qj = -0.5 * rho[j] * (b.alpha * cs[j] - s_.beta * w) * w;
          }
          const double Ai = a.p_term + qi * a.q_fac;
          const double Aj = b.p_term + qj * b.q_fac;
          acc -= (mass_j * (Ai * Fi + Aj * Fj)) * d;
          if (s_.gravity_grad_h) acc_gh -= (mass_j * 0.5 * (a.zeta_om * Fi + b.zeta_om * Fj)) * d;
          const double vdotgrad = vd * Fi;  // v_ij . grad_i W_ij(h_i)
          dudt_pdv += mass_j * a.p_term * vdotgrad;
          dudt_visc += mass_j * qi * a.q_fac * vdotgrad;
          if (s_.conductivity && evolve_u) {
            const double rhobar = 0.5 * (rho_i + rho[j]);
            const double vsig_u = s_.conductivity_pressure_signal
                                      ? std::sqrt(std::abs(pressure_i - pressure[j]) / rhobar)
                                      : std::abs(w);
            // Fbar r = 1/2 (F_i + F_j) r  (scalar kernel derivative, negative)
            const double Fbar = 0.5 * (Fi + Fj) * r;
            dudt_cond += mass_j * s_.alpha_u * vsig_u * (u_i - u[j]) * Fbar / rhobar;
          }
          vsig_max = std::max(vsig_max, cs_i + cs[j] - s_.beta * std::min(w, 0.0));
        }
        // Total acceleration: hydro + gravity (computed before) + grad-h gravity term.
        p.acc_grav[i] += acc_gh;
        p.acc[i] = acc + p.acc_grav[i];
        // A non-evolving EOS fixes u(rho) (the pdV part); dudt then holds the viscous and
        // conductive heating the EOS discards, for the E_lost column of energy.txt.
        p.dudt[i] = evolve_u ? dudt_pdv + dudt_visc + dudt_cond : dudt_visc + dudt_cond;
        p.vsig_max[i] = vsig_max;
        if (limiter) act->neighbour_min_bin[i] = nb_min_bin;
      }
    }
  }
}

void Hydro::update_viscosity_switch(Particles& p, double dt_global, const ActiveSet* act) const {
  const std::size_t n = p.size();
  switch (s_.viscosity_switch) {
    case ViscositySwitch::None:
      for (std::size_t i = 0; i < n; ++i)
        if (!act || act->active[i]) p.alpha[i] = s_.alpha, p.dalpha_dt[i] = 0.0;
      break;
    case ViscositySwitch::MorrisMonaghan:
      // d alpha/dt = -(alpha - alpha_min)/tau + max(-div v, 0) (alpha_max - alpha), tau = h/(l c)
      for (std::size_t i = 0; i < n; ++i) {
        if (act && !act->active[i]) continue;
        const double tau = p.h[i] / (s_.decay * std::max(p.cs[i], 1e-300));
        const double source = std::max(-p.divv[i], 0.0) * (s_.alpha_max - p.alpha[i]);
        p.dalpha_dt[i] = -(p.alpha[i] - s_.alpha_min) / tau + source;
      }
      break;
    case ViscositySwitch::CullenDehnen:
      // Cullen & Dehnen (2010, MNRAS 408, 669), eqs. 13-16: the shock indicator is the rate
      // at which the flow becomes convergent, A = xi max(-d(div v)/dt, 0), limited in shear
      // flows by xi = (div v)^2 / ((div v)^2 + |curl v|^2) (a Balsara-type weight in place of
      // their R-weighted estimate).  alpha jumps up to alpha_loc and decays on tau = h/(l v_sig).
      #pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < n; ++i) {
        if (act && !act->active[i]) continue;
        const double dt = act ? act->dt[i] : dt_global;
        const double h = p.h[i];
        const double dv2 = p.divv[i] * p.divv[i], cv2 = p.curlv[i] * p.curlv[i];
        const double xi = dv2 / (dv2 + cv2 + 1e-300);
        const double A = xi * std::max(-p.ddivv_dt[i], 0.0);
        const double vsig = std::max(p.cs[i], 1e-300);
        const double alpha_loc =
            std::max(s_.alpha_min, s_.alpha_max * h * h * A / (vsig * vsig + h * h * A));
        if (alpha_loc > p.alpha[i]) {
          p.alpha[i] = alpha_loc;
        } else {
          const double tau = h / (s_.decay * vsig);
          p.alpha[i] = alpha_loc + (p.alpha[i] - alpha_loc) * std::exp(-dt / tau);
        }
        p.dalpha_dt[i] = 0.0;
      }
      break;
  }
}

}  // namespace emden
