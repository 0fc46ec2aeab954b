// Domain's distributed state (domain.hpp, "Distributed state"): the global Morton sort and
// the migration of particles to their pieces, the tree's boxes from the leaves' owners, and
// the halo copies of other ranks' leaves.
//
// Communication, per rank (measured: Comm::sent_bytes): migration sends each particle that
// changes rank once, every field of the registry; the global sort all-gathers 8 bytes of
// key per particle (and 8 of measured cost); every refit all-gathers 7 doubles per leaf
// (the boxes and supports); halos send the named fields of each leaf another rank's walks
// reach, once when fetched and once per update.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "domain/domain.hpp"
#include "gravity/gravity.hpp"

namespace emden {

namespace {

// The registry's fields in `set`, one flag per field in the list's order.
std::vector<char> field_mask(const Particles& p, FieldSet set) {
  std::vector<char> mask;
  p.for_each_field([&](const FieldInfo& f, const auto&) { mask.push_back(set.contains(f.id)); });
  return mask;
}

std::size_t record_bytes(const Particles& p, const std::vector<char>& mask) {
  std::size_t b = 0, f = 0;
  p.for_each_field([&](const FieldInfo&, const auto& a) {
    if (mask[f++]) b += sizeof(a[0]);
  });
  return b;
}

// Appends particle i's selected fields to out (bytes, registry order).
void pack_to(const Particles& p, const std::vector<char>& mask, std::size_t i, unsigned char*& out);
void pack(const Particles& p, const std::vector<char>& mask, std::size_t i, std::vector<unsigned char>& out,
          std::size_t bytes) {
  const std::size_t at = out.size();
  out.resize(at + bytes);
  unsigned char* o = out.data() + at;
  pack_to(p, mask, i, o);
}

// Writes particle i's selected fields at out (advanced past them).
void pack_to(const Particles& p, const std::vector<char>& mask, std::size_t i, unsigned char*& out) {
  std::size_t f = 0;
  p.for_each_field([&](const FieldInfo&, const auto& a) {
    if (!mask[f++]) return;
    std::memcpy(out, &a[i], sizeof(a[0]));
    out += sizeof(a[0]);
  });
}

// Reads particle i's selected fields from in (advanced past them).
void unpack(Particles& p, const std::vector<char>& mask, std::size_t i, const unsigned char*& in) {
  std::size_t f = 0;
  p.for_each_field([&](const FieldInfo&, auto& a) {
    if (!mask[f++]) return;
    using T = typename std::decay_t<decltype(a)>::value_type;
    std::memcpy(&a[i], in, sizeof(T));
    in += sizeof(T);
  });
}

template <class T>
void append_bytes(std::vector<unsigned char>& out, const T& v) {
  const std::size_t at = out.size();
  out.resize(at + sizeof(T));
  std::memcpy(out.data() + at, &v, sizeof(T));
}
template <class T>
T read_bytes(const unsigned char*& in) {
  T v;
  std::memcpy(&v, in, sizeof(T));
  in += sizeof(T);
  return v;
}

}  // namespace

int Domain::owner_of_leaf(int leaf_index) const {
  return static_cast<int>(std::upper_bound(leaf_piece_.begin(), leaf_piece_.end(), leaf_index) - leaf_piece_.begin()) -
         1;
}

void Domain::distribute(double support_ratio, const std::vector<std::vector<double>*>& extra) {
  distribute_impl(support_ratio, extra, nullptr, 0.0);
}

void Domain::distribute_from_keys(double support_ratio, const Vec3& root_center, double root_half) {
  distribute_impl(support_ratio, {}, &root_center, root_half);
}

bool Domain::rebalance_if_needed(double support_ratio) {
  if (!distributed_) return false;
  // the work measured since the last balance: the largest rank's against the mean
  std::vector<double> all(comm_.size());
  comm_.allgatherv(&work_since_balance_, std::vector<long long>(comm_.size(), 1), all.data());
  double sum = 0.0, most = 0.0;
  for (double x : all) sum += x, most = std::max(most, x);
  ++steps_since_balance_;
  const double mean = sum / comm_.size();
  const bool due = steps_since_balance_ >= kBalanceSteps && mean > 0 && most > (1.0 + kImbalance) * mean;
  if (!due) return false;
  // the same tree (its keys and root cell: the results do not change), new pieces
  distribute_impl(support_ratio, {}, &tree_.root_center(), tree_.root_half());
  ++rebalances_;
  return true;
}

void Domain::keep_slice() {
  const int K = comm_.size(), r = comm_.rank();
  if (K == 1 || distributed_ || sliced_total_) return;
  const std::size_t n = p_.size();
  const std::size_t a = n * static_cast<std::size_t>(r) / K, b = n * static_cast<std::size_t>(r + 1) / K;
  std::vector<long long> rows(b - a);
  for (std::size_t k = 0; k < rows.size(); ++k) rows[k] = static_cast<long long>(a + k);
  Particles q;
  q.resize(rows.size());
  q.copy_rows(p_, rows);
  std::swap(p_, q);
  cost_.clear();
  distributed_ = false;  // (until distribute())
}

Particles Domain::gather_all() const {
  const int K = comm_.size();
  if (K == 1 || !distributed_) return p_;
  std::vector<long long> counts(K);
  for (int r = 0; r < K; ++r) counts[r] = static_cast<long long>(piece_[r + 1] - piece_[r]);
  Particles all;
  all.resize(n_global_);
  std::size_t f = 0;
  std::vector<const void*> src;
  p_.for_each_field([&](const FieldInfo&, const auto& arr) { src.push_back(arr.data()); });
  all.for_each_field([&](const FieldInfo&, auto& arr) {
    using T = typename std::decay_t<decltype(arr)>::value_type;
    comm_.allgatherv_bytes(src[f++], counts, sizeof(T), arr.data());
  });
  comm_.count_sent(Comm::kResults, static_cast<double>(record_bytes(p_, field_mask(p_, FieldSet::all()))) * own_ * (K - 1));
  return all;
}

void Domain::distribute_impl(double support_ratio, const std::vector<std::vector<double>*>& extra,
                             const Vec3* root_center, double root_half) {
  const int K = comm_.size(), me = comm_.rank();
  if (distributed_) drop_halo();
  distributed_ = true;
  const std::size_t n = p_.size();
  const double inf = std::numeric_limits<double>::infinity();

  // ---- the root cell of all particles (exact minima and maxima)
  Vec3 lo(inf, inf, inf), hi(-inf, -inf, -inf);
  if (box_.periodic) {
    if (!root_center)  // (the stored tree's particles stay where they are, as rebuild_from_keys leaves them)
      for (std::size_t i = 0; i < n; ++i) p_.pos[i] = box_.wrap(p_.pos[i]);
  } else {
    for (const Vec3& x : p_.pos)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], x[k]);
        hi[k] = std::max(hi[k], x[k]);
      }
  }
  double ext[6] = {lo.x, lo.y, lo.z, -hi.x, -hi.y, -hi.z};
  comm_.allreduce_min(ext, 6);
  lo = Vec3(ext[0], ext[1], ext[2]);
  hi = Vec3(-ext[3], -ext[4], -ext[5]);
  Vec3 center;
  double half;
  if (root_center) {  // the stored tree: its keys and root cell
    center = *root_center;
    half = root_half;
  } else {
    Octree::root_cell(box_, lo, hi, center, half);
    p_.tree_key.resize(n);
    for (std::size_t i = 0; i < n; ++i) p_.tree_key[i] = Octree::morton_key(p_.pos[i], center, half);
  }

  // ---- every key, in the previous global order (the ranks' slices in rank order)
  std::vector<long long> counts(K, 0);
  {
    const long long mine = static_cast<long long>(n);
    comm_.allgatherv_bytes(&mine, std::vector<long long>(K, 1), sizeof(long long), counts.data());
  }
  long long N = 0, old_first = 0;
  for (int r = 0; r < K; ++r) {
    if (r < me) old_first += counts[r];
    N += counts[r];
  }
  std::vector<std::uint64_t> keys(static_cast<std::size_t>(N));
  comm_.allgatherv_bytes(p_.tree_key.data(), counts, sizeof(std::uint64_t), keys.data());
  comm_.count_sent(Comm::kTree, 8.0 * static_cast<double>(n) * (K - 1));
  std::vector<std::size_t> order;
  Octree::stable_key_order(keys, order);
  {
    std::vector<std::uint64_t> sorted(keys.size());
    for (std::size_t k = 0; k < order.size(); ++k) sorted[k] = keys[order[k]];
    keys.swap(sorted);
  }
  tree_.cut_from_keys(keys, box_, center, half);
  std::vector<std::uint64_t>().swap(keys);

  // ---- pieces of equal measured cost, cut at gravity-group starts
  cost_.resize(n, 0.0);
  int measured = 1;
  for (std::size_t i = 0; i < n && measured; ++i) measured = cost_[i] > 0;
  comm_.allreduce_min(&measured, 1);
  std::vector<double> weight;
  if (measured) {
    // a particle's expected work per unit time: its cost once per step of 2^bin ticks
    std::vector<double> rate(n);
    for (std::size_t i = 0; i < n; ++i) rate[i] = cost_[i] * std::ldexp(1.0, -p_.time_bin[i]);
    std::vector<double> all(static_cast<std::size_t>(N));
    comm_.allgatherv(rate.data(), counts, all.data());
    comm_.count_sent(Comm::kTree, 8.0 * static_cast<double>(n) * (K - 1));
    weight.resize(all.size());
    for (std::size_t k = 0; k < order.size(); ++k) weight[k] = all[order[k]];
  }
  const std::vector<int> starts = Gravity::group_starts(tree_);
  {
    std::vector<double> below(starts.size() + 1, 0.0);
    double w = 0.0;
    std::size_t s = 0;
    for (std::size_t k = 0; k < static_cast<std::size_t>(N); ++k) {
      while (s < starts.size() && static_cast<std::size_t>(starts[s]) == k) below[s++] = w;
      w += measured ? weight[k] : 1.0;
    }
    piece_.assign(K + 1, static_cast<std::size_t>(N));
    piece_[0] = 0;
    std::size_t c = 0;
    for (int r = 1; r < K; ++r) {
      const double target = w * r / K;
      while (c < starts.size() && below[c] < target) ++c;
      piece_[r] = c < starts.size() ? static_cast<std::size_t>(starts[c]) : static_cast<std::size_t>(N);
      piece_[r] = std::max(piece_[r], piece_[r - 1]);
    }
  }
  std::vector<double>().swap(weight);

  // ---- migration: the particles whose new place lies in another rank's piece move there
  // (every field of the registry, their cost and the extra arrays); the others are only
  // reordered here
  std::vector<std::size_t> place(static_cast<std::size_t>(N));  // old global index -> new
  for (std::size_t k = 0; k < order.size(); ++k) place[order[k]] = k;
  std::vector<std::size_t>().swap(order);
  const std::size_t mine = piece_[me + 1] - piece_[me];
  const std::vector<char> all_fields = field_mask(p_, FieldSet::all());
  const std::size_t rec = 8 + record_bytes(p_, all_fields) + 8 * (1 + extra.size());
  std::vector<long long> from(mine, -1);  // new local index -> the old one here (-1: arrives)
  std::vector<int> dest(n);
  std::vector<std::size_t> nsend(K, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t k = place[static_cast<std::size_t>(old_first) + i];
    dest[i] = static_cast<int>(std::upper_bound(piece_.begin(), piece_.end(), k) - piece_.begin()) - 1;
    if (dest[i] == me) from[k - piece_[me]] = static_cast<long long>(i);
    else ++nsend[dest[i]];
  }
  std::vector<std::vector<unsigned char>> send(K), recv;
  std::vector<unsigned char*> at(K);
  for (int r = 0; r < K; ++r) {
    send[r].resize(nsend[r] * rec);
    at[r] = send[r].data();
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (dest[i] == me) continue;
    unsigned char*& out = at[dest[i]];
    const std::uint64_t k = place[static_cast<std::size_t>(old_first) + i];
    std::memcpy(out, &k, 8);
    out += 8;
    pack_to(p_, all_fields, i, out);
    std::memcpy(out, &cost_[i], 8);
    out += 8;
    for (const std::vector<double>* e : extra) {
      std::memcpy(out, &(*e)[i], 8);
      out += 8;
    }
  }
  std::vector<std::size_t>().swap(place);
  std::vector<int>().swap(dest);
  comm_.alltoallv_bytes(send, recv, Comm::kMigration);
  send.clear();
  Particles q;
  q.resize(mine);
  q.copy_rows(p_, from);  // the staying particles
  std::vector<double> cost(mine, 0.0);
  std::vector<std::vector<double>> ex(extra.size(), std::vector<double>(mine));
  std::size_t got = 0;
  for (std::size_t k = 0; k < mine; ++k)
    if (from[k] >= 0) {
      cost[k] = cost_[from[k]];
      for (std::size_t e = 0; e < extra.size(); ++e) ex[e][k] = (*extra[e])[from[k]];
      ++got;
    }
  for (int r = 0; r < K; ++r) {
    const unsigned char* in = recv[r].data();
    const std::size_t m = recv[r].size() / rec;
    for (std::size_t t = 0; t < m; ++t) {
      const std::size_t i = read_bytes<std::uint64_t>(in) - piece_[me];
      unpack(q, all_fields, i, in);
      cost[i] = read_bytes<double>(in);
      for (auto& e : ex) e[i] = read_bytes<double>(in);
    }
    got += m;
  }
  if (got != mine) throw std::logic_error("Domain::distribute: particles lost in the migration");
  recv.clear();
  std::swap(p_, q);
  cost_.swap(cost);
  for (std::size_t e = 0; e < extra.size(); ++e) extra[e]->swap(ex[e]);
  own_ = mine;
  n_global_ = static_cast<std::size_t>(N);
  sliced_total_ = 0;
  work_since_balance_ = 0.0;
  steps_since_balance_ = 0;

  // ---- this rank's leaves, each rank's first leaf, the tree's view of the particles here
  const std::vector<int>& leaves = tree_.leaves();
  const std::vector<TreeNode>& nodes = tree_.nodes();
  leaf_piece_.assign(K + 1, static_cast<int>(leaves.size()));
  for (int r = 0; r <= K; ++r) {
    const std::size_t first = piece_[r];
    leaf_piece_[r] = static_cast<int>(
        std::partition_point(leaves.begin(), leaves.end(),
                             [&](int l) { return static_cast<std::size_t>(nodes[l].begin) < first; }) -
        leaves.begin());
  }
  // (every piece starts at a leaf: no leaf, so no walk or moment, is split between ranks)
  for (int r = 0; r < K; ++r)
    if (leaf_piece_[r] < static_cast<int>(leaves.size()) &&
        static_cast<std::size_t>(nodes[leaves[leaf_piece_[r]]].begin) != piece_[r] && piece_[r] < piece_[r + 1])
      throw std::logic_error("Domain::distribute: a piece does not start at a leaf");
  leaf0_ = leaf_piece_[me];
  leaf1_ = leaf_piece_[me + 1];
  halo_from_.assign(K, {});
  exported_.assign(K, {});
  leaf_at_.assign(leaves.size(), -1);
  update_view();
  refit_distributed(support_ratio);
}

