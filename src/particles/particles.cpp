#include "particles/particles.hpp"

#include <algorithm>
#include <cstring>
#include <memory>
#include <new>
#include <stdexcept>
#include <type_traits>

namespace emden {

void Particles::resize(std::size_t n) {
#define EMDEN_RESIZE_FIELD(T, name, init, flags, dataset, unit, doc) name.resize(n, init);
  EMDEN_PARTICLE_FIELDS(EMDEN_RESIZE_FIELD)
#undef EMDEN_RESIZE_FIELD
}

void Particles::permute(const std::vector<std::size_t>& order) {
  // One scratch buffer, as large as the largest field, serves every field in turn: gather
  // into it, copy back.  The arrays stay where they are, so a tree rebuild neither
  // allocates (and page-faults) a fresh copy of every array nor fragments the heap.
  std::size_t bytes = 0;
  for_each_field([&](const FieldInfo&, const auto& a) { bytes = std::max(bytes, a.size() * sizeof(a[0])); });
  if (bytes == 0) return;
  const std::unique_ptr<void, void (*)(void*)> scratch(::operator new(bytes), [](void* q) { ::operator delete(q); });
  for_each_field([&](const FieldInfo&, const auto& a) {
    if (!a.empty() && a.size() != order.size()) throw std::logic_error("Particles::permute: field of another length");
  });
  const long n = static_cast<long>(order.size());
  // One parallel region for every field; the threads gather disjoint ranges (copies only,
  // so the bits do not depend on them).
#pragma omp parallel if (n >= 16384)
  for_each_field([&](const FieldInfo&, auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    static_assert(std::is_trivially_copyable<T>::value, "particle fields are copied as bytes");
    if (a.empty()) return;
    T* tmp = static_cast<T*>(scratch.get());
    T* data = a.data();
#pragma omp for schedule(static)
    for (long k = 0; k < n; ++k) tmp[k] = data[order[k]];
#pragma omp for schedule(static)
    for (long k = 0; k < n; ++k) data[k] = tmp[k];
  });
}

void Particles::copy_rows(const Particles& src, const std::vector<long long>& from) {
  std::vector<const void*> in;
  src.for_each_field([&](const FieldInfo&, const auto& a) { in.push_back(a.data()); });
  std::size_t f = 0;
  for_each_field([&](const FieldInfo&, auto& a) {
    using T = typename std::decay_t<decltype(a)>::value_type;
    const T* s = static_cast<const T*>(in[f++]);
    T* d = a.data();
    for (std::size_t k = 0; k < from.size(); ++k)
      if (from[k] >= 0) d[k] = s[from[k]];
  });
}

}  // namespace emden
