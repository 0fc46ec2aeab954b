#include "sph/particles.hpp"

namespace emden {

namespace {
template <class T>
void apply_order(std::vector<T>& a, const std::vector<std::size_t>& order) {
  if (a.empty()) return;
  std::vector<T> tmp(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) tmp[k] = a[order[k]];
  a.swap(tmp);
}
}  // namespace

void Particles::resize(std::size_t n) {
#define EMDEN_RESIZE_FIELD(T, name, init, doc) name.resize(n, init);
  EMDEN_PARTICLE_FIELDS(EMDEN_RESIZE_FIELD)
#undef EMDEN_RESIZE_FIELD
}

void Particles::permute(const std::vector<std::size_t>& order) {
  for_each_field([&](const char*, auto& a) { apply_order(a, order); });
}

}  // namespace emden