void Domain::update_view() {
  const std::vector<TreeNode>& nodes = tree_.nodes();
  const std::vector<int>& gb = tree_.global_begin();
  const std::size_t nn = nodes.size();
  auto global_begin = [&](std::size_t k) { return gb.empty() ? nodes[k].begin : gb[k]; };
  std::vector<int> b(nn, Octree::kAbsent);
  const std::vector<int>& leaves = tree_.leaves();
  const long long F = static_cast<long long>(piece_[comm_.rank()]);
  for (int li = leaf0_; li < leaf1_; ++li) b[leaves[li]] = static_cast<int>(global_begin(leaves[li]) - F);
  for (int q = 0; q < comm_.size(); ++q)
    for (int li : halo_from_[q]) b[leaves[li]] = static_cast<int>(leaf_at_[li]);
  // An internal node is held where all its children are, one after another.
  for (std::size_t ii = nn; ii-- > 0;) {
    const TreeNode& n = nodes[ii];
    if (n.leaf) continue;
    int first = Octree::kAbsent;
    long long expect = -1;
    bool ok = true;
    for (int c = static_cast<int>(ii) + 1; c < n.next && ok; c = nodes[c].next) {
      if (b[c] == Octree::kAbsent || (expect >= 0 && b[c] != expect)) ok = false;
      if (first == Octree::kAbsent) first = b[c];
      expect = static_cast<long long>(b[c]) + nodes[c].count;
    }
    b[ii] = ok ? first : Octree::kAbsent;
  }
  tree_.set_local_view(b);
}

