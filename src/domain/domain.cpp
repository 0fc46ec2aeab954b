#include "domain/domain.hpp"

namespace emden {

WorkRange Domain::range(const unsigned char* active) {
  WorkRange r;
  if (comm_.size() == 1) return r;
  r.begin = 0;
  r.end = own();
  cost_.resize(own(), 0.0);
  for (std::size_t i = r.begin; i < r.end; ++i)
    if (!active || active[i]) cost_[i] = 0.0;
  r.cost = cost_.data();
  return r;
}

}  // namespace emden
