// Hierarchical block time steps on an integer time line (as GADGET-4 and SWIFT; Springel
// 2005, sec. 4; Schaller et al. 2024, SWIFT, sec. 6).
//
// The run is cut into segments that end at its output times (the next snapshot, restart
// file, energy row or time.end, whichever comes first).  A segment [t0, t1] is 2^48 ticks
// and a particle's step is 2^b ticks (its time bin b, 0 <= b <= 48), so every step ends on
// the segment's end and times are t0 + ticks * (t1 - t0) / 2^48: no floating-point time is
// accumulated, and every particle is synchronised at every output time.
//
// A step starts only on a multiple of its own length: a particle moves to a longer step
// only where it is synchronised with it, to a shorter one at once.  Saitoh & Makino (2009)
// limiter: no step longer than time.limiter_factor times the shortest step among the
// particle's neighbours, and a particle whose neighbour's step is more than that factor
// shorter is woken up (Durier & Dalla Vecchia 2012, MNRAS 419, 465): its step ends at the
// next multiple of (its neighbour's step x the factor), with the opening half kick
// corrected to the shortened step.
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
  // The longest step that may start at tick k: 2^b ticks with k a multiple of 2^b.
  static int aligned_bin(std::int64_t k) {
    if (k == 0) return kMaxBin;
    int b = 0;
    while (b < kMaxBin && ((k >> b) & 1) == 0) ++b;
    return b;
  }
};

struct BlockSettings {
  TimestepCriteria criteria;
  int limiter_levels = 2;   // log2(time.limiter_factor); < 0: no limiter
  double dt_min = 0.0;      // a step below this is a time-step collapse
  // The tree is rebuilt (particles re-sorted along the Morton curve) once the particle
  // updates since the last rebuild reach this fraction of N; in between it is refitted
  // (bounding boxes, support radii and multipoles of the drifted particles).
  double rebuild_fraction = 0.05;
};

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
