// Hierarchical block time steps on an integer time line (as GADGET-4 and SWIFT; Springel
// 2005, sec. 4; Schaller et al. 2024, SWIFT, sec. 6).
//
// The run is cut into segments that end at its output times (the next snapshot, restart
// file, energy row or time.end, whichever comes first).  A segment [t0, t1] is 2^48 ticks
// and a particle's step is at most 2^b ticks (its time bin b, 0 <= b <= 48) and ends on a
// multiple of 2^b, so every step ends on the segment's end; times are
// t0 + ticks * (t1 - t0) / 2^48: no floating-point time is accumulated, and every particle
// is synchronised at every output time.
//
// A step of bin b ends on a multiple of 2^b ticks: a particle whose step grows at a tick
// that is not a multiple of its new length takes the remainder first (GADGET-4 and SWIFT
// keep it on its old step until such a multiple instead; here a woken particle, whose new
// step starts wherever its neighbour's does, is not held to the shortest bin that divides
// that tick).  Saitoh & Makino (2009)
// limiter, applied to the new steps (integrate/limiter.hpp): no step longer than
// time.limiter_factor times the new or current step of any neighbour, and a particle in
// the middle of a step that a neighbour's new step makes too long is woken up (Durier &
// Dalla Vecchia 2012, MNRAS 419, 465): its step ends at once, at the synchronisation point
// where the neighbour's new step starts (cut_step_short), and it gets density, forces and
// a new step there.
#pragma once

#include <cmath>
#include <cstdint>

#include "integrate/timestep.hpp"

namespace emden {

struct BlockTimeline {
  static constexpr int kMaxBin = 48;
  static constexpr std::int64_t kSpan = std::int64_t(1) << kMaxBin;  // ticks per segment

  bool open = false;        // a segment is in progress
  double t0 = 0, t1 = 0;    // its start and end (code time)
  std::int64_t ti = 0;      // the current tick
  std::int64_t active_since_build = 0;  // particle updates since the tree was last rebuilt

  void begin(double from, double to) {
    open = true;
    t0 = from;
    t1 = to;
    ti = 0;
  }
  double tick() const { return (t1 - t0) / static_cast<double>(kSpan); }
  // The time of tick k; the segment's end exactly at k = kSpan.
  double time_of(std::int64_t k) const {
    return k >= kSpan ? t1 : t0 + (t1 - t0) * (static_cast<double>(k) / static_cast<double>(kSpan));
  }
  // The largest bin b <= kMaxBin whose step 2^b ticks is at most dt; -1 if dt < one tick.
  int bin_for(double dt) const {
    const double tk = tick();
    if (!(dt >= tk)) return -1;
    int b = std::min(kMaxBin, std::ilogb(dt / tk));
    while (b < kMaxBin && std::ldexp(tk, b + 1) <= dt) ++b;
    while (b > 0 && std::ldexp(tk, b) > dt) --b;
    return b;
  }
  // The end of a step of bin b that starts at tick k: the next multiple of 2^b after k, so
  // that every step ends on a multiple of its own length (and the segment's end, 2^48, on
  // every bin).  From a tick that is a multiple of 2^b that is k + 2^b; from one that is
  // not (a particle whose step grows, or one woken up, at a synchronisation point of a
  // shorter bin) the first step is the shorter remainder, never longer than 2^b.
  static std::int64_t step_end(std::int64_t k, int b) { return ((k >> b) + 1) << b; }
};

struct BlockSettings {
  TimestepCriteria criteria;
  int limiter_levels = 1;   // log2(time.limiter_factor); < 0: no limiter
  double dt_min = 0.0;      // a step below this is a time-step collapse
  // The tree is rebuilt (particles re-sorted along the Morton curve) once the particle
  // updates since the last rebuild reach this fraction of N; in between it is refitted
  // (bounding boxes, support radii and multipoles of the drifted particles).
  double rebuild_fraction = 0.05;
};

// A particle's step [tb, te] cut short to end at t1 (a wake-up by the limiter; Durier &
// Dalla Vecchia 2012, sec. 3): the opening half kick, given for the whole step, is corrected
// to the step taken, v_half += a (t1 - te) / 2 (u_half likewise), and the drift since tb,
// made with the old v_half, with it: x += (t1 - tb) a (t1 - te) / 2.  Under a constant
// acceleration the particle is then where the leapfrog step [tb, t1] puts it.  Returns the
// kick's change of time, (t1 - te) / 2 (the heating a non-evolving EOS discards changes by
// m du/dt times it).
inline double cut_step_short(Particles& p, std::size_t i, double tb, double te, double t1, bool evolve_u) {
  const double shorten = 0.5 * ((t1 - tb) - (te - tb));
  p.pos[i] += ((t1 - tb) * shorten) * p.acc[i];
  p.vel_half[i] += shorten * p.acc[i];
  if (evolve_u) p.u_half[i] += shorten * p.dudt[i];
  return shorten;
}

// What one block step did.
struct BlockStepReport {
  std::size_t active = 0;   // particles whose step ended (and got new forces)
  std::size_t woken = 0;    // particles woken up by the limiter (their step cut to end here)
  double dt_sync = 0;       // time from the previous synchronisation point
  double time = 0;          // the time reached
  double dt_min_step = 0;   // the shortest particle step in progress at the start
  double energy_lost = 0;   // heating a non-evolving EOS discarded in this step (sum m du)
  bool rebuilt = false;     // the tree was rebuilt
};

}  // namespace emden