void Domain::refit_distributed(double support_ratio) {
  if (!distributed_) {
    tree_.refit(p_, support_ratio);
    return;
  }
  tree_.refit_leaves(p_, support_ratio, leaf0_, leaf1_);
  const std::vector<int>& leaves = tree_.leaves();
  const std::vector<TreeNode>& nodes = tree_.nodes();
  constexpr int kPer = 7;  // each leaf's box and support
  std::vector<double> all(leaves.size() * kPer);
  for (int li = leaf0_; li < leaf1_; ++li) {
    const TreeNode& n = nodes[leaves[li]];
    double* d = all.data() + static_cast<std::size_t>(li) * kPer;
    d[0] = n.bmin.x, d[1] = n.bmin.y, d[2] = n.bmin.z;
    d[3] = n.bmax.x, d[4] = n.bmax.y, d[5] = n.bmax.z;
    d[6] = n.hsupport;
  }
  allgather_leaf_values(all, kPer, Comm::kTree);
  for (std::size_t li = 0; li < leaves.size(); ++li) {
    const double* d = all.data() + li * kPer;
    tree_.set_node_box(leaves[li], Vec3(d[0], d[1], d[2]), Vec3(d[3], d[4], d[5]), d[6]);
  }
  tree_.refit_internal();
}

