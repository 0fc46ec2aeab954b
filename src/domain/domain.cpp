#include "domain/domain.hpp"

#include <algorithm>

#include "gravity/gravity.hpp"

namespace emden {

WorkRange Domain::range(const unsigned char* active) {
  if (comm_.size() == 1) return WorkRange{};
  WorkRange r{begin(), end()};
  cost_.resize(p_.size(), 0.0);
  for (std::size_t i = r.begin; i < r.end; ++i)
    if (!active || active[i]) cost_[i] = 0.0;
  r.cost = cost_.data();
  return r;
}

void Domain::divide_work(const unsigned char* active) {
  const int k = comm_.size();
  const std::size_t n = p_.size();
  cuts_.clear();
  if (k == 1) return;
  // Measured costs where every selected particle has one; equal weights otherwise (the
  // first evaluation, a restart).
  cost_.resize(n, 0.0);
  bool measured = true;
  for (std::size_t i = 0; i < n && measured; ++i)
    if ((!active || active[i]) && !(cost_[i] > 0)) measured = false;
  const double* cost = measured ? cost_.data() : nullptr;
  // Candidate cuts: the starts of gravity target groups (octree-group boundaries too).
  const std::vector<int> starts = Gravity::group_starts(tree_);
  // Work up to each candidate, summed in particle order (the same on every rank).
  std::vector<double> below(starts.size() + 1, 0.0);
  double w = 0.0;
  std::size_t s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    while (s < starts.size() && static_cast<std::size_t>(starts[s]) == i) below[s++] = w;
    if (!active || active[i]) w += cost ? cost[i] : 1.0;
  }
  cuts_.assign(k + 1, n);
  cuts_[0] = 0;
  // Piece r ends at the first candidate whose work below reaches r/k of the total.
  std::size_t c = 0;
  for (int r = 1; r < k; ++r) {
    const double target = w * r / k;
    while (c < starts.size() && below[c] < target) ++c;
    cuts_[r] = c < starts.size() ? static_cast<std::size_t>(starts[c]) : n;
    cuts_[r] = std::max(cuts_[r], cuts_[r - 1]);
  }
}

void Domain::exchange(const unsigned char* active, const Fields& f) {
  const int k = comm_.size();
  if (k == 1) return;
  const std::size_t per = f.scalars.size() + 3 * f.vectors.size() + f.ints.size();
  auto selected = [&](std::size_t i) { return !active || active[i]; };
  // What every rank sends is known to all: its piece's selected particles.
  std::vector<long long> counts(k, 0);
  for (int r = 0; r < k; ++r) {
    long long c = 0;
    for (std::size_t i = cuts_[r]; i < cuts_[r + 1]; ++i) c += selected(i);
    counts[r] = c * static_cast<long long>(per);
  }
  const int me = comm_.rank();
  buf_.clear();
  buf_.reserve(static_cast<std::size_t>(counts[me]));
  for (std::size_t i = cuts_[me]; i < cuts_[me + 1]; ++i) {
    if (!selected(i)) continue;
    for (auto* a : f.scalars) buf_.push_back((*a)[i]);
    for (auto* a : f.vectors) {
      buf_.push_back((*a)[i].x);
      buf_.push_back((*a)[i].y);
      buf_.push_back((*a)[i].z);
    }
    for (int* a : f.ints) buf_.push_back(static_cast<double>(a[i]));  // exact for int
  }
  long long total = 0;
  for (long long c : counts) total += c;
  all_.resize(static_cast<std::size_t>(total));
  comm_.allgatherv(buf_.data(), counts, all_.data());
  std::size_t at = 0;
  for (int r = 0; r < k; ++r) {
    if (r == me) {
      at += static_cast<std::size_t>(counts[r]);
      continue;
    }
    for (std::size_t i = cuts_[r]; i < cuts_[r + 1]; ++i) {
      if (!selected(i)) continue;
      for (auto* a : f.scalars) (*a)[i] = all_[at++];
      for (auto* a : f.vectors) {
        (*a)[i].x = all_[at];
        (*a)[i].y = all_[at + 1];
        (*a)[i].z = all_[at + 2];
        at += 3;
      }
      for (int* a : f.ints) a[i] = static_cast<int>(all_[at++]);
    }
  }
}

}  // namespace emden
