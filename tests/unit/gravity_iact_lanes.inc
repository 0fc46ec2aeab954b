// gravity_iact::soft_pair over the pairs of a SoftPairSet, lanes<V>() pairs at a time
// (test_gravity_iact.cpp).  Included after gravity/gravity_iact.hpp inside the namespace of
// each instruction set, as gravity/gravity_simd.inc includes the header.

template <class V>
void eval_soft_pairs(const gravity_detail::SoftKernel& K, const SoftPairSet& s, double* f, double* ph) {
  constexpr int W = static_cast<int>(sizeof(V) / sizeof(double));
  for (int k = 0; k < kSoftPairs; k += W) {
    V r2, hi, hinvi, hj, hinvj, fv, pv;
    std::memcpy(&r2, s.r2 + k, sizeof r2);
    std::memcpy(&hi, s.hi + k, sizeof hi);
    std::memcpy(&hinvi, s.hinvi + k, sizeof hinvi);
    std::memcpy(&hj, s.hj + k, sizeof hj);
    std::memcpy(&hinvj, s.hinvj + k, sizeof hinvj);
    gravity_iact::soft_pair(K, r2, hi, hinvi, hj, hinvj, fv, pv);
    std::memcpy(f + k, &fv, sizeof fv);
    std::memcpy(ph + k, &pv, sizeof pv);
  }
}