void Domain::allgather_leaf_values(std::vector<double>& per_leaf, int per, Comm::Traffic kind) const {
  const int K = comm_.size();
  std::vector<long long> counts(K);
  for (int r = 0; r < K; ++r) counts[r] = static_cast<long long>(leaf_piece_[r + 1] - leaf_piece_[r]) * per;
  const auto first = per_leaf.begin() + static_cast<std::ptrdiff_t>(leaf_piece_[comm_.rank()]) * per;
  const auto last = per_leaf.begin() + static_cast<std::ptrdiff_t>(leaf_piece_[comm_.rank() + 1]) * per;
  std::vector<double> mine(first, last);
  comm_.allgatherv(mine.data(), counts, per_leaf.data());
  comm_.count_sent(kind, 8.0 * static_cast<double>(mine.size()) * (K - 1));
}

void Domain::fetch_halo(const std::vector<int>& want, FieldSet fields) {
  if (!distributed_) return;  // (one process: everything is held)
  const int K = comm_.size(), me = comm_.rank();
  const std::vector<int>& leaves = tree_.leaves();
  const std::vector<TreeNode>& nodes = tree_.nodes();
  const std::vector<int>& gb = tree_.global_begin();
  // ---- the leaves wanted, not held yet, by owner
  std::vector<std::vector<int>> ask(K);
  {
    std::vector<int> lv;
    for (int x : want) {
      const auto a = std::lower_bound(leaves.begin(), leaves.end(), x);
      const auto b = std::lower_bound(a, leaves.end(), nodes[x].next);
      for (auto it = a; it != b; ++it) lv.push_back(static_cast<int>(it - leaves.begin()));
    }
    std::sort(lv.begin(), lv.end());
    lv.erase(std::unique(lv.begin(), lv.end()), lv.end());
    for (int li : lv) {
      if ((li >= leaf0_ && li < leaf1_) || leaf_at_[li] >= 0) continue;
      ask[owner_of_leaf(li)].push_back(li);
    }
  }
  std::vector<std::vector<unsigned char>> send(K), recv;
  for (int q = 0; q < K; ++q)
    for (int li : ask[q]) append_bytes(send[q], static_cast<std::int32_t>(li));
  comm_.alltoallv_bytes(send, recv, Comm::kHalo);
  // ---- as owner: the particles of the leaves each rank asked for, in its order
  const std::vector<char> mask = field_mask(p_, fields);
  const std::size_t rb = record_bytes(p_, mask);
  const long long F = static_cast<long long>(piece_[me]);
  for (int r = 0; r < K; ++r) {
    send[r].clear();
    const unsigned char* in = recv[r].data();
    const std::size_t m = recv[r].size() / sizeof(std::int32_t);
    for (std::size_t t = 0; t < m; ++t) {
      const int li = read_bytes<std::int32_t>(in);
      const int node = leaves[li];
      const std::size_t first = static_cast<std::size_t>(gb[node] - F);
      for (int j = 0; j < nodes[node].count; ++j) pack(p_, mask, first + j, send[r], rb);
      exported_[r].push_back(li);
    }
  }
  comm_.alltoallv_bytes(send, recv, Comm::kHalo);
  send.clear();
  // ---- as receiver: appended after what is held already (which never moves while the
  // loops of a step keep indices into it)
  std::size_t add = 0;
  for (int q = 0; q < K; ++q)
    for (int li : ask[q]) add += static_cast<std::size_t>(nodes[leaves[li]].count);
  std::size_t at = p_.size();
  p_.resize(at + add);
  for (int q = 0; q < K; ++q) {
    const unsigned char* in = recv[q].data();
    for (int li : ask[q]) {
      leaf_at_[li] = static_cast<long long>(at);
      for (int j = 0; j < nodes[leaves[li]].count; ++j) unpack(p_, mask, at++, in);
      halo_from_[q].push_back(li);
    }
  }
  update_view();
}

void Domain::update_halo(FieldSet fields) {
  if (!distributed_) return;  // (one process: everything is held)
  const int K = comm_.size(), me = comm_.rank();
  const std::vector<int>& leaves = tree_.leaves();
  const std::vector<TreeNode>& nodes = tree_.nodes();
  const std::vector<int>& gb = tree_.global_begin();
  const std::vector<char> mask = field_mask(p_, fields);
  const std::size_t rb = record_bytes(p_, mask);
  const long long F = static_cast<long long>(piece_[me]);
  std::vector<std::vector<unsigned char>> send(K), recv;
  for (int r = 0; r < K; ++r)
    for (int li : exported_[r]) {
      const int node = leaves[li];
      const std::size_t first = static_cast<std::size_t>(gb[node] - F);
      for (int j = 0; j < nodes[node].count; ++j) pack(p_, mask, first + j, send[r], rb);
    }
  comm_.alltoallv_bytes(send, recv, Comm::kHalo);
  for (int q = 0; q < K; ++q) {
    if (q == me) continue;
    const unsigned char* in = recv[q].data();
    for (int li : halo_from_[q]) {
      std::size_t at = static_cast<std::size_t>(leaf_at_[li]);
      for (int j = 0; j < nodes[leaves[li]].count; ++j) unpack(p_, mask, at++, in);
    }
  }
}

void Domain::reduce_halo_min(std::vector<int>& wake) {
  if (!distributed_) return;  // (one process: everything is held)
  const int K = comm_.size(), me = comm_.rank();
  const std::vector<int>& leaves = tree_.leaves();
  const std::vector<TreeNode>& nodes = tree_.nodes();
  const std::vector<int>& gb = tree_.global_begin();
  std::vector<std::vector<unsigned char>> send(K), recv;
  for (int q = 0; q < K; ++q) {
    if (q == me) continue;
    for (int li : halo_from_[q]) {
      std::size_t at = static_cast<std::size_t>(leaf_at_[li]);
      for (int j = 0; j < nodes[leaves[li]].count; ++j) append_bytes(send[q], static_cast<std::int32_t>(wake[at++]));
    }
  }
  comm_.alltoallv_bytes(send, recv, Comm::kHalo);
  const long long F = static_cast<long long>(piece_[me]);
  for (int r = 0; r < K; ++r) {
    if (r == me) continue;
    const unsigned char* in = recv[r].data();
    for (int li : exported_[r]) {
      const int node = leaves[li];
      const std::size_t first = static_cast<std::size_t>(gb[node] - F);
      for (int j = 0; j < nodes[node].count; ++j)
        wake[first + j] = std::min(wake[first + j], static_cast<int>(read_bytes<std::int32_t>(in)));
    }
  }
}

std::vector<int> Domain::local_in_global_order() const {
  std::vector<int> out;
  out.reserve(p_.size());
  const std::vector<int>& leaves = tree_.leaves();
  const std::vector<TreeNode>& nodes = tree_.nodes();
  const std::vector<int>& gb = tree_.global_begin();
  const long long F = static_cast<long long>(distributed_ ? piece_[comm_.rank()] : 0);
  for (std::size_t li = 0; li < leaves.size(); ++li) {
    long long at = -1;
    if (static_cast<int>(li) >= leaf0_ && static_cast<int>(li) < leaf1_) at = gb[leaves[li]] - F;
    else if (leaf_at_[li] >= 0) at = leaf_at_[li];
    if (at < 0) continue;
    for (int j = 0; j < nodes[leaves[li]].count; ++j) out.push_back(static_cast<int>(at + j));
  }
  return out;
}

void Domain::drop_halo() {
  if (!distributed_) return;
  p_.resize(own_);
  for (auto& h : halo_from_) {
    for (int li : h) leaf_at_[li] = -1;
    h.clear();
  }
  for (auto& e : exported_) e.clear();
  update_view();
}

}  // namespace emden
